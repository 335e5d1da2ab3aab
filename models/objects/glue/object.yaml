# Glue bottle. Reference: white 79 %, light grey 9 %, red 7 %.
# Remaining texels are filled with a plausible extra colour so the shares add up to 1.
name: glue
mass: 0.08
shape:
  type: box
  size: [0.054, 0.032, 0.133]
  offset: [0, 0, 0.067]
  yaw: -0.95
appearance:
  texture: texture.png
  rgba: [0.878, 0.878, 0.878, 1.0]
  colours:
    - {name: white, rgb: [224, 224, 224], share: 0.79, pattern: background}
    - {name: light grey, rgb: [160, 160, 160], share: 0.09, pattern: stripes}
    - {name: red, rgb: [160, 32, 32], share: 0.07, pattern: band}
    - {name: orange, rgb: [224, 160, 32], share: 0.05, pattern: text}
