# The one source of the robot's geometry, limits and joint names.
# Read by the core (snake_shape_ros.params.load_robot), the controller, the pybullet bridge
# and the Dynamixel driver.  Model convention: see snake_shape_ros/core/geometry.py.
robot:
  n_joints: 8                  # n yaw joints, n + 1 links (paper Table I)
  half_link_length_m: 0.091    # l: every link is 2 l long (paper Table I)
  link_mass_kg: 0.45           # equal mass per link, at its centre (servos + frame)
  wheel_radius_m: 0.035        # passive wheel radius
  track_m: 0.10                # distance between the two wheels of a pair
  phi_limit_rad: 1.5707963267948966   # yaw joint limit |phi_i| <= phi_limit (pi/2)
  self_collision_distance_m: 0.18   # link centres (|i-j| >= 3) closer than this collide
  yaw_joint_names: [yaw_joint_1, yaw_joint_2, yaw_joint_3, yaw_joint_4,
                    yaw_joint_5, yaw_joint_6, yaw_joint_7, yaw_joint_8]
  # Pitch joint i lifts wheel pair i (on link i + 1) off the ground.
  pitch_joint_names: [pitch_joint_1, pitch_joint_2, pitch_joint_3, pitch_joint_4,
                      pitch_joint_5, pitch_joint_6, pitch_joint_7, pitch_joint_8]
  pitch_grounded_rad: 0.0      # pitch angle with the wheel pair on the ground
  pitch_lifted_rad: 0.35       # pitch angle that lifts the wheel pair off the ground
  pitch_limit_rad: 0.6         # |pitch| limit
  # Dynamixel MX-106 (Protocol 2.0, 12 V) actuator limits.
  servo_stall_torque_nm: 8.0
  servo_max_speed_rad_s: 4.71  # 45 rpm no-load
  # Pitch servo motion profile (MX-106 Profile Velocity 112 / Profile Acceleration 108), set by
  # the Dynamixel driver at start-up: a lift or a lowering of 0.35 rad then takes
  # 0.35 / 2.0 + 2.0 / 20 = 0.275 s (RobotParams.lift_time_s) instead of a full-speed snap.
  pitch_profile_velocity_rad_s: 2.0
  pitch_profile_acceleration_rad_s2: 20.0
