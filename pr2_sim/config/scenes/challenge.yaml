# The course's challenge world (its challenge.world, reference/tabletop-facts.md): the twin
# table's two stepped wings beside the robot, four objects on each, on the lower steps
# (z 0.55) and the upper ones (z 0.825); no front table, no dropboxes; three robot bases on
# the floor far away. Every object is beside or behind the shoulders: the head camera sees
# them once the robot turns its body with the world joint,
#   ros2 topic pub --once pr2/world_joint_controller/command std_msgs/msg/Float64 "{data: 1.57}"
# (left wing; -1.57 the right wing, 0 back).
name: challenge
number: 4
layout: twin_table
objects:  # origin pose [x, y, z, yaw], roll and pitch where the course tilts an object
  # left wing (y > 0). Biscuits and book stand on the lower step partly under the upper
  # slab's overhang (it starts at y 0.75, 0.225 m over the step).
  - {name: biscuits, pose: [-0.3545, 0.7790, 0.550, 0.0]}
  - {name: book, pose: [-0.0317, 0.7093, 0.550, -0.0001]}
  - {name: eraser, pose: [-0.2115, 0.5583, 0.555, 0.0]}
  - {name: glue, pose: [-0.2863, 0.8758, 0.8245, 0.0]}
  # right wing (y < 0). Snacks (0.235 m, taller than the gap under the overhang) leans
  # against the upper slab's edge.
  - {name: snacks, pose: [-0.0958, -0.6658, 0.5485, -0.0179], roll: 0.0702, pitch: -0.1193}
  - {name: soap, pose: [0.1084, -0.9482, 0.825, 0.0]}
  - {name: soap2, pose: [-0.2932, -0.6278, 0.5525, -0.0008]}
  - {name: sticky_notes, pose: [-0.2216, -0.9734, 0.825, 0.0]}
