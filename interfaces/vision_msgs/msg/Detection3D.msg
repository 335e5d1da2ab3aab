# One object found in 3-D data: what it may be and the box around it.

std_msgs/Header header

# Candidate classes with their scores; a class left out has score 0.
ObjectHypothesisWithPose[] results

BoundingBox3D bbox

# Names the same physical object across messages when the detector tracks objects;
# may be empty.
string id
