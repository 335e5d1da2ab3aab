# One object found on the table.
# label is empty until the classifier has named the cluster.
string label
# Classifier confidence in [0, 1]; 0 when unlabelled.
float32 confidence
# Mean of the object's points, in the cloud's frame.
geometry_msgs/Point centroid
# The object's own points.
sensor_msgs/PointCloud2 cloud
