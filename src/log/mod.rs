//! ROS 2 inspection logs: rosbag2 files in MCAP storage with CDR-encoded sensor_msgs and tf2_msgs,
//! read, synchronised into frames with joint states, and written by the simulator.
