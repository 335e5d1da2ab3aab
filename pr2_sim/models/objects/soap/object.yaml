# Soap box: the course's scanned item (models/objects/README.md, MIT: ../LICENSE).
name: soap
mass: 0.08
visual:                 # what the camera sees
  mesh: soap.obj
  texture: texture.png
collision:              # what the physics, the grasp and the placement use
  type: box
  size: [0.14, 0.065, 0.1]
  offset: [0.02, 0.002, 0.05]
  yaw: -1.05
rgba: [0.878, 0.878, 0.878, 1.0]
# Colour shares of the texture (facts table; the last one fills the shares to 1):
# what the analytic renderer (pr2_sim.analytic) paints its boxes with.
colours:
  - {name: white, rgb: [224, 224, 224], share: 0.57}
  - {name: red, rgb: [160, 32, 32], share: 0.23}
  - {name: blue, rgb: [32, 32, 160], share: 0.15}
  - {name: light grey, rgb: [160, 160, 160], share: 0.05}
