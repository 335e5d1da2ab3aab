# Paperback book. Reference: yellow-green 45 %, grey 20 %, white 15 %, dark red 15 %.
# Remaining texels are filled with a plausible extra colour so the shares add up to 1.
name: book
mass: 0.08
shape:
  type: box
  size: [0.13, 0.02, 0.206]
  offset: [0, 0, 0.103]
  yaw: 2.3
appearance:
  texture: texture.png
  rgba: [0.627, 0.878, 0.125, 1.0]
  colours:
    - {name: yellow-green, rgb: [160, 224, 32], share: 0.45, pattern: background}
    - {name: grey, rgb: [96, 96, 96], share: 0.2, pattern: band}
    - {name: white, rgb: [224, 224, 224], share: 0.15, pattern: disc}
    - {name: dark red, rgb: [96, 32, 32], share: 0.15, pattern: blocks}
    - {name: black, rgb: [32, 32, 32], share: 0.05, pattern: text}
