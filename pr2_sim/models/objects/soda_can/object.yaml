# Soda can: the course's scanned item (models/objects/README.md, MIT: ../LICENSE).
name: soda_can
mass: 0.39
visual:                 # what the camera sees
  mesh: soda_can.obj
  # The course's COLLADA unit (0.00254) makes the can 0.31 m tall; its collision
  # cylinder (h 0.124 m) is the real can, so the mesh is drawn at 1/2.54 to match.
  scale: 0.3937
  texture: texture.png
collision:              # what the physics, the grasp and the placement use
  type: cylinder
  radius: 0.033
  height: 0.124
  offset: [-0.0045, -0.0054, 0.062]   # under the scaled mesh's centre
rgba: [0.125, 0.627, 0.878, 1.0]
# Colour shares of the texture (facts table; the last one fills the shares to 1):
# what the analytic renderer (pr2_sim.analytic) paints its boxes with.
colours:
  - {name: cyan-blue, rgb: [32, 160, 224], share: 0.99}
  - {name: white, rgb: [224, 224, 224], share: 0.01}
