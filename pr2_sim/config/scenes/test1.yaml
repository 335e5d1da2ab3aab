# Test scene 1 of the reference task: 3 objects on the front table.
# Object origin poses [x, y, z, yaw] in the world frame (metres, radians).
name: test1
number: 1
layout: tabletop
objects:
  - {name: biscuits, pose: [0.54, -0.24, 0.61, -0.8]}
  - {name: soap, pose: [0.56, 0.0, 0.61, -1.35]}
  - {name: soap2, pose: [0.46, 0.22, 0.6125, 0.0]}
