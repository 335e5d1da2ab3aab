# Snack box: the course's scanned item (models/objects/README.md, MIT: ../LICENSE).
name: snacks
mass: 0.08
visual:                 # what the camera sees
  mesh: snacks.obj
  texture: texture.png
collision:              # what the physics, the grasp and the placement use
  type: box
  size: [0.165, 0.06, 0.235]
  offset: [0.04, 0.02, 0.117]
  yaw: 2.1
rgba: [0.627, 0.125, 0.125, 1.0]
# Colour shares of the texture (facts table; the last one fills the shares to 1):
# what the analytic renderer (pr2_sim.analytic) paints its boxes with.
colours:
  - {name: red, rgb: [160, 32, 32], share: 0.67}
  - {name: white, rgb: [224, 224, 224], share: 0.11}
  - {name: pink, rgb: [224, 160, 160], share: 0.06}
  - {name: orange, rgb: [224, 96, 32], share: 0.05}
  - {name: dark red, rgb: [96, 32, 32], share: 0.11}
