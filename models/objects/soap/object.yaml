# Soap box. Reference: white 57 %, red 23 %, blue 15 % (confused with soap2).
# Remaining texels are filled with a plausible extra colour so the shares add up to 1.
name: soap
mass: 0.08
shape:
  type: box
  size: [0.14, 0.065, 0.1]
  offset: [0.02, 0.002, 0.05]
  yaw: -1.05
appearance:
  texture: texture.png
  rgba: [0.878, 0.878, 0.878, 1.0]
  colours:
    - {name: white, rgb: [224, 224, 224], share: 0.57, pattern: background}
    - {name: red, rgb: [160, 32, 32], share: 0.23, pattern: band}
    - {name: blue, rgb: [32, 32, 160], share: 0.15, pattern: disc}
    - {name: light grey, rgb: [160, 160, 160], share: 0.05, pattern: text}
