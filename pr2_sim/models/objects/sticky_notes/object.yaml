# Sticky notes pack: the course's scanned item (models/objects/README.md, MIT: ../LICENSE).
name: sticky_notes
mass: 0.08
visual:                 # what the camera sees
  mesh: sticky_notes.obj
  texture: texture.png
collision:              # what the physics, the grasp and the placement use
  type: box
  size: [0.043, 0.055, 0.12]
  offset: [0, 0, 0.06]
  yaw: 0.68
rgba: [0.878, 0.878, 0.125, 1.0]
# Colour shares of the texture (facts table; the last one fills the shares to 1):
# what the analytic renderer (pr2_sim.analytic) paints its boxes with.
colours:
  - {name: yellow, rgb: [224, 224, 32], share: 0.66}
  - {name: white, rgb: [224, 224, 224], share: 0.18}
  - {name: grey, rgb: [96, 96, 96], share: 0.05}
  - {name: olive, rgb: [160, 160, 32], share: 0.11}
