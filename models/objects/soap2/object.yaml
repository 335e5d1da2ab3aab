# Second soap box. Reference: dark red 38 %, lavender 32 %, white 20 % (confused with soap and glue).
# Remaining texels are filled with a plausible extra colour so the shares add up to 1.
name: soap2
mass: 0.08
shape:
  type: box
  size: [0.065, 0.04, 0.105]
  offset: [-0.002, 0.005, 0.05]
  yaw: -1.0
appearance:
  texture: texture.png
  rgba: [0.376, 0.125, 0.125, 1.0]
  colours:
    - {name: dark red, rgb: [96, 32, 32], share: 0.38, pattern: background}
    - {name: lavender, rgb: [160, 160, 224], share: 0.32, pattern: band}
    - {name: white, rgb: [224, 224, 224], share: 0.2, pattern: text}
    - {name: red, rgb: [160, 32, 32], share: 0.1, pattern: blocks}
