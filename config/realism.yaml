# Realism profiles of the pybullet bridge (sim_bridge parameter `realism`, default ideal).
# A profile lists only what differs from `ideal`, where every imperfection of bus, encoders,
# mocap and floor is off: dead-beat yaw servos up to the stall torque, no latency, exact joint
# states, exact mocap; the body and its pitch servos are the robot's in every profile.
# Every figure names its source; "estimate" marks a figure no datasheet gives.
# Fields and units: sim_bridge/realism.py (RealismSettings).  The robustness matrix
# (python -m snake_shape_ros.apps.robustness) doubles each group under `factors` one at a time.
profiles:
  ideal: {}
  hardware:
    # --- yaw servos (MX-106 2.0 in velocity mode, driven by the Dynamixel driver) ---------
    # Goal/Present Velocity unit 0.229 rpm = 0.023981 rad/s (ROBOTIS e-manual MX-106 2.0,
    # control table addr 104 and 128); `mx106` takes the driver's own constant.
    velocity_unit_rad_s: mx106
    # The Dynamixel driver adds the rounding remainder to the next write (`carry`,
    # snake_shape_ros/dynamixel/quantization.py) and re-sends the held rate every read cycle (100 Hz),
    # so the goal alternates between the two units around the asked rate within a few
    # cycles.  Measured in diagnostic runs (core controller on the plant in one process, the
    # robustness matrix's `short` pair, hardware): nearest rounding ended 0.527 rad off;
    # carry per command 0.009 rad, wheel slip 0.21 m; carry re-sent at 100 Hz 0.002 rad, 0.09 m.
    velocity_rounding: carry
    velocity_rewrite_hz: 100.0
    # Present Position: 4096 counts per turn = 1.534 mrad (e-manual, addr 132); `mx106` takes
    # the driver's own constant, so 1024 counts read pi/2 exactly, as on the robot.
    position_unit_rad: mx106
    # Velocity loop: the e-manual gives a PI loop (Velocity P 100, I 1920, addr 78/76) and no
    # time constant; 30 ms is an estimate of the loaded response (first-order lag).
    velocity_time_constant_s: 0.03
    # Torque-speed limit: linear from the stall torque (robot.yaml servo_stall_torque_nm, 8 N m;
    # e-manual 8.0 N m at 11.1 V) to zero at the no-load speed (servo_max_speed_rad_s, 45 rpm).
    torque_speed_limit: true
    # Command to motion: ROS hand-over ~0.5 ms + USB latency timer 1 ms (set by the udev rule
    # of doc/robot_pc.md) + SYNC_WRITE of 16 goal velocities at 1 Mbit/s: 14 + 16 x 5 = 94 bytes
    # = 0.94 ms + a read cycle in progress (mean ~1.5 ms of its 4.3 ms) + one servo control
    # cycle ~1 ms: about 5 ms.
    command_latency_s: 0.005
    # joint_states as the driver delivers them: 100 Hz (driver publish_rate_hz); each is
    # ~5 ms old: SYNC_READ request 30 bytes 0.3 ms + 16 replies x 19 bytes = 3.0 ms at
    # 1 Mbit/s + USB latency timer 1 ms + hand-over.
    joint_state_rate_hz: 100.0
    joint_state_latency_s: 0.005
    # --- lifting --------------------------------------------------------------------------
    # Every profile runs the robot's body (realism field `body`, default: robot.yaml
    # lift_mechanism; pitch_at_axle = the paper's body): "the passive wheel is coaxially placed
    # at the pitch joint" (Sec. II), the yaw joint units rigid in pitch
    # (sim_bridge/body_builder.py).  Its pitch servos follow the Profile Velocity and
    # Acceleration that the Dynamixel driver sets (robot.yaml; a 0.35 rad move takes
    # RobotParams.lift_time_s = 0.275 s), through the command latency and the torque-speed
    # limit above, and hold with the position loop's stiffness, robot.yaml
    # pitch_servo_stiffness_nm_per_rad (36.8 N m/rad, the MX-106's P gain; its source is there).
    # `body: carrier_arm` lifts each axle on an arm under a level link instead.
    # --- motion capture (typical optical system, e.g. OptiTrack Prime at 120 Hz) -----------
    mocap_rate_hz: 120.0
    mocap_position_noise_m: 0.0005     # rigid-body jitter ~0.5 mm (vendor: < 0.3 mm)
    mocap_yaw_noise_rad: 0.002         # ~0.1 degree for a head-sized marker set
    mocap_latency_s: 0.010             # 10-20 ms from capture to the ROS message:
    mocap_latency_jitter_s: 0.010      #   10 ms plus uniform 0-10 ms per frame
    mocap_dropout_probability: 0.02    # occluded frames
    # --- ground ---------------------------------------------------------------------------
    # Coulomb friction wheel-floor: rubber or urethane on vinyl / laminate / concrete
    # 0.5-1.0 (engineering tables); 0.8 here, 0.5 in the matrix's low-friction condition.
    wheel_friction: 0.8
    # Rolling resistance coefficient of small rubber wheels on a hard floor 0.01-0.03
    # (engineering tables); Bullet applies c_rr x wheel radius as rolling friction.
    wheel_rolling_resistance: 0.02

# The robustness matrix's "doubled" conditions: each group's fields multiplied by its
# factor (2 = twice as bad: a time constant, a latency, a noise; 0.5 for a speed).
factors:
  quantization: {velocity_unit_rad_s: 2, position_unit_rad: 2}
  velocity_loop: {velocity_time_constant_s: 2}
  latency: {command_latency_s: 2, joint_state_latency_s: 2}
  lift: {pitch_profile_time_scale: 2}           # a lift takes twice as long
  mocap: {mocap_position_noise_m: 2, mocap_yaw_noise_rad: 2, mocap_latency_s: 2, mocap_latency_jitter_s: 2, mocap_dropout_probability: 2}
  rolling_resistance: {wheel_rolling_resistance: 2}
