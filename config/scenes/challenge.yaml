# Challenge scene: the U-shaped twin table (top at 0.825 m) around the robot, objects on
# its front top and on both wings. The camera sees the wings after panning the head:
#   ros2 param set /tabletop_sim head_pan 1.2     (left wing; -1.2 for the right wing)
name: challenge
number: 4
layout: twin_table
objects:
  # front top (world x 0.45..1.1)
  - {name: biscuits, pose: [0.75, -0.35, 0.825, 0.3]}
  - {name: soap, pose: [0.68, 0.02, 0.825, 1.0]}
  - {name: soda_can, pose: [0.8, 0.38, 0.825, 0.0]}
  - {name: book, pose: [0.92, -0.05, 0.825, 1.57]}
  # left wing (world y 0.75..1.25)
  - {name: sticky_notes, pose: [0.3, 0.9, 0.825, 0.5]}
  - {name: eraser, pose: [0.25, 1.08, 0.83, 0.2]}
  - {name: glue, pose: [0.4, 1.05, 0.8245, 0.0]}
  # right wing (world y -1.25..-0.75); soap2 stands where the panned head sees it, not
  # behind the tall snacks box
  - {name: snacks, pose: [0.3, -0.95, 0.8255, 1.2]}
  - {name: soap2, pose: [0.2, -0.82, 0.8275, 0.4]}
