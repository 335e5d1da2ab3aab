# Whiteboard eraser. Reference: navy 41 %, white 25 %, teal 18 %, pale cyan 9 %.
# Remaining texels are filled with a plausible extra colour so the shares add up to 1.
name: eraser
mass: 0.1
shape:
  type: box
  size: [0.135, 0.06, 0.05]
  offset: [0.02, 0.02, 0.02]
  yaw: -0.95
appearance:
  texture: texture.png
  rgba: [0.125, 0.125, 0.376, 1.0]
  colours:
    - {name: navy, rgb: [32, 32, 96], share: 0.41, pattern: background}
    - {name: white, rgb: [224, 224, 224], share: 0.25, pattern: band}
    - {name: teal, rgb: [32, 160, 160], share: 0.18, pattern: stripes}
    - {name: pale cyan, rgb: [160, 224, 224], share: 0.09, pattern: disc}
    - {name: slate, rgb: [96, 96, 160], share: 0.07, pattern: text}
