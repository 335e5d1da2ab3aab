# mover_node settings: the code's defaults (PARAMETERS in pr2_pick_place/nodes/mover_node.py),
# written out to copy and edit; test/test_params_files.py keeps them equal. The pick list
# comes from config/pick_list_N.yaml and the dropboxes from config/dropbox.yaml (both ROS 2
# params files, which the mover needs: it has no pick list or dropboxes of its own).
mover_node:
  ros__parameters:
    # Detections count as stable after this many consecutive frames with the same label set.
    stable_frames: 3
    # Where output_<test_scene_num>.yaml is written (relative paths: to the working directory).
    output_dir: outputs
    # Send the pick-place requests after writing the file (false: only write it).
    execute_picks: true
    # Seconds to wait for /pick_place_routine to appear, and for each answer.
    service_wait: 10.0
    pick_timeout: 120.0
    # Detections must be in this frame (header.frame_id); others are refused, with one warning.
    frame_id: world
    # A detection whose centroid is not finite or lies outside this box (in frame_id, m) is dropped.
    workspace_x: [-1.0, 2.0]
    workspace_y: [-2.0, 2.0]
    workspace_z: [0.0, 2.0]
    # Turn the robot to each of these yaws (rad, + turns left) and look before planning,
    # merging what it saw (config/pick_list_4.yaml turns to both wings of the challenge
    # world and back: [1.57, -1.57, 0.0]); [] looks without turning.
    turn_to_look: []
    # Frames after arriving at a yaw with no stable label set, after which that view is empty.
    look_frames: 15
    # Detections of two views within this distance (m) are one object.
    merge_distance: 0.05
    # Before each pick, wait up to this long (s) for the collision map without its target
    # (collision_map_node); 0 does not exclude targets.
    map_wait: 3.0
    # Classifier model whose labels the pick list is checked against ('' skips the check;
    # 'default' is the shipped model).
    model: default
