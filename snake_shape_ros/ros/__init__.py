"""ROS helpers shared by the nodes: parameter declaration, message conversion, markers, spinning."""
