# Soda can. Reference: cyan-blue 99 %.
# Remaining texels are filled with a plausible extra colour so the shares add up to 1.
name: soda_can
mass: 0.39
shape:
  type: cylinder
  radius: 0.033
  height: 0.124
appearance:
  texture: texture.png
  rgba: [0.125, 0.627, 0.878, 1.0]
  colours:
    - {name: cyan-blue, rgb: [32, 160, 224], share: 0.99, pattern: background}
    - {name: white, rgb: [224, 224, 224], share: 0.01, pattern: text}
