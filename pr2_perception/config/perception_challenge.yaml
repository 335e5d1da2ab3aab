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
    # The twin table's two stepped wings (world x -0.65..0.35, |y| 0.5..1.25, turned round at
    # x = 0.6), where the course's objects stand, from 5 mm below the lower steps (z = 0.55)
    # to 30 cm above the upper ones (z = 0.825). The steps are found as separate surfaces;
    # each upper slab overhangs its lower step, and its front face and the support set back
    # under it are table, not objects (pr2_perception.support.points_above, from the
    # surfaces found, with the test scenes' surface_edge_margin). The centre block (x > 0.35)
    # carries the project's two bins (pr2_sim.furniture.TWIN_TABLE), which the camera
    # turned to a wing sees at its edge: it is left out, as the test scenes' crop leaves out
    # the dropboxes. Every other parameter is the test scenes'.
    crop_x: [-0.65, 0.35]
    crop_y: [-1.25, 1.25]
    crop_z: [0.545, 1.125]
