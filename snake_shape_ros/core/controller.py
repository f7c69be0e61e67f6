"""The shape controller: phases from head to tail, mode selection every Delta T, the input (9).

:class:`ShapeController` is driven the same way by the kinematic simulator, the benchmark and the
controller node: ``start`` with the measured state and the target, then ``step`` once per
sampling period with the measured state; each step returns the joint rates to hold and the lift
pattern to apply until the next step.

Per step, in phase i (Section III):

1. at a switching time ``t_k = t_0 + k Delta T`` (4): the convergence test (18)
   ``|phi_i - phi_id| < epsilon_p`` (with the cam finished) shifts the phase to i + 1 and plans
   the new SCP's cam curve; then the mode of ``[t_k, t_{k+1})`` is selected (21)-(25);
2. the input (9)-(11), (16), (27)-(30) for the present mode.

Beyond the paper (which names deadlock avoidance as future work), by module:

- :mod:`~snake_shape_ros.core.phases`: the phase bookkeeping
  (:class:`~snake_shape_ros.core.phases.GoalState`), the convergence test (18), relief phases
  (deadlock recovery), refinement sweeps, the shape guard and the progress watch (DEADLOCK
  after ``deadlock_timeout_s`` without progress; ``time_limit_s`` ends a goal TIMEOUT);
- :mod:`~snake_shape_ros.core.input_step`: the bound on the input's step per sample
  (``input_step_limit_rad_s2``) and its look-ahead;
- :mod:`~snake_shape_ros.core.preview`: the goal preview (``goal_preview``): a deadlock that
  no relief phase undoes (a rear curled to the wrong side of the free space) is foreseen by
  running the goal on the kinematic model first, with a twin of this controller
  (:meth:`ShapeController.preview`); when it would not succeed, the fallbacks' target
  attractions ``a_g`` are tried, and the goal runs with the first that succeeds
  (``start(..., target_attraction=a_g)``, per goal).

Here, in the step:

- **Hold compensation** (``hold_compensation``): ``u`` is held for a sampling period while the
  body moves, so the constraints it was computed for drift; the input is evaluated at the state
  predicted for the middle of the hold interval from the previous input (one Euler half step of
  (13) and ``phi_dot = u``), which turns the per-sample head drift from O(dt^2) into O(dt^3).
  On a robot the input moves the body later than the state it was computed from was measured:
  joint-state and command latency, and the servos' velocity loop, which follows a new rate
  with a time constant.  ``actuation_delay_s`` adds that delay to the half step, so the input
  fits the state the joints are in while they carry it out.  Measured on the pybullet bridge
  (``hardware``, ``tools/plant_run``): the velocity loop's 30 ms alone turned the head
  of ``sec5f_0`` by 0.039 rad against 0.011 without it.
- **Infeasible selections are never silent.**  When no candidate meets (22)-(23) the step says
  so (``mode_feasible`` False, ``infeasible_selections`` counted per goal) and
  ``gains.infeasible_policy`` decides: ``least_violating`` applies the candidate with the
  smallest violation (as the paper's selection would), ``hold`` brings the input to rest and
  holds it there with every wheel down until the selection of a later switching time finds a
  feasible candidate.  The paper's input never jumps, so neither does a hold: while
  ``max |u| > a dt`` (``input_step_limit_rad_s2``) the mode in force stays and the step bound
  ramps u down, by at most ``a dt`` per sample; then every wheel comes down with u = 0.
- **The step bound at phase shifts**: a new SCP's cam starts from rest, so a phase shift, the
  goal's end and a relief phase wait while ``max |u| > a dt`` (the rear joints may still follow
  the old SCP's feedback several times faster than the SCP): a shift or the end waits for the
  next switching time; a due relief phase brakes the body to rest and is pushed at the next
  switching time.  Not in the paper.
- **Transition support** (``transition_support``): a switch's lifts and lowerings take a few
  tenths of a second on the robot, and a wheel may leave the ground before another touches it,
  so the selection also asks (22) at ``t_k`` of the wheels grounded in both the present mode
  and the candidate (:meth:`~snake_shape_ros.core.selection.ModeSelector.transition_margins`).
  Not in the paper.
- **A mode whose posture fails is replaced at once** (``posture_reselection``).  A grounded
  pair's load changes with the shape, so a mode's posture (:mod:`~snake_shape_ros.core.posture`)
  feasible at ``t_k`` can fail within its period; the pitch joints then keep the last feasible
  posture and the body runs on other wheels than the mode's.  When the posture of the mode in
  force is infeasible at the measured angles, or at those one sample and ``actuation_delay_s``
  ahead at the present input, the mode is selected again at once (from the measured state;
  with a selection worker, from the state one sample ahead, applied at the next step), for the
  rest of the period (``posture_reselections`` per goal).  Not in the paper.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from snake_shape_ros.core import geometry, modes, phases
from snake_shape_ros.core.cam import cam_speed
from snake_shape_ros.core.input_step import guard_joint_limits, speed_cap
from snake_shape_ros.core.joint_input import JointInput, input_step_scale, null_space_gain
from snake_shape_ros.core.model import SnakeModel
from snake_shape_ros.core.phases import GoalState, PendingSelection
from snake_shape_ros.core.posture import PostureModel
from snake_shape_ros.core.preview import preview_goal
from snake_shape_ros.core.selection import Selection, make_selector
from snake_shape_ros.core.slide import head_slide
from snake_shape_ros.core.status import GoalError, ResultCode


def check_shape(robot, model: SnakeModel, phi, what: str) -> np.ndarray:
    """Return a shape as a float array, or refuse it: wrong count, non-finite, limit, self-collision.

    The one shape check of the package: goals, measured start states and the named shapes of
    ``config/shapes.yaml`` all pass through it.

    Parameters
    ----------
    robot : RobotParams
        ``n_joints``, ``phi_limit_rad`` and ``self_collision_distance_m`` (the d_min criterion).
    model : SnakeModel
        The chain that gives the link centres.
    phi : array_like, shape (n,)
        Yaw-joint angles [rad], head to tail.
    what : str
        Names the shape in the message.

    Raises
    ------
    GoalError
        With code INVALID_GOAL and a message for a person.
    """
    try:
        phi = np.asarray(phi, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise GoalError(ResultCode.INVALID_GOAL, f'{what}: not a list of numbers') from exc
    if phi.size != robot.n_joints:
        raise GoalError(
            ResultCode.INVALID_GOAL, f'{what}: {phi.size} joint angles for {robot.n_joints} joints'
        )
    if not np.all(np.isfinite(phi)):
        raise GoalError(ResultCode.INVALID_GOAL, f'{what}: non-finite joint angle')
    limit = robot.phi_limit_rad
    over = np.flatnonzero(np.abs(phi) > limit)
    if over.size:
        i = over[0]
        raise GoalError(
            ResultCode.INVALID_GOAL,
            f'{what}: phi_{i + 1} = {phi[i]:.3f} rad is outside +-{limit:.3f} rad',
        )
    d_min = float(geometry.min_self_distance(model.link_centres(np.zeros(3), phi)))
    if d_min < robot.self_collision_distance_m:
        raise GoalError(
            ResultCode.INVALID_GOAL,
            f'{what}: self-collision, link centres {d_min:.3f} m apart '
            f'(< {robot.self_collision_distance_m:.3f} m)',
        )
    return phi


@dataclass
class ControlOutput:
    """What one control step asks of the robot, and what it measured.

    Attributes
    ----------
    u : numpy.ndarray, shape (n,)
        Joint rates to hold until the next step [rad/s].
    lifted : numpy.ndarray of bool, shape (n,)
        Lift pattern of the mode (wheel pair i lifted).
    phase, num_phases : int
        SCP joint (1..n) and n; 0 when idle.
    main_phase : int
        The phase of the head-to-tail sweep (1..n): ``phase`` but for a relief phase, whose
        time counts to the phase it relieves; 0 when idle.
    mode_index : int
        Row of the phase's candidate table.
    finished : bool
        The goal has ended; ``result`` says how.
    result : ResultCode or None
        None while running.
    message : str
        Why the goal ended, for a person.
    scp_error, head_position_error, head_yaw_error : float
        [rad], [m], [rad].
    min_self_distance, joint_limit_margin : float
        [m], [rad].
    elapsed_s : float
        Time since ``start`` [s].
    selection : Selection or None
        The mode selection made in this step, if any.
    mode_feasible : bool
        The last mode selection found a candidate that meets (22)-(23).
    holding : bool
        No feasible candidate and ``infeasible_policy`` is ``hold``: u ramps to zero within the
        step bound with the mode in force, then zero input with every wheel down.
    relief : bool
        The running phase is a relief phase (deadlock recovery), not a main phase.
    infeasible_selections, relief_phases : int
        Selections without a feasible candidate, and relief phases pushed, in this goal.
    deferred_phases : int
        Main phases left for a later sweep because their SCP stalled, in this goal.
    reposed_selections : int
        Selections of the worker whose mode had no feasible posture at the measured joint angles
        and gave way to their next cheapest row with one (or to a hold), in this goal.
    posture_reselections : int
        Selections made within a period because the posture of the mode in force failed, in
        this goal.
    shape_guard : bool
        The shape guard is on (the head feedback has the guard's dead zones).
    """

    u: np.ndarray
    lifted: np.ndarray
    phase: int = 0
    num_phases: int = 0
    main_phase: int = 0
    mode_index: int = 0
    finished: bool = False
    result: ResultCode | None = None
    message: str = ''
    scp_error: float = 0.0
    head_position_error: float = 0.0
    head_yaw_error: float = 0.0
    min_self_distance: float = math.inf
    joint_limit_margin: float = 0.0
    elapsed_s: float = 0.0
    selection: Selection | None = None
    mode_feasible: bool = True
    holding: bool = False
    relief: bool = False
    infeasible_selections: int = 0
    relief_phases: int = 0
    deferred_phases: int = 0
    reposed_selections: int = 0
    posture_reselections: int = 0
    shape_guard: bool = False

    @property
    def selection_time_s(self) -> float:
        """Wall time of the mode selection made in this step [s] (0 when none)."""
        return self.selection.wall_time_s if self.selection is not None else 0.0


class ShapeController:
    """Tanaka & Tanaka's shape controller (Sections II-IV).

    Parameters
    ----------
    robot : RobotParams
        Geometry and limits.
    gains : ShapeControlParams
        One profile of ``config/controller.yaml``.
    mode_table : dict, optional
        Phase -> list of lift patterns, such as the paper's Table II; default: every candidate
        (:func:`modes.candidate_modes`), or Table II when ``gains.mode_table`` says so.
    """

    # The goal preview (core/preview.py) runs this method on its model; NaiveController does not.
    supports_preview = True

    def __init__(self, robot, gains, mode_table=None):
        self.robot = robot
        self.gains = gains
        self._mode_table = mode_table
        self._preview_twin: ShapeController | None = None
        self.n = robot.n_joints
        self.model = SnakeModel.from_params(robot)
        self.selector = make_selector(self.model, gains, robot)
        # The control thread's own posture cache (the slide, the posture watch); the selector's
        # belongs to the selection worker.
        self._postures = PostureModel(robot)
        if mode_table is None and gains.mode_table == 'paper_table_ii':
            from snake_shape_ros.params import load_mode_table

            mode_table = load_mode_table(self.n)
        self.candidates = {}
        for phase in range(1, self.n + 1):
            if mode_table is not None:
                self.candidates[phase] = modes.table_modes(mode_table, phase)
            else:
                self.candidates[phase] = modes.candidate_modes(
                    self.n, phase, gains.min_grounded_wheels, gains.max_lifted_run
                )
        self.inputs = {p: JointInput(self.model, gains, robot.phi_limit_rad, p) for p in range(1, self.n + 1)}
        # The same laws with the shape guard's dead zones of the head feedback.
        self.guarded_inputs = {
            p: law.with_head_deadband(gains.shape_guard_deadband_m, gains.shape_guard_deadband_rad)
            for p, law in self.inputs.items()
        }
        self._goal: GoalState | None = None
        # An executor (``submit``) to run the mode selection off the control loop; None runs it
        # inside the step (the kinematic simulator and the benchmark).  With one, a selection
        # starts selection_lead_samples before its switching time from the predicted state, and the step
        # at t_k applies it when done; a selection still running (or started late, after a
        # phase shift at t_k) leaves the previous mode on, or only the new SCP lifted (every
        # wheel down and u = 0 when that would tip the body), until a later step finds it done.
        # So a long selection never holds back a command.
        self.selection_worker = None

    # ------------------------------------------------------------------ validation
    def _check_shape(self, phi, what: str) -> np.ndarray:
        return check_shape(self.robot, self.model, phi, what)

    def validate_goal(self, phi_target) -> None:
        """Refuse a target with a wrong count, a non-finite value, a joint limit or self-collision.

        Raises
        ------
        GoalError
            With code INVALID_GOAL and a message for a person.
        """
        self._check_shape(phi_target, 'target')

    def validate_state(self, w, phi) -> None:
        """Refuse a measured start state the method cannot start from (same checks, and w finite)."""
        w = np.asarray(w, dtype=float).reshape(-1)
        if w.size != 3 or not np.all(np.isfinite(w)):
            raise GoalError(ResultCode.INVALID_GOAL, 'head pose: need 3 finite values')
        self._check_shape(phi, 'start shape')

    # ------------------------------------------------------------------ goal life cycle
    @property
    def active(self) -> bool:
        """True while a shape change runs."""
        return self._goal is not None and self._goal.result is None

    @property
    def target(self) -> np.ndarray | None:
        """Target joint angles of the present goal [rad], or None."""
        return None if self._goal is None else self._goal.target.copy()

    def start(
        self,
        t_s: float,
        w,
        phi,
        phi_target,
        w_desired=None,
        time_limit_s: float = 0.0,
        target_attraction: float | None = None,
    ) -> None:
        """Begin a shape change at time ``t_s`` [s] from the measured ``(w, phi)``.

        Parameters
        ----------
        w_desired : array_like, shape (3,), optional
            Head pose to hold [m, m, rad]; default: the measured ``w``.
        time_limit_s : float
            0 means ``gains.time_limit_s``; a negative value means none.
        target_attraction : float, optional
            ``a_g`` of ``V_g`` for this goal [1/rad^2] (:mod:`~snake_shape_ros.core.cost`);
            default ``gains.a_g``.  The goal preview (:mod:`~snake_shape_ros.core.preview`)
            passes the weight of the strategy it found to succeed.

        Raises
        ------
        GoalError
            For an invalid target or start state.
        """
        target = self._check_shape(phi_target, 'target')
        self.validate_state(w, phi)
        w = np.asarray(w, dtype=float)
        w_d = w.copy() if w_desired is None else np.asarray(w_desired, dtype=float).reshape(3)
        if not np.all(np.isfinite(w_d)):
            raise GoalError(ResultCode.INVALID_GOAL, 'desired head pose: need 3 finite values')
        limit = self.gains.time_limit_s if time_limit_s == 0.0 else time_limit_s
        a_g = self.gains.a_g if target_attraction is None else float(target_attraction)
        if not (math.isfinite(a_g) and a_g >= 0.0):
            raise GoalError(ResultCode.INVALID_GOAL, f'target attraction a_g must be >= 0, got {a_g}')
        self._goal = GoalState(
            t0=float(t_s),
            target=target,
            w_d=w_d,
            time_limit_s=limit,
            last_progress_t=float(t_s),
            a_g=a_g,
        )
        for law in (*self.inputs.values(), *self.guarded_inputs.values()):
            law.set_target(target, a_g)  # phi^d and a_g of V_g, the target attraction (core/cost.py)
        phi = np.asarray(phi, dtype=float)
        phases.enter_phase(self._goal, self.gains, 1, float(target[0]), phi, float(t_s))

    def stop(self) -> None:
        """Drop the goal; the next steps return zero input with every wheel down."""
        self._goal = None

    def _slide_in_world(self, lifted, phi, heading: float) -> np.ndarray:
        """Return the head slide (S2) of the posture of ``lifted`` at ``phi`` in the world frame.

        ``heading`` [rad] turns it from the head's frame: ``(dx, dy, dtheta)`` [m, m, rad].  The
        head feedback takes it as part of the reference (``slide_compensation``): the posture moves
        the head there, and back when every pair comes down, without a joint turning.
        """
        d_x, d_y, turn = head_slide(self._postures, lifted, phi)
        c, s = math.cos(heading), math.sin(heading)
        return np.array([c * d_x - s * d_y, s * d_x + c * d_y, turn])

    def preview(self, w, phi, phi_target, w_desired=None, time_limit_s: float = 0.0, should_stop=None):
        """Run a goal on the kinematic model before it starts (:func:`preview.preview_goal`).

        The runs use a twin of this controller (same robot and gains, built on the first call,
        selection in the step; without ``slide_compensation``, since the kinematic model does not
        slide), so a goal this controller runs meanwhile is not touched.  Not
        thread-safe: one preview at a time.  Returns the :class:`preview.PreviewOutcome`, whose
        ``a_g`` goes to :meth:`start` as ``target_attraction``.
        """
        if self._preview_twin is None:
            # The kinematic model does not slide: a reference moved by the slide would move its head.
            gains = dataclasses.replace(self.gains, slide_compensation=False)
            self._preview_twin = ShapeController(self.robot, gains, self._mode_table)
        return preview_goal(
            self._preview_twin,
            phi,
            phi_target,
            w0=w,
            w_desired=w_desired,
            time_limit_s=time_limit_s,
            should_stop=should_stop,
        )

    @property
    def scp(self) -> int:
        """The joint (1..n) that is the SCP now: the main phase's, or a relief phase's."""
        return self._goal.scp

    def _law(self, scp: int) -> JointInput:
        """Return the input law of SCP ``scp``, with the shape guard's dead zones once it is on."""
        return (self.guarded_inputs if self._goal.guarded else self.inputs)[scp]

    # ------------------------------------------------------------------ the loop
    def idle_output(self) -> ControlOutput:
        """Zero input, every wheel down."""
        return ControlOutput(u=np.zeros(self.n), lifted=np.zeros(self.n, dtype=bool))

    def _running_goal(self) -> GoalState | None:
        """Return the goal being executed, or None when idle or when it has ended."""
        goal = self._goal
        return None if goal is None or goal.result is not None else goal

    def _time_limit_output(self, t_s: float, w, phi, elapsed: float) -> ControlOutput | None:
        """End the goal TIMEOUT when its time limit has passed; None while it has not."""
        limit = self._goal.time_limit_s
        if limit > 0.0 and elapsed > limit:
            return self._finish(ResultCode.TIMEOUT, f'time limit {limit:.1f} s passed', t_s, w, phi)
        return None

    def step(self, t_s: float, w, phi) -> ControlOutput:
        """One control step at time ``t_s`` [s] with the measured head pose and joint angles.

        Returns
        -------
        ControlOutput
            ``u`` to hold and ``lifted`` to apply until the next step.
        """
        goal = self._running_goal()
        if goal is None:
            return self.idle_output()
        w = np.asarray(w, dtype=float)
        phi = np.asarray(phi, dtype=float)
        g = self.gains
        # A step stamped before the goal's start (a control tick that read its clock just before
        # the goal started in another thread) is the goal's first step, at its start.
        t_s = max(float(t_s), goal.t0)
        elapsed = t_s - goal.t0
        dt = g.sampling_time_s if goal.last_t is None else max(t_s - goal.last_t, 0.0)
        goal.last_t = t_s

        selection = None
        period = int(math.floor((t_s - goal.clock_origin) / g.switching_period_s + 1e-9))
        if g.shift_on_convergence and period == goal.period and phases.converged_now(goal, g, phi):
            # This sample is a switching time: the switching clock restarts here.
            goal.clock_origin, goal.period, period = t_s, -1, 0
        if period != goal.period:
            goal.period = period
            if phases.convergence_test(goal, g, t_s, phi):
                return self._finish(ResultCode.SUCCESS, phases.success_message(goal, g, phi), t_s, w, phi)
            goal.braking = False
            phases.defer_stalled_phase(goal, g, t_s, phi)
            phases.recover_from_stall(goal, g, self.robot.phi_limit_rad, t_s, phi)
            goal.scp_at_switch = float(phi[self.scp - 1])
            selection = self._switch_mode(w, phi)
        elif goal.pending is not None:
            selection = self._collect_selection(phi)

        phases.watch_progress(goal, t_s, phi)
        deadlock_at = goal.last_progress_t + g.deadlock_timeout_s
        timeout_at = goal.t0 + goal.time_limit_s if goal.time_limit_s > 0.0 else math.inf
        # A late step can find both deadlines passed: the one that passed first names the end.
        if t_s > deadlock_at and deadlock_at <= timeout_at:
            return self._finish(
                ResultCode.DEADLOCK,
                f'deadlock in phase {self.scp}: no progress for {g.deadlock_timeout_s:.0f} s',
                t_s,
                w,
                phi,
            )
        timeout = self._time_limit_output(t_s, w, phi, elapsed)
        if timeout is not None:
            return timeout
        if selection is None:
            selection = self._replace_unposed_mode(w, phi)
        self._track_switch(t_s, phi)
        # Holding ramps u to rest within the step bound, with the mode in force, before every wheel
        # comes down; waiting_down follows a phase shift or a relief phase, which wait until
        # max |u| <= a dt (phases.input_too_fast_to_drop), so its drop to zero is within the bound.
        ramping = goal.holding and phases.input_too_fast_to_drop(goal, g)
        if (goal.holding or goal.waiting_down) and not ramping:  # the cam waits (for a selection)
            if goal.holding:
                goal.lifted = np.zeros(self.n, dtype=bool)
            goal.last_u, goal.last_head_rate = np.zeros(self.n), np.zeros(3)
            out = self._output(w, phi, np.zeros(self.n), elapsed)
            out.selection = selection
            return out

        phases.update_guard(goal, g, phi)
        t_k = goal.clock_origin + period * g.switching_period_s
        k_eta = null_space_gain(t_s - t_k, g.switching_period_s, g.k_eta)
        scp_ref, scp_rate = goal.cam.reference()
        w_eval, phi_eval = w, phi
        if g.hold_compensation and goal.last_u is not None:
            half = 0.5 * g.sampling_time_s + g.actuation_delay_s
            w_eval = w + half * goal.last_head_rate
            phi_eval = phi + half * goal.last_u
        law_lifted = goal.lifted
        if goal.interim_lifted is not None and t_s < goal.interim_until:
            law_lifted = goal.interim_lifted  # the switch's pitch move is still on
        w_reference = goal.w_d
        if g.slide_compensation:
            w_reference = goal.w_d + self._slide_in_world(goal.lifted, phi, goal.w_d[2])
        terms = self._law(self.scp)(
            w_eval[None],
            phi_eval[None],
            law_lifted[None],
            w_reference,
            float(scp_ref),
            float(scp_rate),
            k_eta,
        )
        u, head_rate = terms.u[0], terms.head_rate[0]
        speed = float(cam_speed(terms, g)[0])
        scale = guard = 1.0
        if g.limit_guard_rad_s2 > 0.0:
            guarded, head_rate, guard = self._guard_limits(w_eval, phi_eval, phi, law_lifted, u, head_rate)
            if g.collision_brake_m > 0.0 and not np.array_equal(guarded, u):
                # The guard's redirection is not the law's input: it may close a pair faster
                # than the self-collision brake allows, so its common scale keeps the barrier too.
                law = self._law(self.scp)
                guard = min(guard, law.barrier_scale(terms.theta[0], terms.centres[0], guarded))
            u = guarded
        if g.input_step_limit_rad_s2 > 0.0:
            last = goal.last_u if goal.last_u is not None else np.zeros(self.n)
            max_step = g.input_step_limit_rad_s2 * g.sampling_time_s
            cap = 0.0
            if not (goal.braking or ramping):
                law = self._law(self.scp)
                cap = min(guard, speed_cap(law, g, goal, w_eval, phi_eval, terms, speed, t_s - t_k, max_step))
            scale = input_step_scale(u, last, max_step, cap)
        else:
            scale = guard
        if scale != 1.0:
            u, head_rate = scale * u, scale * head_rate
        goal.last_u = u
        goal.last_head_rate = head_rate
        goal.cam.advance(g.sampling_time_s if dt == 0.0 else dt, scale * speed)
        if self.selection_worker is not None:
            self._select_ahead(t_s - goal.clock_origin, w, phi, u, head_rate)
        out = self._output(w, phi, u, elapsed)
        out.selection = selection
        return out

    def _guard_limits(self, w_eval, phi_eval, phi, law_lifted, u, head_rate):
        """Apply the joint limit guard (:func:`~snake_shape_ros.core.input_step.guard_joint_limits`).

        At the state the input was computed at (``w_eval``, ``phi_eval``, the law's lift
        pattern), with the margins of the measured ``phi``, over the sample and the actuation
        delay.  Returns ``(u, head_rate, cap)``: the input [rad/s], the head velocity it gives
        (10) [m/s, m/s, rad/s] and the cap on its common scale.
        """
        g = self.gains
        return guard_joint_limits(
            self.model,
            w_eval,
            phi_eval,
            phi,
            law_lifted,
            self.scp - 1,
            u,
            head_rate,
            self.robot.phi_limit_rad,
            g.sampling_time_s + g.actuation_delay_s,
            g.limit_guard_rad_s2,
            g.u_limit_rad_s,
        )

    def _track_switch(self, t_s: float, phi) -> None:
        """Note a change of the applied lift pattern; start its interim (``transition_constraints``).

        A switch moves the pitch joints from one posture to the next in the driver's profile
        time (:meth:`RobotParams.move_time_s` of the largest move) plus ``actuation_delay_s``,
        more than a sample on the robot.  Until then the wheels lifted in only one of the two
        modes may be on the floor, so the input takes the constraints of every wheel down in
        either: the law of the pattern lifted in both.  It keeps the SCP only when both modes
        lift it (within a phase); at a phase shift u is at rest already (the step bound).
        """
        goal = self._goal
        now = goal.lifted
        before, goal.applied_lifted = goal.applied_lifted, None if now is None else now.copy()
        if not self.gains.transition_constraints or before is None or now is None:
            return
        if np.array_equal(before, now):
            return
        interim = before & now
        if not interim[self.scp - 1]:
            goal.interim_lifted, goal.interim_until = None, -math.inf
            return
        postures = self.selector.postures
        move = np.abs(postures.posture(now, phi).pitch_rad - postures.posture(before, phi).pitch_rad).max()
        if not np.isfinite(move):  # a posture without a feasible command: the longest lift
            move = self.robot.pitch_limit_rad
        goal.interim_lifted = interim
        goal.interim_until = t_s + self.robot.move_time_s(float(move)) + self.gains.actuation_delay_s

    # ------------------------------------------------------------------ mode selection
    def _submit_selection(self, w, phi, cam) -> PendingSelection:
        """Start a selection for the present SCP in the worker."""
        scp = self.scp
        goal = self._goal
        current = None if goal.lifted is None else goal.lifted.copy()
        future = self.selection_worker.submit(
            self.selector.select, self._law(scp), self.candidates[scp], w, phi, goal.w_d, cam, current
        )
        return PendingSelection(scp, goal.cam, future)

    def _switch_mode(self, w, phi) -> Selection | None:
        """Select the mode of the period starting now (``t_k``); see :attr:`selection_worker`."""
        goal = self._goal
        if self.selection_worker is None:
            return self._select_now(w, phi)
        ahead, goal.ahead = goal.ahead, None
        if ahead is not None and ahead.scp == self.scp and ahead.cam is goal.cam:
            goal.pending = ahead
            return self._collect_selection(phi)
        # A phase shift or relief at t_k that the selection ahead could not know: select now,
        # from the measured state.  A mode in force that lifts the new SCP's wheel stays on
        # until the selection is done.
        if goal.lifted is not None and goal.lifted[self.scp - 1]:
            goal.pending = self._submit_selection(w, phi, copy.copy(goal.cam))
            return self._collect_selection(phi)
        # Otherwise, until it is done, only the new SCP's wheel is lifted: every other wheel
        # holds its constraint, so u (the tracking input, u_ker = 0) moves nothing sideways.
        # When that switch would tip the body (transition_support), every wheel is down and
        # u = 0 instead.  The selection starts from this pattern, which it will switch from.
        interim = np.zeros(self.n, dtype=bool)
        interim[self.scp - 1] = True
        during = self.selector.transition_margins(interim[None], w, phi, goal.lifted)
        goal.waiting_down = during is not None and during[0] < self.gains.stability_margin_m
        # Nor is a lift without a feasible posture ever commanded (core/posture.py).
        goal.waiting_down = goal.waiting_down or not self.selector.posture_feasible(interim[None], phi)[0]
        if goal.waiting_down:
            interim[:] = False
        goal.lifted = interim
        rows = np.flatnonzero((self.candidates[self.scp] == goal.lifted).all(axis=1))
        goal.mode_index = int(rows[0]) if rows.size else 0  # row 0 of candidate_modes
        goal.pending = self._submit_selection(w, phi, copy.copy(goal.cam))
        return None

    def _replace_unposed_mode(self, w, phi) -> Selection | None:
        """Select again when the posture of the mode in force fails (module docstring); else None.

        Checked at the measured angles ``phi`` and at those one sample and ``actuation_delay_s``
        ahead at the present input.  Not while a selection is under way or due at the next step,
        nor while the body holds or waits with every wheel down.
        """
        goal = self._goal
        if not self.gains.posture_reselection:
            return None
        if goal.lifted is None or not goal.lifted.any() or goal.holding or goal.waiting_down:
            return None
        if goal.pending is not None or goal.ahead is not None:
            return None
        g = self.gains
        rate = goal.last_u if goal.last_u is not None else np.zeros(self.n)
        ahead = phi + (g.sampling_time_s + g.actuation_delay_s) * rate
        # The posture at phi is the one the slide compensation uses this step (one cache).
        if (
            self._postures.posture(goal.lifted, phi).feasible
            and self._postures.posture(goal.lifted, ahead).feasible
        ):
            return None
        goal.posture_reselections += 1
        if self.selection_worker is None:
            return self._select_now(w, phi)
        head_rate = goal.last_head_rate if goal.last_head_rate is not None else np.zeros(3)
        w_next = w + g.sampling_time_s * head_rate
        phi_next = phi + g.sampling_time_s * rate
        goal.pending = self._submit_selection(w_next, phi_next, copy.copy(goal.cam))
        return None

    def _select_now(self, w, phi) -> Selection:
        """Select the mode of the period starting now from the measured state, in this thread."""
        goal = self._goal
        selection = self.selector.select(
            self._law(self.scp), self.candidates[self.scp], w, phi, goal.w_d, goal.cam, goal.lifted
        )
        self._apply_selection(selection)
        return selection

    def _collect_selection(self, phi) -> Selection | None:
        """Apply the worker's selection once it is done; None while it runs (or when stale).

        The worker screened the postures at the joint angles it was given, predicted one sample
        ahead; ``phi`` is the measured state now.  The chosen mode is applied only if its posture
        is feasible at ``phi`` too (:meth:`_posed_at`).
        """
        goal = self._goal
        pending = goal.pending
        if pending is None or not pending.future.done():
            return None
        goal.pending = None
        selection = pending.future.result()
        if pending.scp != self.scp or pending.cam is not goal.cam:
            return None  # the phase changed while it ran
        selection = self._posed_at(selection, phi)
        self._apply_selection(selection)
        return selection

    def _posed_at(self, selection: Selection, phi) -> Selection:
        """Return ``selection``, or its cheapest feasible row whose posture is feasible at ``phi``.

        Near the edge of feasibility (a grounded pair's load crossing zero) a posture feasible at
        the predicted angles can be infeasible at the measured ones, and the pitch joints would
        then keep the previous mode's posture under the new mode's input.  The rows the selection
        found feasible are tried in the order of their cost (J (24)); when none has a posture at
        ``phi``, the selection says so (``posture_ok`` False) and the controller holds.
        """
        lifted = selection.lifted
        if not selection.posture_ok or not lifted.any():
            return selection
        if self.selector.posture_feasible(lifted[None], phi)[0]:
            return selection
        table = self.candidates[self.scp]
        rows = np.flatnonzero(selection.feasible)
        rows = rows[np.argsort(selection.cost[rows], kind='stable')]
        rows = rows[rows != selection.index]
        posed = self.selector.posture_feasible(table[rows], phi) if rows.size else np.zeros(0, dtype=bool)
        self._goal.reposed_selections += 1
        if not posed.any():
            return dataclasses.replace(selection, posture_ok=False)
        index = int(rows[np.argmax(posed)])
        return dataclasses.replace(selection, index=index, lifted=table[index].copy())

    def _apply_selection(self, selection: Selection) -> None:
        """Take the selected mode, or hold when none is feasible and the policy says so."""
        goal = self._goal
        goal.waiting_down = False
        goal.mode_feasible = selection.any_feasible
        goal.infeasible_selections += int(not goal.mode_feasible)
        goal.holding = not goal.mode_feasible and self.gains.infeasible_policy == 'hold'
        # No predicted candidate has a feasible posture: hold too (never an infeasible posture,
        # core/posture.py); the hold ramps u to rest before every wheel comes down.
        goal.holding = goal.holding or not selection.posture_ok
        if goal.holding and goal.lifted is not None and phases.input_too_fast_to_drop(goal, self.gains):
            return  # the mode in force stays while the step ramps u to rest (step)
        goal.mode_index = selection.index
        goal.lifted = np.zeros(self.n, dtype=bool) if goal.holding else selection.lifted

    def _select_ahead(self, since_origin: float, w, phi, u, head_rate) -> None:
        """``selection_lead_samples`` before a switching time, start its selection from the predicted state.

        ``since_origin`` [s] is the time since the switching clock's origin (the goal's start, or
        the last shift on convergence).
        """
        goal = self._goal
        g = self.gains
        lead = g.selection_lead_samples * g.sampling_time_s
        upcoming = int(math.floor((since_origin + lead) / g.switching_period_s + 1e-9))
        if upcoming == goal.period or goal.ahead is not None:
            return
        # The state at t_k if u is held until then: (13) and phi_dot = u.
        w_next = w + lead * head_rate
        phi_next = phi + lead * u
        goal.ahead = self._submit_selection(w_next, phi_next, copy.copy(goal.cam))

    def _finish(self, code: ResultCode, message: str, t_s: float, w, phi) -> ControlOutput:
        goal = self._goal
        goal.result = code
        goal.message = message
        out = self._output(w, phi, np.zeros(self.n), t_s - goal.t0)
        out.lifted = np.zeros(self.n, dtype=bool)
        out.finished = True
        out.result = code
        out.message = message
        return out

    def _output(self, w, phi, u, elapsed) -> ControlOutput:
        goal = self._goal
        head_error = w - goal.w_d
        centres = self.model.link_centres(w, phi)
        return ControlOutput(
            u=u,
            lifted=goal.lifted.copy() if goal.lifted is not None else np.zeros(self.n, dtype=bool),
            phase=self.scp,
            num_phases=self.n,
            main_phase=goal.phase,
            mode_index=goal.mode_index,
            scp_error=float(phi[self.scp - 1] - goal.target[self.scp - 1]),
            head_position_error=float(np.hypot(head_error[0], head_error[1])),
            head_yaw_error=float(abs(geometry.wrap_angle(head_error[2]))),
            min_self_distance=float(geometry.min_self_distance(centres)),
            joint_limit_margin=float((self.robot.phi_limit_rad - np.abs(phi)).min()),
            elapsed_s=float(elapsed),
            mode_feasible=goal.mode_feasible,
            holding=goal.holding,
            relief=bool(goal.reliefs),
            infeasible_selections=goal.infeasible_selections,
            relief_phases=goal.relief_phases,
            deferred_phases=goal.deferrals,
            reposed_selections=goal.reposed_selections,
            posture_reselections=goal.posture_reselections,
            shape_guard=goal.guarded,
        )
