# Biscuit box. Shares from the reference texture: blue 64 %, navy 13 %, white 12 %, cyan 4 %.
# Remaining texels are filled with a plausible extra colour so the shares add up to 1.
name: biscuits
mass: 0.1
shape:
  type: box
  size: [0.19, 0.06, 0.15]
  offset: [0.015, 0.01, 0.075]
  yaw: 2.2
appearance:
  texture: texture.png
  rgba: [0.125, 0.376, 0.878, 1.0]
  colours:
    - {name: blue, rgb: [32, 96, 224], share: 0.64, pattern: background}
    - {name: navy, rgb: [32, 32, 96], share: 0.13, pattern: band}
    - {name: white, rgb: [224, 224, 224], share: 0.12, pattern: text}
    - {name: cyan, rgb: [32, 224, 224], share: 0.04, pattern: disc}
    - {name: mid blue, rgb: [64, 64, 160], share: 0.07, pattern: speckle}
