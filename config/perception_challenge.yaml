# Perception parameters for the challenge scene (config/scenes/challenge.yaml): the
# U-shaped twin table with its steps at two heights, one params file for all of them.
#   ros2 run pr2_perception filter_node --ros-args --params-file config/perception.yaml \
#       --params-file config/perception_challenge.yaml
#   python -m pr2_tools.scene_check --scenes challenge --params config/perception_challenge.yaml
# Only what differs from config/perception.yaml is here; every other parameter keeps its
# default (load_params and the nodes both fall back to them).

filter_node:
  ros__parameters:
    # The world frame is z up.
    auto_level: false
    # The whole twin table (1.75 * 2.5 m, turned round at x = 0.6): its centre block and
    # both stepped wings, from 5 mm below the lowest step (z = 0.55) to 30 cm above the
    # highest (z = 0.825). The steps are found as separate surfaces (0.55/0.556 and
    # 0.825); the risers between them stand on the lower steps' edges and are no objects.
    crop_x: [-0.65, 1.1]
    crop_y: [-1.25, 1.25]
    crop_z: [0.545, 1.125]
