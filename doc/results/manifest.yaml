# The results page (doc/results.md) and the README's headline table, made from this file by
# `make report` (python -m snake_shape_ros.tools.report); `make report` again changes nothing.
#
# One entry per section, in page order:
#   title:     the heading; its anchor (doc/results.md#...) is the GitHub / MyST slug of it
#   renderer:  benchmark | run | robustness | demo | bag | selection_scaling | selection_agreement | switch_kick |
#              host_noise |
#              jitter | shape_transitions (snake_shape_ros/tools/report.py, RENDERERS)
#   artifacts: JSON files of this folder; every figure of the section is read from them.  A file
#              name, or {file: ..., label: ..., command: ...}: the label names its column or row,
#              the command is used when the file's provenance block has none
#   plots:     PNG files of this folder shown under the section (optional)
#   files:     other files of this folder the section links, such as a script (optional)
#   text:      what the section shows, for a reader (optional)
#   headline:  the label of its row in the README's headline table (optional, at most 10)
#
# A file of this folder that no section cites fails `report --check` and test/test_report.py.
page:
  title: Results
  intro: >
    Every figure on this page is read from the JSON files in `doc/results/` by `make report`
    (`python -m snake_shape_ros.tools.report`), which also writes the headline table of the
    README. Each section ends with its files, the command that made each, the commit it was
    measured on and the machine. Where a file says "machine not recorded", its commit is the one
    that added the file to the repository.
    Kinematic runs repeat to the last digit on any machine; wall and CPU times depend on the
    machine and its load.

sections:
  - title: Fig. 5 shape change, kinematic
    renderer: run
    headline: The paper's Fig. 5 shape change (kinematic simulator)
    text: >
      The shape change of the paper's Fig. 5, from `fig5_initial` to `fig5_target`, on the
      kinematic simulator with the `simulation` profile (0.02 s sampling). The head stays where
      it is while the SCP moves from head to tail; top: joint angles against their targets, below:
      the head's position and yaw errors and the lift pattern.
    artifacts: [fig5_kinematic.json]
    plots: [fig5_kinematic.png]

  - title: Section V benchmark
    renderer: benchmark
    headline: "Section V benchmark: 500 random shape changes (`make benchmark`)"
    text: >
      The paper's Section V benchmark: 500 random pairs of initial and target shapes (seed 0, every
      joint uniform within its limits, no two links closer than 0.18 m), each run on the kinematic
      simulator with the `simulation` profile and the goal preview the controller node runs. The
      file is the summary of `--out` (the same JSON without `per_trial`, also printed). The
      second column is the same benchmark with `load_sharing: least_torque` (a copy of
      `config/robot.yaml` with that line changed, given with `--robot`). The plot
      shows per trial the largest joint angle, the smallest self-distance, the time to finish, the
      head error and the time spent per phase.
    artifacts:
      - {file: benchmark_seed0_summary.json, label: "`load_sharing: rigid` (default)"}
      - {file: benchmark_seed0_least_torque_summary.json, label: "`load_sharing: least_torque`"}
    plots: [benchmark_seed0.png]

  - title: The paper's method as written
    renderer: benchmark
    headline: The paper's method as written (`paper` profile)
    text: >
      The `paper` profile is the paper's Table I and equations with none of this package's
      additions: no hold compensation, head dead zone, bound on the input step or null-space rate,
      self-collision brake, relief phases or refinement sweep; no SCP feedforward ((17): the
      desired velocity is zero), k_t scaling the feedback gain only (the cam runs on time), V_c
      over j ≥ 1 (19) and the centre of gravity merely inside the support polygon (22). The same
      500 trials against the `simulation` profile. A trial counts as succeeded only when it is
      accepted: the phases done, the final error within `accept_final_rad`, the head within its
      tolerance, no joint past its limit and d_min ≥ d_s, all from the simulator's state. The
      paper counts a trial as a success when it converged, the row "accepted: phases" here
      (without a refinement sweep the finished joints drift, so most of those miss the final
      shape). The paper reports 496 of 500 successes (4 deadlocks), elapsed 27 to 180 s and a
      smallest self-distance of 0.18 m. Without relief phases a rear joint at its limit stops the
      SCP, most often in phase 1.
    artifacts:
      - {file: benchmark_seed0_paper_summary.json, label: "`paper` profile"}
      - {file: benchmark_seed0_summary.json, label: "`simulation` profile"}
    plots: [benchmark_seed0_paper.png]

  - title: The paper's deviations, one switch at a time
    renderer: benchmark
    text: >
      Each of the package's departures from the paper's equations is a named switch of the
      profiles: `scp_feedforward` (the cam's rate in (10); the paper's (17) sets the desired
      velocity to zero), `cam_waits_for_k_t` (the cam advances at k_t / T; in the paper k_t of
      (27)-(28) scales the feedback gain only), `collision_cost_head` (V_c also over the head
      centre; the paper's (19) sums j ≥ 1) and `stability_margin_m` (the paper's (22) asks the
      centre of gravity inside the support polygon). Each column turns one of them from the
      `simulation` profile's setting to the paper's (`benchmark --set`), on the same seeded
      trials; the first three columns over 100 trials, the last three over the first 40.
    artifacts:
      - {file: switches_simulation.json, label: "`simulation` (100)"}
      - {file: switches_simulation_scp_feedforward_off.json, label: "no SCP feedforward (100)"}
      - {file: switches_simulation_cam_waits_for_k_t_off.json, label: "cam on time (100)"}
      - {file: switches_simulation_first40.json, label: "`simulation` (40)"}
      - {file: switches_simulation_collision_cost_head_off.json, label: "V_c over j ≥ 1 (40)"}
      - {file: switches_simulation_stability_margin_0.json, label: "COG inside the polygon (40)"}

  - title: The paper's method with one addition at a time
    renderer: benchmark
    text: >
      The same switches the other way: the `paper` profile with one of them set as in the
      `simulation` profile, over the first 100 trials of the Section V benchmark.
    artifacts:
      - {file: switches_paper.json, label: "`paper`"}
      - {file: switches_paper_scp_feedforward_on.json, label: "+ SCP feedforward"}
      - {file: switches_paper_cam_waits_for_k_t_on.json, label: "+ cam waits for k_t"}
      - {file: switches_paper_scp_feedforward_and_cam_waits_on.json, label: "+ both"}
      - {file: switches_paper_collision_cost_head_on.json, label: "+ V_c over j ≥ 0"}
      - {file: switches_paper_stability_margin_5mm.json, label: "+ 5 mm stability margin"}

  - title: Larger snakes
    renderer: benchmark
    text: >
      The benchmark on robots of n joints derived from `config/robot.yaml` (`--joints N`), one
      process (`--jobs 1`), with the fast mode selector: exhaustive while the phase's candidates
      times 5 Euler steps fit its budget (phase 1: n ≤ 11 with the budget of 6000 these runs had,
      n ≤ 12 with the profile's 12000 now), and a local search over one-wheel changes, ranked by
      3-step predictions, at n = 16.
      With `--compare` every selection also runs the exhaustive selector and counts how often the
      fast one chose its mode or one within 1 % of its cost. Selection times are CPU times of the
      selecting thread in phase 1, where the table is largest.
    artifacts:
      - {file: benchmark_fast_n8_seed0_summary.json, label: n = 8}
      - {file: benchmark_fast_n10_seed0_summary.json, label: "n = 10, `--compare`"}
      - {file: benchmark_fast_n12_seed0_summary.json, label: n = 12}
      - {file: selection_agreement_n12_summary.json, label: "n = 12, `--compare`"}
      - {file: benchmark_fast_n16_seed0_summary.json, label: n = 16}
    plots: [benchmark_fast_n12_seed0.png, benchmark_fast_n16_seed0.png]

  - title: Fast against exhaustive selection at n = 16
    renderer: selection_agreement
    text: >
      At n = 16 the fast selector's local search decides the phase-1 mode among 32,647 candidates.
      Benchmark trials (seed 0, `simulation` profile: budget 12000, the ranking's k_eta taken as
      the full prediction takes it) run until 200 phase-1 selections are recorded; each is solved
      again by the exhaustive selector, and the fast choice counts as agreeing when it is the same
      mode or its cost is within 1 % of the exhaustive optimum (as `benchmark --compare` counts).
      The second row is the selector the profile had before (budget 6000, each ranking step's
      mean k_eta) on the same states.
    artifacts: [selection_agreement_n16.json]

  - title: Selector settings at n = 16
    renderer: selection_agreement
    text: >
      How the profile's selector settings were chosen: the same comparison on the phase-1 states
      of runs with the selector as it was (budget 6000, each ranking step's mean k_eta), and
      other settings on the same states. Only the ranking's k_eta as the full prediction's
      together with the budget of 12000 reached 95 %.
    artifacts: [selection_agreement_n16_settings.json]

  - title: Mode selection time against n
    renderer: selection_scaling
    headline: Mode selection time at n = 16 joints
    text: >
      Both selectors choose the phase-1 mode at the start shapes of the first benchmark trials, in
      one process: wall time, with the selecting thread's CPU time in brackets, and how often the
      fast choice was the exhaustive one (or within 1 % of its cost).
    artifacts: [selection_scaling.json]
    files: [selection_scaling.csv]

  - title: Mode selection time against n, the robot's profile
    renderer: selection_scaling
    text: >
      The same measurement with the `experiment` profile, the one the robot runs: each candidate's
      posture screened over the period (`posture_horizon`), the loaded pairs' hold preference
      (`hold_min`), a 0.2 s sample and a 2 s switching period, at the start shapes of the first 20
      benchmark trials. The node starts each selection `selection_lead_samples` samples (0.2 s
      each) before its switching time in a worker thread; a selection that takes longer is
      applied at the first tick that finds it done, and the previous mode stays on until then.
      The profile's one sample covers the slowest selection up to n = 12; a 16-joint robot needs
      `selection_lead_samples: 2` (0.4 s, about twice its slowest).
    artifacts: [selection_scaling_experiment.json]
    files: [selection_scaling_experiment.csv]

  - title: The demo through pybullet
    renderer: demo
    headline: "`make demo`: pybullet bridge and controller node"
    text: >
      `make demo` runs the `sim_bridge` (pybullet, the paper's body, lockstep, `ideal` realism) and the `controller`
      node, sends the Fig. 5 goal through `change_shape`, then runs the naive baseline of the
      paper's Fig. 7(a) (every joint at once, every wheel down). Head errors are the simulator's
      ground truth; wheel slip is the sideways travel of the grounded wheels.
    artifacts: [demo_summary.json]
    plots: [demo_proposed_time_response.png, demo_head_error_comparison.png]

  - title: The paper's body, hardware
    renderer: robustness
    headline: "Robustness on the paper's body (pybullet, `hardware` realism)"
    text: >
      The matrix on the paper's body (pitch joints at the wheel axles, the posture of every pitch
      joint per mode from `core/posture.py` with its load sharing, 7.5 mm lift clearance, the
      `experiment` profile with its 5 mm / 0.01 rad head dead zone, one refinement sweep
      and the head's feedback kept where k_t weakens the SCP's tracking,
      `head_feedback_ignores_k_t`),
      `hardware` in lockstep and in
      real time, two lockstep runs at a time (the real-time runs alone), load sharing `rigid`.
      Every guarantee is judged on the bridge's truth: the head on `sim/head_pose_truth`, the
      joint limits, the self-distance and the final shape on `sim/joint_states_truth`.
      Every run reports the mode
      fidelity (the share of the control periods outside a lift's transition whose wheels on the
      floor match the mode, from pybullet's contacts) and the pitch torque peaks. The accepted
      column uses the profile's pass lines (head 1 cm / 0.02 rad, final joint error 0.02 rad,
      `accept_final_rad`); the targets column adds the lift's targets (mode fidelity at least
      99 %, every pitch torque peak at most 80 % of the stall torque).
    artifacts:
      - {file: robustness_paper_body_fig5.json, label: "Fig. 5, five times in lockstep and five in real time"}
      - {file: robustness_paper_body_short_sec5.json, label: "short and the Section V trials 0-4, twice each, lockstep and real time"}
    plots: [robustness_paper_body_fig5.png, robustness_paper_body_short_sec5.png]

  - title: The head against the final shape
    renderer: head_tradeoff
    text: >
      Why the lift clearance is 7.5 mm and the `experiment` profile's head dead zone 5 mm /
      0.01 rad: the core controller on the pybullet plant (`hardware` realism, the paper's body,
      `tools/plant_run`), Fig. 5, for every lift clearance, head dead zone and mocap noise seed.
      The profile's head feedback takes the slide of each mode's posture as part of its
      reference (`slide_compensation`); it still pulls the head back from the real slip, and that
      moves the joints that earlier phases finished. Without it the final shape is reached and
      the head is left to the slip; with no dead zone the head is held and the finished joints
      go astray.
      A low clearance slides less but leaves fewer feasible postures. Not the node (it selects
      one sample ahead in a worker): the matrix above runs the node.
    artifacts: [head_tradeoff_fig5.json]

  - title: The head against the final shape on Section V
    renderer: head_tradeoff
    text: >
      The same measurement on the two Section V pairs whose head the matrix above misses most
      (`sec5_3`, `sec5_2`), at the profile's 7.5 mm clearance, two mocap seeds. Without head
      feedback the grounded wheels' slip takes the head 36 mm / 0.11 rad (`sec5_3`) and 47 mm /
      0.23 rad (`sec5_2`) off while the final shape is reached. No dead zone meets the head, its
      yaw and the final shape together in both seeds on either pair: 2.5 mm / 0.005 rad keeps the
      head position within 1 cm in three of four runs, with the yaw up to 0.065 rad and the final
      joint error up to 0.036 rad; no dead zone at all moves the head more than that and leaves
      the final shape 0.040-0.058 rad off. The profile keeps 5 mm / 0.01 rad, the point at which
      the three Fig. 5 runs of the previous section are within every target, and the final shape
      within its target on `sec5_2`.
    artifacts: [head_tradeoff_sec5_3.json, head_tradeoff_sec5_2.json]

  - title: One switch at rest
    renderer: switch_kick
    text: >
      Why the head moves on the paper's body when the kinematic model says it cannot: the yaw
      joints hold a curled shape at rest and the pitch joints switch back and forth between the
      postures of two modes (the switch that moved the head most in a pybullet run of the Fig. 5
      goal). The grounded axles roll with each posture, and their wheels' hubs move sideways. Per
      lift clearance and weight of the posture's spread rows; a setting in which a posture is not
      feasible is not run, since the controller never commands it.
    artifacts: [switch_kick.json]

  - title: A recorded run read back
    renderer: bag
    text: >
      `make demo` records every topic of each run to an MCAP bag (rosbag2 format, zstd chunks).
      `python -m snake_shape_ros.apps.plots --bag` draws the figures of a bag and computes the head
      and final joint errors from the recorded messages alone.
    artifacts: [demo_bag_summary.json]

  - title: Every named shape
    renderer: shape_transitions
    headline: Every named shape, into and out of
    text: >
      The kinematic simulator from `fig5_initial` into each shape of `config/shapes.yaml` and from
      each to `fig5_target`, with the `simulation` profile.
    artifacts: [shape_transitions.json]
    plots: [shapes.png]

  - title: Command period at 5 Hz
    renderer: jitter
    headline: 5 Hz command period with n = 12 joints
    text: >
      The period of the controller node's yaw-rate commands during phase 1 of an n = 12 goal (the
      `experiment` profile, 0.2 s sampling, the mode selection in its worker thread), over a 20 s
      window, measured by `python -m snake_shape_ros.tools.measure_jitter` beside the node and a
      kinematic stand-in for the robot (the script below). The second run had eight busy-looping
      Python processes beside it on the 2 cores (`python3 -c "while True: pass"`; 1-min load
      average 6.4 at the end of the window).
    artifacts:
      - {file: jitter_n12_phase1.json, label: quiet machine}
      - {file: jitter_n12_phase1_load8.json, label: loaded machine}
    files: [jitter_n12.sh]

  - title: Timing noise of the machine
    renderer: host_noise
    text: >
      The spread of work that never changes, timed 30,000 times in thread CPU time: the first
      phase-1 selection of benchmark trial 0 (n = 8) run again on its recorded inputs, and a
      pure-Python loop of the same median length. Whatever spread these show is the machine's,
      and it bounds what a selection's max / median can show on it.
    artifacts: [host_noise_n8.json]
