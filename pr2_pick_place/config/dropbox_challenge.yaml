# The challenge world's two bins (the course's world has none; pr2_sim.furniture.TWIN_TABLE
# places them): on the twin table's front step (z 0.556, world x 0.35 .. 0.60), either side
# of the centre line, against the upper block's riser. The front step is the one surface in
# front of the robot and within both arms' easy reach; config/perception_challenge.yaml's
# crop leaves it out (the camera turned to a wing sees the bins' edge).
# A ROS 2 params file for mover_node, used instead of config/dropbox.yaml for scene 4.
mover_node:
  ros__parameters:
    dropbox:
      arms: [left, right]
      groups: [red, green]
      # x, y, z of each bin's floor centre in the world frame, in the order of `arms`.
      positions: [0.475, 0.25, 0.556, 0.475, -0.25, 0.556]
