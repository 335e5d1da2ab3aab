# Biscuit box: the course's scanned item (models/objects/README.md, MIT: ../LICENSE).
name: biscuits
mass: 0.1
visual:                 # what the camera sees
  mesh: biscuits.obj
  texture: texture.png
collision:              # what the physics, the grasp and the placement use
  type: box
  size: [0.19, 0.06, 0.15]
  offset: [0.015, 0.01, 0.075]
  yaw: 2.2
rgba: [0.125, 0.376, 0.878, 1.0]
# Colour shares of the texture (facts table; the last one fills the shares to 1):
# what the analytic renderer (pr2_sim.analytic) paints its boxes with.
colours:
  - {name: blue, rgb: [32, 96, 224], share: 0.64}
  - {name: navy, rgb: [32, 32, 96], share: 0.13}
  - {name: white, rgb: [224, 224, 224], share: 0.12}
  - {name: cyan, rgb: [32, 224, 224], share: 0.04}
  - {name: mid blue, rgb: [64, 64, 160], share: 0.07}
