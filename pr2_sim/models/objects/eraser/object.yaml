# Whiteboard eraser: the course's scanned item (models/objects/README.md, MIT: ../LICENSE).
name: eraser
mass: 0.1
visual:                 # what the camera sees
  mesh: eraser.obj
  texture: texture.png
collision:              # what the physics, the grasp and the placement use
  type: box
  size: [0.135, 0.06, 0.05]
  offset: [0.02, 0.02, 0.02]
  yaw: -0.95
rgba: [0.125, 0.125, 0.376, 1.0]
# Colour shares of the texture (facts table; the last one fills the shares to 1):
# what the analytic renderer (pr2_sim.analytic) paints its boxes with.
colours:
  - {name: navy, rgb: [32, 32, 96], share: 0.41}
  - {name: white, rgb: [224, 224, 224], share: 0.25}
  - {name: teal, rgb: [32, 160, 160], share: 0.18}
  - {name: pale cyan, rgb: [160, 224, 224], share: 0.09}
  - {name: slate, rgb: [96, 96, 160], share: 0.07}
