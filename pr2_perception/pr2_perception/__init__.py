"""pr2_perception: PR2 tabletop perception for ROS 2 Jazzy, with a ROS-free core."""
