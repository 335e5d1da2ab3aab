"""pr2_pick_place: from recognised objects to pick-place requests (ROS-free core, thin nodes)."""
