# Perception pipeline parameters (ROS 2 params-file format).
#   ros2 run pr2_perception filter_node --ros-args --params-file config/perception.yaml
# The same file is read by detect_cloud and the training tool
# (pr2_perception.pipeline.load_params), so all of them see the same values.
# The values are the code's defaults (pr2_perception/pipeline.py, FilterParams and the
# others), written out to copy and edit; test/test_params_files.py checks every key,
# type and range against the code. Ranges are enforced on load.

filter_node:
  ros__parameters:
    # Pass-through crops [min, max] in the world frame, metres, applied first
    # (cheap whole-array comparisons that drop ~75 % of the 640k input points).
    # x, y: the front table's edges (0.54 * 0.914 m table centred at x = 0.6).
    crop_x: [0.33, 0.87]
    crop_y: [-0.457, 0.457]
    # z: from 5 mm below the table top (z = 0.61; the table's front edge strip
    # then lies within plane_distance_threshold and leaves with the table)
    # to 30 cm above it (tallest object 0.235 m).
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
    # RANSAC table plane: inlier distance (m), hypotheses, max tilt of the
    # plane from horizontal (deg), and the seed (fixed: reproducible output).
    plane_distance_threshold: 0.01
    plane_iterations: 200
    plane_max_angle_deg: 20.0
    plane_seed: 0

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
    # Camera position in the world frame (m); surface normals face it.
    viewpoint: [0.015, 0.022, 1.39]
    # Detections with a lower confidence are published as "unknown".
    min_confidence: 0.0
    # Feature computation; must match the model's (checked on load).
    feature_colour_space: hsv      # hsv or rgb
    feature_colour_bins: 32        # per channel
    feature_normal_bins: 32        # per normal component, over [-1, 1]
    feature_normal_radius: 0.02    # m
    feature_normal_max_nn: 30
    feature_use_normals: true
