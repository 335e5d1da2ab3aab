# Perception parameters for the challenge scene (config/scenes/challenge.yaml): the
# front top of the U-shaped twin table, seen with the head looking ahead (head_pan 0).
#   ros2 run pr2_perception filter_node --ros-args --params-file config/perception.yaml \
#       --params-file config/perception_challenge.yaml
#   python -m pr2_tools.scene_check --scenes challenge --params config/perception_challenge.yaml
# Only what differs from config/perception.yaml is here; every other parameter keeps its
# default (load_params and the nodes both fall back to them).

filter_node:
  ros__parameters:
    # The twin table (1.75 * 2.5 * 0.825 m, turned round at x = 0.6) has its front top at
    # world x 0.45..1.1 across the full width y -1.25..1.25; its wings lie at x < 0.45, so
    # this x range keeps them (and the dropboxes on them) out.
    crop_x: [0.45, 1.1]
    crop_y: [-1.25, 1.25]
    # From 5 mm below the top (z = 0.825) to 30 cm above it, as for the front table.
    crop_z: [0.82, 1.125]
