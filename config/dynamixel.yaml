# Dynamixel bus of the robot PC: serial port, baud rate and the servo ID map.
# One file for two readers:
#  - the driver's loader (snake_shape_ros.dynamixel.dynamixel_robot.load_bus_config) reads the
#    whole section, including the `joints` ID map; the node finds it through its `config_file`
#    parameter (default: this file);
#  - `--ros-args --params-file` gives the node its scalar parameters (port, baud_rate, ...).
# Joint names must be those of robot.yaml, every one of them, each with its own servo ID.
# Per joint: id (0..252), direction (+1 or -1: joint angle = direction * servo angle), zero_offset_rad
# (servo angle from the 2048-count centre at which the joint reads 0 [rad], default 0) and
# optional limits min_rad/max_rad [rad] (default +-phi_limit_rad for yaw, +-pitch_limit_rad
# for pitch; never wider than those).
dynamixel_driver:
  ros__parameters:
    port: /dev/ttyUSB0        # better: the stable /dev/serial/by-id/usb-FTDI_... link
    baud_rate: 1000000        # must match every servo (MX-106 2.0 factory default: 57600)
    joints:
      yaw_joint_1:
        id: 1
        direction: 1
        zero_offset_rad: 0.0
      yaw_joint_2:
        id: 2
        direction: 1
        zero_offset_rad: 0.0
      yaw_joint_3:
        id: 3
        direction: 1
        zero_offset_rad: 0.0
      yaw_joint_4:
        id: 4
        direction: 1
        zero_offset_rad: 0.0
      yaw_joint_5:
        id: 5
        direction: 1
        zero_offset_rad: 0.0
      yaw_joint_6:
        id: 6
        direction: 1
        zero_offset_rad: 0.0
      yaw_joint_7:
        id: 7
        direction: 1
        zero_offset_rad: 0.0
      yaw_joint_8:
        id: 8
        direction: 1
        zero_offset_rad: 0.0
      pitch_joint_1:
        id: 11
        direction: 1
        zero_offset_rad: 0.0
      pitch_joint_2:
        id: 12
        direction: 1
        zero_offset_rad: 0.0
      pitch_joint_3:
        id: 13
        direction: 1
        zero_offset_rad: 0.0
      pitch_joint_4:
        id: 14
        direction: 1
        zero_offset_rad: 0.0
      pitch_joint_5:
        id: 15
        direction: 1
        zero_offset_rad: 0.0
      pitch_joint_6:
        id: 16
        direction: 1
        zero_offset_rad: 0.0
      pitch_joint_7:
        id: 17
        direction: 1
        zero_offset_rad: 0.0
      pitch_joint_8:
        id: 18
        direction: 1
        zero_offset_rad: 0.0
