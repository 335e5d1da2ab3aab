# A box that may be rotated freely in 3-D, in metres.

# The box's position and orientation; the box extends half of `size` either side of
# this point along each of the pose's axes.
geometry_msgs/Pose center

# Full edge lengths along the pose's x, y and z axes.
geometry_msgs/Vector3 size
