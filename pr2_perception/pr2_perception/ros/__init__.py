"""The ROS 2 layer every node shares (perception nodes and the simulator node alike):
process start-up, parameters, diagnostics, QoS profiles and PointCloud2 conversion."""
