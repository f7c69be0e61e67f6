"""Dynamixel MX-106 (Protocol 2.0) back end: control table, bus access and the robot interface.

This package imports no ROS package; the ROS node is :mod:`snake_shape_ros.nodes.dynamixel_driver_node`.
"""
