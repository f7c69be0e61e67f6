"""ROS 2 nodes, one node class per file: controller, Dynamixel driver, bag recorder, demo monitor."""
