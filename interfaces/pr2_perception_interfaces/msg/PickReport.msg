# The outcome of one pick_place_routine request, as the simulator judged it.
# PickPlace answers a bool only; this says why, and what the arm touched.

# reason: why the pick-place ended as it did. PLACED is the only success.
uint8 PLACED=0
# Refused before the arm moved: the request.
uint8 UNKNOWN_ARM=1
uint8 UNKNOWN_OBJECT=2
# pick_pose or place_pose is not a finite (x, y, z).
uint8 BAD_REQUEST=3
# The scene has no dropbox for the requested arm.
uint8 NO_DROPBOX=4
# The object is not on a table (already picked?).
uint8 NOT_ON_TABLE=5
# With no collision map: the pick pose is too far from the object.
uint8 POSE_TOO_FAR=6
# Another pick-place is running.
uint8 BUSY=7
# Refused before the arm moved: planning.
# The object is wider than the gripper opens.
uint8 TOO_WIDE=8
# The collision map has no support, or no object, under the pick pose.
uint8 NO_SUPPORT_IN_MAP=9
uint8 NO_OBJECT_IN_MAP=10
# The pick pose lies outside the object the collision map shows there.
uint8 POSE_OFF_OBJECT=11
# No inverse kinematics solution along some segment.
uint8 UNREACHABLE=12
# Every plan passes too close to the collision map.
uint8 BLOCKED_BY_MAP=13
# The arm moved, and:
# the gripper closed without holding the object;
uint8 GRASP_FAILED=14
# the object ended outside every dropbox;
uint8 MISSED_BIN=15
# the object landed in another arm's dropbox.
uint8 WRONG_BIN=16
# The request waited longer than max_request_age behind others; never run.
uint8 STALE=17
# An error in the simulator (the message has it).
uint8 INTERNAL_ERROR=18

# stamp: when the pick-place ended.
std_msgs/Header header
string object_name
string arm_name
bool success
uint8 reason
# For people: what happened, with the numbers.
string message
# The (arm body, other body) pairs in contact at any time while the arm moved, the target
# aside, parallel arrays: touched_arm_bodies[i] touched touched_other_bodies[i]. Their
# length is the pick's arm contact count; empty when the arm never moved.
string[] touched_arm_bodies
string[] touched_other_bodies
