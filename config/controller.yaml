# Parameters of the `controller` node, and the one source of the paper's gain profiles.
# The core reads the profiles from here too (snake_shape_ros.params.load_profile), so the
# kinematic simulator, the benchmark and the node share every number.
controller:
  ros__parameters:
    profile: experiment          # active gain profile: simulation | experiment | paper
    robot_config: ""             # robot.yaml path; empty = the package's config/robot.yaml
    head_frame_id: world         # frame_id expected on head_pose (mocap frame)
    sensor_timeout_s: 0.5        # head pose / joint states older than this abort a goal
    # The acceptance check takes the head error of the mean pose over 0.5 s: the largest of the
    # raw poses adds about 4 standard deviations of mocap noise (8 mrad of yaw at the hardware
    # profile's 2 mrad), a mean of 60 poses at 120 Hz about 1 mrad. Under shape control the head
    # moves a few mm/s at most, so the mean lags it by under a millimetre (the naive baseline's
    # head, sliding at ~100 mm/s, is judged 354 against 367 mm). 0 = each pose as it came.
    head_verdict_window_s: 0.5
    default_time_limit_s: 0.0    # goal time limit when the goal gives none; 0 = none

    # Paper Table I (Section V simulation), sampling 0.02 s, with the project's additions and
    # speed-ups (each marked; `paper` below is Table I without them).
    simulation:
      sampling_time_s: 0.02
      switching_period_s: 1.0      # Delta T (Table I: 3 s): with the input step bound, 1 s cut the median from 78 to 66 s (3 s had let trial 147 reach d_min 0.081 m)
      c_phi_rad: 0.7853981633974483   # pi/4, activation angle of V_L
      d0_m: 0.27                   # activation distance of V_c
      a_l: 2.1
      a_c: 670.0
      a_s: 0.002
      a_g: 0.0                     # target attraction V_g of the rear joints (not in the paper): see core/cost.py
      a_scp: 0.001                 # Table I: 1e-4; more reward for SCP progress in (25)
      k0_rad: 0.7853981633974483   # pi/4, activation margin of k_t (28)
      k_eta: 2.0                   # k'_eta of (16)
      null_space_rate_limit_rad_s: 1.0   # |u_ker| bound near singular shapes (not in the paper)
      collision_brake_m: 0.1801    # self-collision brake, d_s: pairs the phase moves keep d_dot >= -rate (d - d_s); 0.1 mm above the 0.18 m criterion (not in the paper)
      collision_brake_rate: 10.0   # [1/s]; 2 /s bound far from d_s and made u chatter (n = 12 trial 71: 0.83 rad/s steps)
      input_step_limit_rad_s2: 2.0   # |u_k - u_k-1| <= 2 rad/s^2 x 0.02 s by a common scale of u (not in the paper)
      limit_guard_rad_s2: 1.0      # joint limit guard (not in the paper): see core/input_step.py
      head_feedback_ignores_k_t: false   # the kinematic plant's head hardly needs feedback (as the paper)
      k_gains: [4.0, 4.0, 4.0, 2.0]   # K'_sigma = diag(x0, y0, theta0, SCP); Table I diag(1, 1, 0.5, 2)
      u_limit_rad_s: 0.7853981633974483   # pi/4
      eps_p_rad: 0.005             # convergence test (18); not in the paper
      cam_min_duration_s: 1.0      # cam curve of the next SCP's reference; not in the paper
      cam_peak_rate_rad_s: 0.6     # 0.75 made 5 samples pass a joint limit and 2 switch steps > 0.05 rad/s
      cam_waits_for_input_limit: true   # the cam slows while (30) scales u down (not in the paper)
      shift_on_cam_tail: true      # shift once (18) holds and the cam tail is slow (not in the paper)
      shift_on_convergence: true   # (18) is tested at every sample; a shift restarts the switching clock (not in the paper)
      # The paper's deviations as switches (doc/results.md, "The paper's deviations, one switch at a time",
      # seed 0, 100 trials each): without the feedforward 100/100 accepted but elapsed median/max 80/176 s
      # against 70/135 s; with the cam on time 89/100 accepted (11 deadlocks); with V_c over j >= 1
      # (first 40 trials) 40/40 but d_min 0.1849 m against 0.1895 m.
      scp_feedforward: true        # the cam's rate in (10), scaled by k_t (not in the paper: (17) has none)
      cam_waits_for_k_t: true      # the cam advances at k_t / T (not in the paper: k_t scales the gain only)
      collision_cost_head: true    # V_c also sums the head centre, j = 0 (not in the paper: j >= 1)
      prediction_step_s: 0.3       # Euler step of the mode-selection prediction (21)-(25)
      stability_margin_m: 0.005    # COG this far inside the support polygon (the paper's (22): inside); 0 gave 40/40, elapsed 67.5/132 s against 69.5/135 s (first 40 trials, within their spread): kept as the experiment profile's buffer against tipping
      min_grounded_wheels: 3
      max_lifted_run: 0   # 0: no limit, as the paper
      transition_support: false   # lifts are instantaneous in the kinematic model
      transition_constraints: false   # so are the switches
      posture_horizon: false      # the kinematic plant stays on the mode's wheels, posture or not
      posture_reselection: false
      slide_limit_m: 0.0           # the kinematic plant does not slide
      slide_limit_rad: 0.0
      hold_min: 0.0                # the kinematic plant holds every grounded pair
      slide_compensation: false   # the kinematic plant does not slide
      mode_table: all              # all | paper_table_ii
      selection: fast              # fast | exhaustive (the reference): see core/selection.py
      selection_keep: 16           # fast: candidates predicted over the full horizon per round
      # fast: ranking budget, candidates x Euler steps; exhaustive while candidates x 5 fit (phase 1:
      # n <= 12, 1,981 x 5 at n = 12).  With the ranking's k_eta as the full prediction's (start value)
      # and this budget the fast choice at n = 16 was the exhaustive mode or within 1 % of its cost in
      # 95.0 % of 200 phase-1 states, against 87.5 % with 6000 and each step's mean k_eta
      # (doc/results/selection_agreement_n16.json).
      selection_budget: 12000
      selection_mean_gain: false
      selection_lead_samples: 1    # the benchmark selects inside the step
      # No candidate meets (22)-(23): the kinematic benchmark takes the least-violating mode,
      # as the paper does (doc/method.md, "Mode selection").
      infeasible_policy: least_violating
      head_deadband_m: 0.0         # no dead zone on the head feedback in the kinematic simulation
      head_deadband_rad: 0.0
      shape_guard_rad: 0.0         # shape guard off (not in the paper): see core/phases.py
      shape_guard_deadband_m: 0.0
      shape_guard_deadband_rad: 0.0
      final_tolerance_rad: 0.01    # refinement sweep (not in the paper): see core/phases.py
      max_sweeps: 1
      # Acceptance (core/acceptance.py): a goal counts only with the head within these at all times,
      # the final error within accept_final_rad, no joint past its limit and d_min >= d_s.  The
      # refinement aims at final_tolerance_rad, half of the final line, as the head dead zone is
      # half of the head's (a target at its own pass line would be met by construction).
      accept_head_position_m: 0.01
      accept_head_yaw_rad: 0.02
      accept_final_rad: 0.02
      goal_preview: true           # run the goal on the kinematic model first; fall back to V_g (not in the paper)
      preview_fallback_a_g: [3.0]  # n = 16 seed 0 trial 0 deadlocks with a_g = 0 and succeeds with 3
      hold_compensation: true      # u at the middle of the hold interval (not in the paper)
      actuation_delay_s: 0.0        # the kinematic plant moves at once
      relief_margin_rad: 0.15      # deadlock recovery (not in the paper): see core/phases.py
      relief_min_progress_rad: 0.05
      relief_swing_rad: 1.5707963267948966
      max_reliefs_per_phase: 20
      deadlock_timeout_s: 60.0
      defer_timeout_s: 10.0        # phase deferral (not in the paper): see core/phases.py
      max_deferrals: 2
      time_limit_s: 600.0
      head_pose: [0.0, 0.0, 3.141592653589793]   # w_d of Table I, the simulator's head pose
    # Paper Section VI experiment: 0.2 s sampling, a_c = 67, K' = diag(1, 1, 0.5, 0.5), k'_eta = 1.
    # Faster than the paper's values (Fig. 5 through pybullet in about 54 s against 99 s): the
    # values marked below, chosen over pybullet runs in the ideal and the hardware realism.
    experiment:
      sampling_time_s: 0.2
      switching_period_s: 2.0      # Table I: 3 s
      c_phi_rad: 0.7853981633974483
      d0_m: 0.27
      a_l: 2.1
      a_c: 67.0
      a_s: 0.002
      a_g: 0.0
      a_scp: 0.0001
      k0_rad: 0.7853981633974483
      k_eta: 1.0
      null_space_rate_limit_rad_s: 0.0   # off: in pybullet at 0.2 s it made the final shape worse
      collision_brake_m: 0.1801    # the faster cam took fig5_initial -> arc_90_left to d_min 0.177 m without it
      collision_brake_rate: 2.5    # [1/s]; 0.5 / dt, so that one 0.2 s sample cannot overshoot d_s
      input_step_limit_rad_s2: 2.0   # as the simulation profile: at most 0.4 rad/s per 0.2 s sample
      limit_guard_rad_s2: 1.0      # as the simulation profile
      # k_t (28) near a rear joint's limit also weakened the head's feedback (to 0.04-0.24 of its gains
      # while the head slid 20 mm on the paper's body, Section V pair 3); the guard bounds the joints, so
      # here k_t weakens the SCP's tracking only (not in the paper; doc/method.md)
      head_feedback_ignores_k_t: true
      k_gains: [1.0, 1.0, 0.5, 0.5]
      u_limit_rad_s: 0.5           # Table I: pi/4; 0.5 cut the hardware-realism wheel slip peak from 0.031 to 0.012 m/s
      eps_p_rad: 0.005
      cam_min_duration_s: 1.0      # was 3 s / 0.2 rad/s; faster cams left 0.03-0.17 rad in pybullet until transition_support
      cam_peak_rate_rad_s: 0.4
      cam_waits_for_input_limit: true
      shift_on_cam_tail: true
      shift_on_convergence: false  # on, a 0.1 rad goal on the kinematic model ended 0.022 rad off (0.016 off)
      scp_feedforward: true        # as the simulation profile (measured there)
      cam_waits_for_k_t: true
      collision_cost_head: true
      prediction_step_s: 0.3
      stability_margin_m: 0.005
      min_grounded_wheels: 3
      max_lifted_run: 3   # no four adjacent pairs lifted: the hardware realism slipped the head there (doc/method.md); restricts every table, "exhaustive" included (phase 1: 91 of 99 candidates at n = 8)
      transition_support: true    # a lift takes 0.3 s: the wheels grounded in both modes carry the body meanwhile (not in the paper)
      # A switch's pitch move takes 0.3-0.4 s, more than a sample: meanwhile u keeps the constraints of
      # every wheel down in either mode, so neither the wheels still going up nor those coming down
      # skid (not in the paper).
      transition_constraints: true
      # A mode's posture slides the curled body a few mm on the floor and turns it a few mrad, and
      # undoes it when the pairs come down, without a joint turning (core/slide.py): the head
      # feedback takes that slide as part of its reference instead of turning finished joints
      # against it (not in the paper).  Core controller on the plant, hardware, Fig. 5, mocap
      # seeds 0-4 (python -m snake_shape_ros.tools.plant_run --pair fig5 --seed S [--gains
      # slide_compensation=false]): head 5.9-6.8 mm / 0.012-0.020 rad, final joint error
      # 0.013-0.023 rad, 4 of 5 within every target; without it 6.8-8.7 mm / 0.018-0.019 rad,
      # 0.019-0.033 rad, 2 of 5.
      slide_compensation: true
      # A grounded pair's load changes with the shape: a posture feasible at t_k can fail within
      # Delta T, and the body then runs on other wheels than the mode's (pybullet, Section V pair
      # 2: 24 mm of head skid per sample).  The selection prefers a mode whose posture lasts the
      # predicted period, and a mode whose posture fails within its period is selected again at
      # once (not in the paper).
      posture_horizon: true
      posture_reselection: true
      # A mode's posture slides the head (core/slide.py), and the head feedback holds the head to
      # its reference plus that slide: the slide is head error while the mode is in force.  Of the
      # cheapest modes with a posture, the selection prefers one whose slide stays within half of
      # the acceptance box (accept_head_position_m / accept_head_yaw_rad) (not in the paper).
      slide_limit_m: 0.005
      slide_limit_rad: 0.01
      # A grounded pair holds its no-slip constraint only by friction: of the cheapest modes with
      # a posture, the selection prefers one whose pairs with min_pair_load_n (robot.yaml) on them
      # hold the body by themselves (SnakeModel.hold_sigma; not in the paper).
      hold_min: 0.1
      mode_table: all
      selection: fast
      selection_keep: 16
      selection_budget: 6000
      selection_mean_gain: true
      # The node starts each selection this many samples ahead (0.2 s each): enough for n <= 12 on
      # the results page's machine; n = 16 needs 2 (slowest selection 213 ms, doc/results.md).
      selection_lead_samples: 1
      # On the robot a mode predicted to tip over or to pass a joint limit is not applied: the
      # body holds (u = 0, every wheel down) until a candidate is feasible again.
      infeasible_policy: hold
      # The head feedback acts only outside this dead zone, half of the acceptance box
      # (accept_head_position_m / accept_head_yaw_rad below): a zone as wide as the box would
      # leave the head unheld inside it.  Measured on the paper's body (core controller on the
      # plant, hardware, Fig. 5 / short): 2 cm / 0.05 rad head 13.4 / 10.2 mm, final 0.002 /
      # 0.003 rad; 5 mm / 0.01 rad head 11.0 / 8.6 mm, final 0.075 / 0.042 rad; no zone head
      # 15.3 / 8.5 mm, final 0.148 / 0.147 rad.  The head's largest error comes from the posture
      # changes (a curled body slides 5-17 mm per lift), not from the zone.
      head_deadband_m: 0.005
      head_deadband_rad: 0.01
      # Shape guard (not in the paper): once a finished joint is shape_guard_rad off, the head
      # feedback takes the wider zones below.  Off (0): the zones above are already the target box.
      shape_guard_rad: 0.0         # was 0.015
      shape_guard_deadband_m: 0.015
      shape_guard_deadband_rad: 0.04
      final_tolerance_rad: 0.01
      max_sweeps: 2                # one refinement sweep (core/phases.py): the head feedback turns finished joints
      # Acceptance (core/acceptance.py): a goal counts only with the head within these at all times,
      # the final error within accept_final_rad, no joint past its limit and d_min >= d_s.  The
      # refinement aims at final_tolerance_rad, half of the final line, as the head dead zone is
      # half of the head's (a target at its own pass line would be met by construction).
      accept_head_position_m: 0.01
      accept_head_yaw_rad: 0.02
      accept_final_rad: 0.02
      goal_preview: true           # the kinematic model of the robot, before it moves (not in the paper)
      preview_fallback_a_g: [3.0]
      hold_compensation: true      # u at the middle of the hold interval (not in the paper)
      # From a measured state to the motion its input makes (core/controller.py):
      # joint states 5 ms late plus half their 10 ms period, 5 ms command latency and the
      # MX-106 velocity loop's 30 ms time constant (config/realism.yaml, hardware).
      actuation_delay_s: 0.045
      relief_margin_rad: 0.15      # deadlock recovery (not in the paper): see core/phases.py
      relief_min_progress_rad: 0.05
      relief_swing_rad: 1.5707963267948966
      max_reliefs_per_phase: 20
      deadlock_timeout_s: 60.0
      defer_timeout_s: 10.0        # as the simulation profile
      max_deferrals: 2
      time_limit_s: 600.0
      head_pose: [0.0, 0.0, 3.141592653589793]
    # Paper Table I exactly, none of the project's additions: no hold compensation, no head dead
    # zone, no bound on the null-space rate, no relief phases, no refinement sweep, no cam waiting
    # for k_t or the input limit, no SCP feedforward ((17)), V_c over j >= 1 ((19)), the COG
    # merely inside the support polygon ((22)), no phase shift on a cam tail.  The paper gives no
    # cam curve and no epsilon_p: the cam is ours (1.5 s at least, 0.4 rad/s peak; the simulation
    # profile's is 1.0 s / 0.6 rad/s), epsilon_p the other profiles' 0.005 rad.  For the
    # reproduction-vs-improvement table.
    paper:
      sampling_time_s: 0.02
      switching_period_s: 3.0
      c_phi_rad: 0.7853981633974483
      d0_m: 0.27
      a_l: 2.1
      a_c: 670.0
      a_s: 0.002
      a_g: 0.0                     # off: not in the paper
      a_scp: 0.0001
      k0_rad: 0.7853981633974483
      k_eta: 2.0
      null_space_rate_limit_rad_s: 0.0
      collision_brake_m: 0.0       # off: not in the paper
      collision_brake_rate: 10.0
      input_step_limit_rad_s2: 0.0
      limit_guard_rad_s2: 0.0      # off: not in the paper
      head_feedback_ignores_k_t: false   # (27): K_sigma = k_t K' for the head too
      k_gains: [1.0, 1.0, 0.5, 2.0]
      u_limit_rad_s: 0.7853981633974483
      eps_p_rad: 0.005
      cam_min_duration_s: 1.5
      cam_peak_rate_rad_s: 0.4
      cam_waits_for_input_limit: false
      shift_on_cam_tail: false
      shift_on_convergence: false  # (18) at the switching times only, as the paper
      scp_feedforward: false       # (17): the desired velocity is zero, the SCP follows the cam by feedback
      cam_waits_for_k_t: false     # the cam runs on time
      collision_cost_head: false   # V_c of (19): j = 1 .. i - 3
      prediction_step_s: 0.3
      stability_margin_m: 0.0      # (22): the COG inside the support polygon
      min_grounded_wheels: 3
      max_lifted_run: 0   # 0: no limit (not in the paper)
      transition_support: false   # not in the paper
      transition_constraints: false   # not in the paper
      posture_horizon: false      # not in the paper
      posture_reselection: false  # not in the paper
      slide_limit_m: 0.0          # not in the paper
      slide_limit_rad: 0.0
      hold_min: 0.0               # not in the paper
      slide_compensation: false   # not in the paper
      mode_table: all
      selection: exhaustive        # the paper compares J over every candidate (21)
      selection_keep: 16           # unused with exhaustive; every profile holds every field
      selection_budget: 6000
      selection_mean_gain: true    # unused with exhaustive
      selection_lead_samples: 1
      infeasible_policy: least_violating   # as the paper's selection would
      head_deadband_m: 0.0
      head_deadband_rad: 0.0
      shape_guard_rad: 0.0
      shape_guard_deadband_m: 0.0
      shape_guard_deadband_rad: 0.0
      final_tolerance_rad: 0.01
      max_sweeps: 1
      # Acceptance (core/acceptance.py): a goal counts only with the head within these at all times,
      # the final error within accept_final_rad, no joint past its limit and d_min >= d_s.  The
      # refinement aims at final_tolerance_rad, half of the final line, as the head dead zone is
      # half of the head's (a target at its own pass line would be met by construction).
      accept_head_position_m: 0.01
      accept_head_yaw_rad: 0.02
      accept_final_rad: 0.02
      goal_preview: false          # not in the paper
      preview_fallback_a_g: [3.0]  # unused with goal_preview false; every profile holds every field
      hold_compensation: false
      actuation_delay_s: 0.0
      relief_margin_rad: 0.15
      relief_min_progress_rad: 0.05
      relief_swing_rad: 1.5707963267948966
      max_reliefs_per_phase: 0
      deadlock_timeout_s: 60.0
      defer_timeout_s: 0.0         # off: not in the paper
      max_deferrals: 0
      time_limit_s: 600.0
      head_pose: [0.0, 0.0, 3.141592653589793]
