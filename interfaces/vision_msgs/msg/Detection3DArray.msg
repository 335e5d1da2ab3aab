# Every object a 3-D detector found in one input.

std_msgs/Header header

Detection3D[] detections
