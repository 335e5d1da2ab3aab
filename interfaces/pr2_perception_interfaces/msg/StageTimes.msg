# Where one node's time went on one frame, so a user can see the bottleneck.
# header: the input cloud's header (its stamp identifies the frame).
std_msgs/Header header
string node
# Stage names and their durations, parallel arrays, in processing order.
string[] stages
float64[] milliseconds
# Total time from receiving the message to publishing the result.
float64 total_milliseconds
uint32 input_points
uint32 output_points
