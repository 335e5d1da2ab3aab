# Snack box. Reference: red 67 %, white 11 %, pink 6 %, orange 5 %.
# Remaining texels are filled with a plausible extra colour so the shares add up to 1.
name: snacks
mass: 0.08
shape:
  type: box
  size: [0.165, 0.06, 0.235]
  offset: [0.04, 0.02, 0.117]
  yaw: 2.1
appearance:
  texture: texture.png
  rgba: [0.627, 0.125, 0.125, 1.0]
  colours:
    - {name: red, rgb: [160, 32, 32], share: 0.67, pattern: background}
    - {name: white, rgb: [224, 224, 224], share: 0.11, pattern: text}
    - {name: pink, rgb: [224, 160, 160], share: 0.06, pattern: disc}
    - {name: orange, rgb: [224, 96, 32], share: 0.05, pattern: band}
    - {name: dark red, rgb: [96, 32, 32], share: 0.11, pattern: blocks}
