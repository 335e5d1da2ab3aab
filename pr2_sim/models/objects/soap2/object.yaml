# Second soap box: the course's scanned item (models/objects/README.md, MIT: ../LICENSE).
name: soap2
mass: 0.08
visual:                 # what the camera sees
  mesh: soap2.obj
  texture: texture.png
collision:              # what the physics, the grasp and the placement use
  type: box
  size: [0.065, 0.04, 0.105]
  offset: [-0.002, 0.005, 0.05]
  yaw: -1.0
rgba: [0.376, 0.125, 0.125, 1.0]
# Colour shares of the texture (facts table; the last one fills the shares to 1):
# what the analytic renderer (pr2_sim.analytic) paints its boxes with.
colours:
  - {name: dark red, rgb: [96, 32, 32], share: 0.38}
  - {name: lavender, rgb: [160, 160, 224], share: 0.32}
  - {name: white, rgb: [224, 224, 224], share: 0.2}
  - {name: red, rgb: [160, 32, 32], share: 0.1}
