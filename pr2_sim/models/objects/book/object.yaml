# Paperback book: the course's scanned item (models/objects/README.md, MIT: ../LICENSE).
name: book
mass: 0.08
visual:                 # what the camera sees
  mesh: book.obj
  texture: texture.png
collision:              # what the physics, the grasp and the placement use
  type: box
  size: [0.13, 0.02, 0.206]
  offset: [0, 0, 0.103]
  yaw: 2.3
rgba: [0.627, 0.878, 0.125, 1.0]
# Colour shares of the texture (facts table; the last one fills the shares to 1):
# what the analytic renderer (pr2_sim.analytic) paints its boxes with.
colours:
  - {name: yellow-green, rgb: [160, 224, 32], share: 0.45}
  - {name: grey, rgb: [96, 96, 96], share: 0.2}
  - {name: white, rgb: [224, 224, 224], share: 0.15}
  - {name: dark red, rgb: [96, 32, 32], share: 0.15}
  - {name: black, rgb: [32, 32, 32], share: 0.05}
