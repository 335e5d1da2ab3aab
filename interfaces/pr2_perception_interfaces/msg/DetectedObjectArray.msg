# All objects seen in one camera frame; header stamp and frame are the source cloud's.
std_msgs/Header header
DetectedObject[] objects
