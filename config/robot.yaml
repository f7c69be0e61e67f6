# The one source of the robot's geometry, limits and joint names.
# Read by the core (snake_shape_ros.params.load_robot), the controller, the pybullet bridge
# and the Dynamixel driver.  Model convention: see snake_shape_ros/core/geometry.py.
robot:
  n_joints: 8                  # n yaw joints, n + 1 links (paper Table I)
  half_link_length_m: 0.091    # l: every link is 2 l long (paper Table I)
  link_mass_kg: 0.45           # equal mass per link (servos + frame); the link centre is its centre of mass
  # Of links 2..n+1, the share of the mass at the axle (pitch servo and wheels); the rest is
  # spread evenly along the link (yaw servo, brackets).  Estimate: one of the link's two MX-106
  # (0.165 kg) and the wheel pair (~0.06 kg) at the axle, of 0.45 kg.
  link_mass_axle_fraction: 0.5
  wheel_radius_m: 0.035        # passive wheel radius
  track_m: 0.10                # distance between the two wheels of a pair
  phi_limit_rad: 1.5707963267948966   # yaw joint limit |phi_i| <= phi_limit (pi/2)
  self_collision_distance_m: 0.18   # link centres (|i-j| >= 3) closer than this collide
  yaw_joint_names: [yaw_joint_1, yaw_joint_2, yaw_joint_3, yaw_joint_4,
                    yaw_joint_5, yaw_joint_6, yaw_joint_7, yaw_joint_8]
  # Pitch joint i sits at the axle of wheel pair i, in the middle of link i + 1 (paper Sec. II).
  # With lift_mechanism pitch_at_axle (the paper's robot) a mode is lifted by a posture of all
  # pitch joints together (snake_shape_ros/core/posture.py); with carrier_arm pitch joint i
  # swings a wheel carrier and lifts pair i alone, by pitch_lifted_rad.
  pitch_joint_names: [pitch_joint_1, pitch_joint_2, pitch_joint_3, pitch_joint_4,
                      pitch_joint_5, pitch_joint_6, pitch_joint_7, pitch_joint_8]
  lift_mechanism: pitch_at_axle   # pitch_at_axle | carrier_arm
  pitch_grounded_rad: 0.0      # carrier_arm: pitch angle with the wheel pair on the ground
  pitch_lifted_rad: 0.35       # carrier_arm: pitch angle that lifts the wheel pair off the ground
  pitch_limit_rad: 0.6         # |pitch| limit
  # pitch_at_axle: lowest wheel bottom of a lifted pair above the floor in its posture.  It must
  # exceed the pair's sag under load (under 1 mm with pitch_load_compensation) and a floor's
  # unevenness.  The paper lifts "slightly": every pitch angle of a posture grows with it, and
  # on a curved body so does the sideways motion of the grounded wheels at each switch (their
  # axles roll).  pybullet, hardware, one switch at rest on a curled shape, the posture's
  # spreads free (python -m snake_shape_ros.tools.switch_kick): the head moved 5.2-5.7 mm at
  # 5 mm clearance, 12.9-14.0 mm at 10 mm, 30.7-40.9 mm at 20 mm.  7.5 mm, from the measured
  # trade-off (the core controller on the plant, hardware, Fig. 5, mocap seeds 0-2: head max
  # 6.8-8.1 mm / 0.018-0.019 rad and final error 0.019-0.022 rad at 7.5 mm, 8.9-9.4 mm /
  # 0.020-0.021 rad and 0.023-0.052 rad at 10 mm; 5 mm: 10.2 mm, 0.163 rad, since fewer
  # postures pass the sag check), and make benchmark: 498/500 at 7.5 mm, 492/500 at 10 mm.
  lift_clearance_m: 0.0075
  # Underside of the link bodies above the floor with every wheel down (wheel radius less half
  # the 40 mm body height): the head and the tail must keep it above zero under load.
  body_ground_clearance_m: 0.015
  # Screen of the postures: a posture's static pitch torques stay within this share of the stall
  # torque.  0.6, below the 0.8 that the servos' measured peaks are held to, leaves room for the
  # dynamic part of a lift (the profile's acceleration) and for the masses being estimates.
  pitch_torque_fraction: 0.6
  # Position loop of the MX-106 (Position P Gain 800, I and D 0; e-manual addr 84): KPP = 800 / 128
  # per count into PWM, 885 = 100 % = the stall torque: 8 N m x 6.25 x 651.9 counts/rad / 885.
  pitch_servo_stiffness_nm_per_rad: 36.8
  # Add each servo's static deflection under the body's weight (torque / stiffness) to its
  # command, so that the loaded body takes the posture.  Without it, at 36.8 N m/rad, lifting
  # pair 1 lets the head sag onto the floor and the moment lifts pair 3 (core/posture.py).
  pitch_load_compensation: true
  # Wheel-floor contact stiffness of the load model: it shares the load among more than three
  # wheels (tyre and floor compliance; estimate for small rubber wheels).
  wheel_contact_stiffness_n_per_m: 20000.0
  # With load compensation the commands also choose how the weight is shared on more than three
  # wheels (the servos' torques decide it).  rigid: as by a body rigid in pitch.  least_torque:
  # the least squared pitch torques that keep min_pair_load_n on every grounded pair (the rigid
  # sharing where none does).  Fig. 5 on the pybullet plant, hardware, 7.5 mm clearance, mocap
  # seeds 0-2 (python -m snake_shape_ros.tools.plant_run --pair fig5 --seed S [--robot this
  # file with least_torque]): rigid head 6.8-8.1 mm / 0.018-0.019 rad, final joint error
  # 0.019-0.022 rad; least_torque 8.7-9.1 mm / 0.022-0.023 rad, 0.127-0.133 rad, its postures
  # putting wheel pairs on or off the floor against the mode.  make benchmark prefers
  # least_torque (it admits more modes): 499/500 accepted, median 71 s, against 498/500 and
  # 75 s.
  load_sharing: rigid
  # The least floor force on a grounded pair that holds the body (a pair holds its no-slip
  # constraint only by friction): a feasible posture has at least three such pairs,
  # least_torque keeps it on every grounded pair, and the controller's hold_min counts only
  # those pairs.  Well above the ~0.3 N that one count of an MX-106 shifts over a link; about a
  # quarter of a link's weight.
  min_pair_load_n: 1.0
  # A grounded pair that the load model leaves this close above the floor counts as down: the
  # model is first order in the pitch angles (~0.2 rad: mm over a link), and a tyre gives that
  # much.  Far below lift_clearance_m, the height a lifted pair must clear.
  wheel_contact_tolerance_m: 0.001
  # Dynamixel MX-106 (Protocol 2.0, 12 V) actuator limits.
  servo_stall_torque_nm: 8.0
  servo_max_speed_rad_s: 4.71  # 45 rpm no-load
  # Pitch servo motion profile (MX-106 Profile Velocity 112 / Profile Acceleration 108), set by
  # the Dynamixel driver at start-up: a lift or a lowering of 0.35 rad then takes
  # 0.35 / 2.0 + 2.0 / 20 = 0.275 s (RobotParams.lift_time_s) instead of a full-speed snap.
  pitch_profile_velocity_rad_s: 2.0
  pitch_profile_acceleration_rad_s2: 20.0
