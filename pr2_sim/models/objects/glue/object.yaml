# Glue bottle: the course's scanned item (models/objects/README.md, MIT: ../LICENSE).
name: glue
mass: 0.08
visual:                 # what the camera sees
  mesh: glue.obj
  texture: texture.png
collision:              # what the physics, the grasp and the placement use
  type: box
  size: [0.054, 0.032, 0.133]
  offset: [0, 0, 0.067]
  yaw: -0.95
rgba: [0.878, 0.878, 0.878, 1.0]
# Colour shares of the texture (facts table; the last one fills the shares to 1):
# what the analytic renderer (pr2_sim.analytic) paints its boxes with.
colours:
  - {name: white, rgb: [224, 224, 224], share: 0.79}
  - {name: light grey, rgb: [160, 160, 160], share: 0.09}
  - {name: red, rgb: [160, 32, 32], share: 0.07}
  - {name: orange, rgb: [224, 160, 32], share: 0.05}
