# Sticky notes pack. Reference: yellow 66 %, white 18 %, grey 5 %.
# Remaining texels are filled with a plausible extra colour so the shares add up to 1.
name: sticky_notes
mass: 0.08
shape:
  type: box
  size: [0.043, 0.055, 0.12]
  offset: [0, 0, 0.06]
  yaw: 0.68
appearance:
  texture: texture.png
  rgba: [0.878, 0.878, 0.125, 1.0]
  colours:
    - {name: yellow, rgb: [224, 224, 32], share: 0.66, pattern: background}
    - {name: white, rgb: [224, 224, 224], share: 0.18, pattern: band}
    - {name: grey, rgb: [96, 96, 96], share: 0.05, pattern: text}
    - {name: olive, rgb: [160, 160, 32], share: 0.11, pattern: stripes}
