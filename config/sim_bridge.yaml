# Parameters of the `sim_bridge` node (pybullet simulation of the snake), with their defaults.
# Run: python -m sim_bridge.bridge_node --ros-args --params-file config/sim_bridge.yaml
# The robot's geometry, limits and joint names come from robot.yaml (robot_config), never here.
# Parameters marked "reset" take effect at the next sim/reset call; the others are read-only.
sim_bridge:
  ros__parameters:
    robot_config: ""               # robot.yaml path; empty = the package's config/robot.yaml
    gui: false                     # pybullet GUI (needs a display); false = headless DIRECT
    lockstep: false                # true: physics advances chunk by chunk, paced by the yaw commands
    physics_rate_hz: 240           # physics steps per second of sim time
    lockstep_period_s: 0.2         # chunk = the controller's sampling period (a whole number of steps)
    lockstep_wait_s: 2.0           # wall time to wait for a yaw command before advancing anyway
    lockstep_clock_delay_s: 0.005  # wall time between a chunk's last states and its /clock
    real_time_factor: 1.0          # real-time mode: sim seconds per wall second
    real_time_max_lag_s: 0.02      # real-time mode: further behind the wall clock re-times (no catch-up burst)
    command_timeout_s: 0.5         # yaw command watchdog [s of sim time]
    joint_state_rate_hz: 100.0     # joint_states rate in sim time
    wheel_friction: 1.5            # lateral friction of the wheels (ground 1.0; Bullet multiplies)
    frame_id: world                # frame_id of head_pose and sim/head_pose_truth
    mocap_rate_hz: 120.0           # head_pose rate in sim time (reset)
    mocap_position_noise_m: 0.0    # white noise std on x, y, z (reset)
    mocap_yaw_noise_rad: 0.0       # white noise std on the yaw (reset)
    mocap_latency_s: 0.0           # publication delay; stamps stay the capture times (reset)
    mocap_dropout_probability: 0.0 # share of frames lost (reset)
    mocap_seed: 0                  # seed of noise and dropouts (reset)
    # Realism of the simulated hardware: a profile of config/realism.yaml (ideal | hardware;
    # every figure and its source are there).  A profile's non-zero mocap, joint-state and
    # friction figures replace the parameters above.  Read at start.
    realism: ideal
    realism_config: ""             # profiles file; empty = the package's config/realism.yaml
    realism_overrides: ""          # "field=value,..." replacing profile fields (robustness matrix)
    wheel_slip_rate_hz: 20.0       # rate in sim time of sim/wheel_slip (lateral slip of grounded pairs), sim/wheel_contacts, sim/pitch_torque_peak
    initial_head_pose: [0.0, 0.0, 3.141592653589793]   # [x0, y0, theta0] at start and reset (Table I w_d)
    # initial_joint_angles: n yaw angles [rad] at start and reset; default all zeros (straight).
