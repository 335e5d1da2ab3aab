# The two dropboxes: which arm serves each and where objects are released.
# A ROS 2 params file for mover_node (--params-file config/dropbox.yaml).
mover_node:
  ros__parameters:
    dropbox:
      arms: [left, right]
      groups: [red, green]
      # x, y, z of each box in the world frame, in the order of `arms`.
      positions: [0.0, 0.71, 0.605, 0.0, -0.71, 0.605]
