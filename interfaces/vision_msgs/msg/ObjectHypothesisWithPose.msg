# One guess at what an object is, and where that object is.

ObjectHypothesis hypothesis

# Where the object is under this guess, in the frame of the enclosing message's
# header (the pose itself carries no frame or stamp).
geometry_msgs/PoseWithCovariance pose
