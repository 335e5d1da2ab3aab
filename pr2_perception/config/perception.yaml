# Perception pipeline parameters (ROS 2 params-file format).
#   ros2 run pr2_perception filter_node --ros-args --params-file config/perception.yaml
# The same file is read by detect_cloud and the training tool
# (pr2_perception.pipeline.load_params), so all of them see the same values.
# The values are the code's defaults (pr2_perception/pipeline.py, FilterParams and the
# others), written out to copy and edit, except the simulator's auto_level and workspace
# hint (filter_node's first four keys); test/test_params_files.py checks every key,
# type and range against the code. Ranges are enforced on load.

filter_node:
  ros__parameters:
    # The working frame is gravity-aligned (z up). The filter node gets the transform
    # into it from tf or the camera pose; a cloud without one is auto-levelled when
    # auto_level is true. The simulator's cloud is in "world", already z up: false here.
    auto_level: false
    # Optional workspace hint: [min, max] per working-frame axis, metres, applied first
    # ([-100, 100] on an axis: no hint; the code's default on every axis). Here, the
    # simulator's front table (0.54 * 0.914 m centred at x = 0.6, top z = 0.61), from
    # 5 mm below the top to 30 cm above it: cheap whole-array comparisons drop ~75 % of
    # the 640k input points and keep the dropboxes and side tables out. The table
    # itself is still found (the support surface below), not assumed.
    crop_x: [0.33, 0.87]
    crop_y: [-0.457, 0.457]
    crop_z: [0.605, 0.91]
    # Voxel grid leaf, m (after the crop). 5 mm keeps the small glue bottle
    # at ~300 points while bringing the table region to ~27k points.
    voxel_leaf: 0.005
    # Outlier filter: 'voxel' (default) or 'statistical' (the course's).
    # voxel: on the voxel grid (PCL RadiusOutlierRemoval, counted in voxels),
    # a voxel is kept when at least outlier_min_neighbours of the 26 voxels
    # around it are occupied. A surface fills 5 or more, the haze (a sparse
    # 2 cm copy of the scene) 0 to 2.
    # statistical (PCL semantics): a point is dropped when the mean distance
    # to its outlier_mean_k nearest neighbours exceeds mean +
    # outlier_std_dev_mul * stddev over all points. Same objects, slower.
    outlier_method: voxel
    outlier_min_neighbours: 5
    outlier_mean_k: 10
    outlier_std_dev_mul: 0.5
    # RANSAC planes (the auto-levelling plane and the support surfaces): inlier
    # distance (m), hypotheses, and the seed (fixed: reproducible output).
    plane_distance_threshold: 0.01
    plane_iterations: 200
    plane_seed: 0
    # Support surfaces (PCL's polygonal prism): near-horizontal planes (normal within
    # surface_max_angle_deg of up) of at least surface_min_points voxels, each
    # connected patch its own polygon, shrunk by surface_edge_margin (m) so that the
    # riser up to a higher step is no object. Objects: the points above a polygon,
    # from min_height to max_height (m) above its plane.
    surface_max_angle_deg: 20.0
    surface_min_points: 2000
    surface_edge_margin: 0.015
    min_height: 0.01
    max_height: 0.4

cluster_node:
  ros__parameters:
    # Euclidean clustering: max gap between neighbouring points of one object
    # (m; larger than the voxel leaf, smaller than the gap between objects).
    cluster_tolerance: 0.015
    # Kept cluster sizes, in points (after the 5 mm voxel grid).
    cluster_min_size: 30
    cluster_max_size: 20000

classifier_node:
  ros__parameters:
    # Trained model (skops archive written by train_svm).
    model_path: models/classifier/model.skops
    # Camera position in the world frame (m); surface normals face it. The classifier
    # node's camera_frame (bringup's camera_frame:=, the simulator's camera by default)
    # replaces it with the camera's pose on tf at each frame.
    viewpoint: [0.015, 0.022, 1.39]
    # Detections with a lower confidence are published as "unknown".
    min_confidence: 0.0
    # Feature computation; must match the model's (checked on load).
    feature_colour_space: hsv      # hsv or rgb
    feature_colour_bins: 32        # per channel
    feature_normal_bins: 32        # per normal component, over [-1, 1]
    feature_normal_radius: 0.0125  # m: every point this close counts
    feature_use_normals: true
    # Colours normalised per cluster before their histograms, so that a warm, cold, dim
    # or bright light changes them less: none (the course's), grey_world,
    # grey_world_brightness or chromaticity (docs/training.md, "What the model is").
    feature_colour_normalisation: grey_world
