"""Tools above the perception core and the simulator: capture, training, scene checks,
bringup, the demo and its pictures, detect_cloud."""
