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

Beyond the paper (which names deadlock avoidance as future work):

- **Deadlock recovery by relief phases.**  In phase i the joints behind the SCP follow its
  motion; when one of them, j, reaches its limit, (28) stops tracking and the SCP stalls.  The
  null space could move j back only with wheel j lifted, and that mode may be statically
  unstable, which is the paper's deadlock.  So, at a switching time, when the SCP moved less than
  ``relief_min_progress_rad`` over the last period while a rear joint j is within
  ``relief_margin_rad`` of its limit, a *relief phase* with SCP j is pushed: wheels 1..j-1 are
  grounded, so joints 1..j-1 (phase i's work included) and the head stay where they are, and
  j's cam swings it ``relief_swing_rad`` away from the limit (to at most ``phi_limit - k0``
  beyond zero).  When it has converged (18), phase i resumes with a new cam from where its SCP
  stands.  With the target attraction on (``a_g > 0``, :mod:`~snake_shape_ros.core.cost`), a
  joint j on the side of its own target (same sign) gets no relief phase: V_g draws it there,
  and a swing away would fight it.  Relief phases can nest; at most ``max_reliefs_per_phase``
  are pushed per phase, so the progress watch below always has the last word.  Phase shifts
  still happen only at switching times and only after (18), where ``u_t`` is near zero, so the
  input keeps its continuity.
- **Goal preview** (``goal_preview``, :mod:`~snake_shape_ros.core.preview`): a deadlock that
  no relief phase undoes (a rear curled to the wrong side of the free space) is foreseen by
  running the goal on the kinematic model first, with a twin of this controller
  (:meth:`ShapeController.preview`); when it would not succeed, the fallbacks'
  target attractions ``a_g`` are tried, and the goal runs with the first that succeeds
  (``start(..., target_attraction=a_g)``, per goal).
- **Refinement sweeps.**  On a real or simulated robot, wheel slip and the pitch motion of
  lifting move joints that an earlier phase had finished (the paper's experiment ended 0.18 rad
  off).  When the last phase converges with some joint further than ``final_tolerance_rad`` from
  its target, the sweep starts again at the first such joint, up to ``max_sweeps`` sweeps.
- **Hold compensation** (``hold_compensation``): ``u`` is held for a sampling period while the
  body moves, so the constraints it was computed for drift; the input is evaluated at the state
  predicted for the middle of the hold interval from the previous input (one Euler half step of
  (13) and ``phi_dot = u``), which turns the per-sample head drift from O(dt^2) into O(dt^3).
  On a robot the input moves the body later than the state it was computed from was measured:
  joint-state and command latency, and the servos' velocity loop, which follows a new rate
  with a time constant.  ``actuation_delay_s`` adds that delay to the half step, so the input
  fits the state the joints are in while they carry it out.  Measured on the pybullet bridge
  (``hardware``, ``tools/plant_run``, README): the velocity loop's 30 ms alone turned the head
  of ``sec5f_0`` by 0.039 rad against 0.011 without it.
- **Infeasible selections are never silent.**  When no candidate meets (22)-(23) the step says
  so (``mode_feasible`` False, ``infeasible_selections`` counted per goal) and
  ``gains.infeasible_policy`` decides: ``least_violating`` applies the candidate with the
  smallest violation (as the paper's selection would), ``hold`` applies zero input with every
  wheel down until the selection of a later switching time finds a feasible candidate.
- **A bound on the input's step** (``input_step_limit_rad_s2``, a): the applied input is
  ``k_a u`` with one common factor ``k_a`` in [0, 1], which keeps (1) as ``k_u`` of (30) does
  (the head rate scales with it) and slows the cam with it, so that no joint rate changes by
  more than ``a dt`` in one sample (:func:`~snake_shape_ros.core.joint_input.input_step_scale`).
  A scale cannot follow u round a sharp turn at speed, so the step looks ahead: it evaluates
  the same input at the states that the present u reaches over the next
  ``LOOKAHEAD_SAMPLES`` samples (two batches, the cam and k_eta (16) run on), and slows down
  in time for the turns and brakes it finds (a turn per sample grows with the square of the
  speed).  A new
  SCP's cam starts from rest, so a phase shift, the goal's end and a relief phase wait while
  ``max |u| > a dt`` (the rear joints may still follow the old SCP's feedback several times
  faster than the SCP): a shift or the end waits for the next switching time; a due relief
  phase brakes the body to rest and is pushed at the next switching time.  Not in the paper.
- **Transition support** (``transition_support``): a switch's lifts and lowerings take a few
  tenths of a second on the robot, and a wheel may leave the ground before another touches it,
  so the selection also asks (22) at ``t_k`` of the wheels grounded in both the present mode
  and the candidate (:meth:`~snake_shape_ros.core.selection.ModeSelector.transition_margins`).
  Not in the paper.
- **Shape guard** (``shape_guard_rad``): with the wheels ahead of the SCP grounded, the head
  can only be corrected by moving the joints that earlier phases finished, and on a real body
  the front's wheels slip (the head turns as one piece with the finished links), so every
  correction of the head leaves finished joints off their targets.  Measured on the pybullet
  bridge (``hardware``, Fig. 5, one process, ``tools/plant_run``): with the head feedback's dead
  zones the finished joints ended 19 mrad off; with no head feedback (1 m / 1 rad dead zones),
  3 mrad, the head 7.2 mm / 0.037 rad off.  So once a finished joint (1 .. i-1 in phase i) is
  ``shape_guard_rad`` off, the head feedback takes the wider dead zones
  ``shape_guard_deadband_m`` and ``shape_guard_deadband_rad`` for the rest of the goal: the
  head budget is spent instead of the shape's, and the head is still corrected beyond them.
  Not in the paper.
- Progress is watched: with no phase shift and no new best SCP error for
  ``deadlock_timeout_s`` the goal ends DEADLOCK, and ``time_limit_s`` ends it TIMEOUT.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np

from snake_shape_ros.core import geometry, modes
from snake_shape_ros.core.cam import CamCurve, cam_speed
from snake_shape_ros.core.joint_input import JointInput, input_step_scale, null_space_gain
from snake_shape_ros.core.model import SnakeModel
from snake_shape_ros.core.preview import preview_goal
from snake_shape_ros.core.selection import Selection, make_selector
from snake_shape_ros.core.status import GoalError, ResultCode

# A new best SCP error must beat the old one by this much to count as progress [rad].
PROGRESS_STEP_RAD = 1e-3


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


# The step bound (input_step_limit_rad_s2): samples ahead over which it looks for a turn of u,
# and the share of the bound a turn may take (the rest is for slowing down).
LOOKAHEAD_SAMPLES = 10
TURN_SHARE = 0.8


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
        No feasible candidate and ``infeasible_policy`` is ``hold``: zero input, wheels down.
    relief : bool
        The running phase is a relief phase (deadlock recovery), not a main phase.
    infeasible_selections, relief_phases : int
        Selections without a feasible candidate, and relief phases pushed, in this goal.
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
    shape_guard: bool = False

    @property
    def selection_time_s(self) -> float:
        """Wall time of the mode selection made in this step [s] (0 when none)."""
        return self.selection.wall_time_s if self.selection is not None else 0.0


@dataclass
class _Goal:
    """State of a running shape change."""

    t0: float
    target: np.ndarray
    w_d: np.ndarray
    time_limit_s: float
    phase: int = 1
    sweep: int = 1
    reliefs_in_phase: int = 0
    # Stack of (SCP joint, its desired value) of the relief phases above the main phase.
    reliefs: list = field(default_factory=list)
    scp_target: float = 0.0
    scp_at_switch: float | None = None
    last_u: np.ndarray | None = None
    last_head_rate: np.ndarray | None = None
    period: int = -1
    cam: CamCurve | None = None
    lifted: np.ndarray | None = None
    mode_index: int = 0
    last_t: float | None = None
    best_error: float = math.inf
    last_progress_t: float = 0.0
    result: ResultCode | None = None
    message: str = ''
    mode_feasible: bool = True
    holding: bool = False
    # With a selection worker, after a phase shift: lifting only the new SCP's wheel would leave
    # an unstable support while the old mode's wheels come down (transition_support), so every
    # wheel is down and u = 0 until the selection is applied.
    waiting_down: bool = False
    # A relief phase is due but u is still moving: brake to rest, push it at the next t_k.
    braking: bool = False
    infeasible_selections: int = 0
    relief_phases: int = 0
    # The shape guard is on: the head feedback takes the guard's dead zones.
    guarded: bool = False
    # a_g of the target attraction V_g in this goal [1/rad^2] (0: off, the paper).
    a_g: float = 0.0
    # With a selection worker: the selection started one sample before the next switching
    # time (ahead), and the one whose result the present period waits for (pending).
    ahead: _PendingSelection | None = None
    pending: _PendingSelection | None = None


@dataclass
class _PendingSelection:
    """A mode selection running in the worker, for SCP ``scp`` with the cam ``cam``."""

    scp: int
    cam: CamCurve
    future: object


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
        self._goal: _Goal | None = None
        # An executor (``submit``) to run the mode selection off the control loop; None runs it
        # inside the step (the kinematic simulator and the benchmark).  With one, a selection
        # starts one sample before its switching time from the predicted state, and the step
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
        self._goal = _Goal(
            t0=float(t_s),
            target=target,
            w_d=w_d,
            time_limit_s=limit,
            last_progress_t=float(t_s),
            a_g=a_g,
        )
        for law in (*self.inputs.values(), *self.guarded_inputs.values()):
            law.set_target(target, a_g)  # phi^d and a_g of V_g, the target attraction (core/cost.py)
        self._enter(1, float(target[0]), np.asarray(phi, dtype=float), float(t_s))

    def stop(self) -> None:
        """Drop the goal; the next steps return zero input with every wheel down."""
        self._goal = None

    def preview(self, w, phi, phi_target, w_desired=None, time_limit_s: float = 0.0, should_stop=None):
        """Run a goal on the kinematic model before it starts (:func:`preview.preview_goal`).

        The runs use a twin of this controller (same robot and gains, built on the first call,
        selection in the step), so a goal this controller runs meanwhile is not touched.  Not
        thread-safe: one preview at a time.  Returns the :class:`preview.PreviewOutcome`, whose
        ``a_g`` goes to :meth:`start` as ``target_attraction``.
        """
        if self._preview_twin is None:
            self._preview_twin = ShapeController(self.robot, self.gains, self._mode_table)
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
        goal = self._goal
        return goal.reliefs[-1][0] if goal.reliefs else goal.phase

    def _law(self, scp: int) -> JointInput:
        """Return the input law of SCP ``scp``, with the shape guard's dead zones once it is on."""
        return (self.guarded_inputs if self._goal.guarded else self.inputs)[scp]

    def _update_guard(self, phi) -> None:
        """Turn the shape guard on once a joint that an earlier phase finished is off its target."""
        goal = self._goal
        limit = self.gains.shape_guard_rad
        if goal.guarded or limit <= 0.0 or goal.phase < 2:
            return
        finished = np.abs(phi[: goal.phase - 1] - goal.target[: goal.phase - 1])
        goal.guarded = bool(finished.max() >= limit)

    def _enter(self, scp: int, desired: float, phi, t_s: float) -> None:
        """Make joint ``scp`` the SCP with a cam from its present angle to ``desired``."""
        g = self.gains
        goal = self._goal
        goal.scp_target = desired
        goal.cam = CamCurve.plan(float(phi[scp - 1]), desired, g.cam_min_duration_s, g.cam_peak_rate_rad_s)
        goal.best_error = math.inf
        goal.last_progress_t = t_s
        goal.scp_at_switch = None

    # ------------------------------------------------------------------ the loop
    def idle_output(self) -> ControlOutput:
        """Zero input, every wheel down."""
        return ControlOutput(u=np.zeros(self.n), lifted=np.zeros(self.n, dtype=bool))

    def _running_goal(self) -> _Goal | None:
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
        elapsed = t_s - goal.t0
        dt = g.sampling_time_s if goal.last_t is None else max(t_s - goal.last_t, 0.0)
        goal.last_t = t_s

        selection = None
        period = int(math.floor(elapsed / g.switching_period_s + 1e-9))
        if period != goal.period:
            goal.period = period
            if self._convergence_test(t_s, phi):
                return self._finish(ResultCode.SUCCESS, self._success_message(phi), t_s, w, phi)
            goal.braking = False
            self._recover_from_stall(t_s, phi)
            goal.scp_at_switch = float(phi[self.scp - 1])
            selection = self._switch_mode(w, phi)
        elif goal.pending is not None:
            selection = self._collect_selection()

        error = abs(phi[self.scp - 1] - goal.scp_target)
        if error < goal.best_error - PROGRESS_STEP_RAD:
            goal.best_error = error
            goal.last_progress_t = t_s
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
        if goal.holding or goal.waiting_down:  # the cam waits (for a feasible or a pending selection)
            goal.last_u, goal.last_head_rate = np.zeros(self.n), np.zeros(3)
            out = self._output(w, phi, np.zeros(self.n), elapsed)
            out.selection = selection
            return out

        self._update_guard(phi)
        t_k = goal.t0 + period * g.switching_period_s
        k_eta = null_space_gain(t_s - t_k, g.switching_period_s, g.k_eta)
        scp_ref, scp_rate = goal.cam.reference()
        w_eval, phi_eval = w, phi
        if g.hold_compensation and goal.last_u is not None:
            half = 0.5 * g.sampling_time_s + g.actuation_delay_s
            w_eval = w + half * goal.last_head_rate
            phi_eval = phi + half * goal.last_u
        terms = self._law(self.scp)(
            w_eval[None], phi_eval[None], goal.lifted[None], goal.w_d, float(scp_ref), float(scp_rate), k_eta
        )
        u, head_rate = terms.u[0], terms.head_rate[0]
        speed = float(cam_speed(terms, g)[0])
        scale = 1.0
        if g.input_step_limit_rad_s2 > 0.0:
            last = goal.last_u if goal.last_u is not None else np.zeros(self.n)
            max_step = g.input_step_limit_rad_s2 * g.sampling_time_s
            cap = 0.0
            if not goal.braking:
                cap = self._speed_cap(goal, w_eval, phi_eval, terms, speed, t_s - t_k, max_step)
            scale = input_step_scale(u, last, max_step, cap)
            u, head_rate = scale * u, scale * head_rate
        goal.last_u = u
        goal.last_head_rate = head_rate
        goal.cam.advance(g.sampling_time_s if dt == 0.0 else dt, scale * speed)
        if self.selection_worker is not None:
            self._select_ahead(elapsed, w, phi, u, head_rate)
        out = self._output(w, phi, u, elapsed)
        out.selection = selection
        return out

    def _speed_cap(self, goal, w, phi, terms, cam_rate, since_switch, max_step) -> float:
        """Return the common scale of u that lets u take the turns ahead within ``max_step``.

        The input at the states that the present u reaches over the next ``LOOKAHEAD_SAMPLES``
        samples (the same kernel, the cam and k_eta (16) run on) shows how fast u turns and
        brakes along the path.  At a common scale ``k`` a turn per sample scales with ``k^2``
        (the path is run ``k`` times faster, and u is ``k`` times smaller), so sample i ahead
        wants ``k_i = sqrt(TURN_SHARE max_step / turn_i)``; slowing down takes at most
        ``(1 - TURN_SHARE) max_step`` per sample, so the scale now may exceed ``k_i`` by what
        i - 1 samples of slowing remove.  The self-collision brake's share of ``u_ker`` is
        taken as linear in k_eta here (it rarely binds).
        """
        g = self.gains
        dt = g.sampling_time_s
        u = terms.u[0]
        ahead = np.arange(1, LOOKAHEAD_SAMPLES + 1, dtype=float)[:, None]
        cam = goal.cam
        progress = cam.progress + ahead[:, 0] * dt * cam_rate / cam.duration
        scp_ref, scp_rate = cam.reference(progress)
        # With an actuation delay the next evaluation state also moves by the delay times the
        # change of u (hold compensation), once: without it the turns ahead come a sample early.
        shift = np.zeros_like(u)
        if g.hold_compensation and goal.last_u is not None:
            shift = g.actuation_delay_s * (u - goal.last_u)
        states = (
            w[None] + ahead * dt * terms.head_rate[0][None],
            phi[None] + ahead * dt * u[None] + shift[None],
            goal.lifted[None],
            goal.w_d,
            scp_ref,
            scp_rate,
        )
        # u_ker of (11) is linear in k_eta (16), which rises and falls within a period: the
        # input before (30) at k_eta = 0 and 1 gives it at every sample's own k_eta.
        law = self._law(self.scp)
        tracking = law(*states, 0.0)
        unit = law(*states, 1.0)
        u_t = tracking.u / tracking.k_u[:, None]
        u_ker = unit.u / unit.k_u[:, None] - u_t
        k_eta = null_space_gain(since_switch + ahead * dt, g.switching_period_s, g.k_eta)
        path = u_t + k_eta * u_ker
        peak = np.abs(path).max(axis=1, keepdims=True)
        path = path * np.minimum(1.0, g.u_limit_rad_s / np.maximum(peak, 1e-12))
        turns = np.abs(np.diff(np.vstack([u[None], path]), axis=0)).max(axis=1)
        with np.errstate(divide='ignore'):
            wanted = np.sqrt(TURN_SHARE * max_step / turns)
        size = max(float(np.abs(u).max()), 1e-9)
        slowing = (1.0 - TURN_SHARE) * max_step / size * np.arange(LOOKAHEAD_SAMPLES)
        return float(min(1.0, (wanted + slowing).min()))

    # ------------------------------------------------------------------ mode selection
    def _submit_selection(self, w, phi, cam) -> _PendingSelection:
        """Start a selection for the present SCP in the worker."""
        scp = self.scp
        goal = self._goal
        current = None if goal.lifted is None else goal.lifted.copy()
        future = self.selection_worker.submit(
            self.selector.select, self._law(scp), self.candidates[scp], w, phi, goal.w_d, cam, current
        )
        return _PendingSelection(scp, goal.cam, future)

    def _switch_mode(self, w, phi) -> Selection | None:
        """Select the mode of the period starting now (``t_k``); see :attr:`selection_worker`."""
        goal = self._goal
        if self.selection_worker is None:
            selection = self.selector.select(
                self._law(self.scp), self.candidates[self.scp], w, phi, goal.w_d, goal.cam, goal.lifted
            )
            self._apply_selection(selection)
            return selection
        ahead, goal.ahead = goal.ahead, None
        if ahead is not None and ahead.scp == self.scp and ahead.cam is goal.cam:
            goal.pending = ahead
            return self._collect_selection()
        # A phase shift or relief at t_k that the selection ahead could not know: select now,
        # from the measured state.  A mode in force that lifts the new SCP's wheel stays on
        # until the selection is done.
        if goal.lifted is not None and goal.lifted[self.scp - 1]:
            goal.pending = self._submit_selection(w, phi, copy.copy(goal.cam))
            return self._collect_selection()
        # Otherwise, until it is done, only the new SCP's wheel is lifted: every other wheel
        # holds its constraint, so u (the tracking input, u_ker = 0) moves nothing sideways.
        # When that switch would tip the body (transition_support), every wheel is down and
        # u = 0 instead.  The selection starts from this pattern, which it will switch from.
        interim = np.zeros(self.n, dtype=bool)
        interim[self.scp - 1] = True
        during = self.selector.transition_margins(interim[None], w, phi, goal.lifted)
        goal.waiting_down = during is not None and during[0] < self.gains.stability_margin_m
        if goal.waiting_down:
            interim[:] = False
        goal.lifted = interim
        rows = np.flatnonzero((self.candidates[self.scp] == goal.lifted).all(axis=1))
        goal.mode_index = int(rows[0]) if rows.size else 0  # row 0 of candidate_modes
        goal.pending = self._submit_selection(w, phi, copy.copy(goal.cam))
        return None

    def _collect_selection(self) -> Selection | None:
        """Apply the worker's selection once it is done; None while it runs (or when stale)."""
        goal = self._goal
        pending = goal.pending
        if pending is None or not pending.future.done():
            return None
        goal.pending = None
        selection = pending.future.result()
        if pending.scp != self.scp or pending.cam is not goal.cam:
            return None  # the phase changed while it ran
        self._apply_selection(selection)
        return selection

    def _apply_selection(self, selection: Selection) -> None:
        """Take the selected mode, or hold when none is feasible and the policy says so."""
        goal = self._goal
        goal.waiting_down = False
        goal.mode_index = selection.index
        goal.mode_feasible = selection.any_feasible
        goal.infeasible_selections += int(not goal.mode_feasible)
        goal.holding = not goal.mode_feasible and self.gains.infeasible_policy == 'hold'
        goal.lifted = np.zeros(self.n, dtype=bool) if goal.holding else selection.lifted

    def _select_ahead(self, elapsed: float, w, phi, u, head_rate) -> None:
        """One sample before a switching time, start its selection from the predicted state."""
        goal = self._goal
        g = self.gains
        upcoming = int(math.floor((elapsed + g.sampling_time_s) / g.switching_period_s + 1e-9))
        if upcoming == goal.period or goal.ahead is not None:
            return
        # The state at t_k if u is held for one sample: (13) and phi_dot = u.
        w_next = w + g.sampling_time_s * head_rate
        phi_next = phi + g.sampling_time_s * u
        goal.ahead = self._submit_selection(w_next, phi_next, copy.copy(goal.cam))

    def _convergence_test(self, t_s: float, phi) -> bool:
        """(18) at a switching time; shifts the phase, returns True when the last one converged."""
        goal = self._goal
        g = self.gains
        if self._input_too_fast_to_drop():
            return False
        while self._cam_settled() and abs(phi[self.scp - 1] - goal.scp_target) < g.eps_p_rad:
            if goal.reliefs:
                goal.reliefs.pop()
                scp = self.scp
                desired = goal.reliefs[-1][1] if goal.reliefs else float(goal.target[scp - 1])
            elif goal.phase == self.n:
                off = np.flatnonzero(np.abs(phi - goal.target) > self.gains.final_tolerance_rad)
                if off.size == 0 or goal.sweep >= self.gains.max_sweeps:
                    return True
                goal.sweep += 1
                goal.phase = int(off[0]) + 1
                goal.reliefs_in_phase = 0
                scp, desired = goal.phase, float(goal.target[goal.phase - 1])
            else:
                goal.phase += 1
                goal.reliefs_in_phase = 0
                scp, desired = goal.phase, float(goal.target[goal.phase - 1])
            self._enter(scp, desired, phi, t_s)
        return False

    def _input_too_fast_to_drop(self) -> bool:
        """Tell whether a new SCP (its cam starts at rest) would make u step beyond its bound.

        At a phase shift, the end of the goal or a relief phase the input restarts from the
        new SCP's cam, at zero rate, while the rear joints may still follow the old SCP's
        feedback several times faster than it moves (``input_step_limit_rad_s2``; never with
        the bound off).
        """
        g = self.gains
        last = self._goal.last_u
        if g.input_step_limit_rad_s2 <= 0.0 or last is None:
            return False
        return float(np.abs(last).max()) > g.input_step_limit_rad_s2 * g.sampling_time_s

    def _cam_settled(self) -> bool:
        """Return True once the cam has ended or its tail moves slower than (18) lets the feedback move.

        With ``|phi_i - phi_id| < epsilon_p`` the SCP feedback of (10) asks at most
        ``K'_scp epsilon_p``; a cam rate below that adds no more to ``u_t``, so the phase may shift
        without waiting a whole switching period for the last of the cycloid's tail
        (``shift_on_cam_tail``; not in the paper, whose cam has no stated length).
        """
        cam = self._goal.cam
        if cam.finished:
            return True
        if not self.gains.shift_on_cam_tail:
            return False
        _, rate = cam.reference()
        return abs(float(rate)) <= self.gains.k_gains[3] * self.gains.eps_p_rad

    def _recover_from_stall(self, t_s: float, phi) -> None:
        """Push a relief phase when a rear joint at its limit has stalled the SCP (docstring)."""
        g = self.gains
        goal = self._goal
        scp = self.scp
        if goal.scp_at_switch is None or scp == self.n or goal.cam.finished:
            return
        # Relief phases reset the progress watch, so bound them: a body that never gets on
        # must still end DEADLOCK.
        if goal.reliefs_in_phase >= g.max_reliefs_per_phase:
            return
        if abs(phi[scp - 1] - goal.scp_at_switch) >= g.relief_min_progress_rad:
            return
        rear = np.arange(scp, self.n)  # 0-based indices of joints scp+1..n
        margins = self.robot.phi_limit_rad - np.abs(phi[rear])
        blocking = int(rear[np.argmin(margins)])
        if margins.min() >= g.relief_margin_rad:
            return
        if goal.a_g > 0.0 and np.sign(goal.target[blocking]) == np.sign(phi[blocking]):
            # V_g draws this joint towards its own target's side: a swing away would fight it.
            return
        if self._input_too_fast_to_drop():
            goal.braking = True
            return
        bound = self.robot.phi_limit_rad - g.k0_rad
        swing = phi[blocking] - math.copysign(g.relief_swing_rad, phi[blocking])
        desired = float(np.clip(swing, -bound, bound))
        goal.reliefs.append((blocking + 1, desired))
        goal.reliefs_in_phase += 1
        goal.relief_phases += 1
        self._enter(blocking + 1, desired, phi, t_s)

    def _success_message(self, phi) -> str:
        """Write the SUCCESS message, naming the joints left beyond ``final_tolerance_rad``.

        Every phase converged (18), but the head feedback moves finished joints, and
        ``max_sweeps`` bounds the refinement; the client reads the residual here and in
        ``final_joint_error_max`` rather than trusting the code alone.
        """
        error = np.abs(np.asarray(phi, dtype=float) - self._goal.target)
        off = np.flatnonzero(error > self.gains.final_tolerance_rad)
        if off.size == 0:
            return 'target shape reached'
        joints = ', '.join(str(int(j) + 1) for j in off)
        return (
            f'every phase converged, but joints {joints} are {float(error.max()):.3f} rad off at most '
            f'(final_tolerance_rad {self.gains.final_tolerance_rad:g}) after '
            f'{self._goal.sweep} sweep(s)'
        )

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
            shape_guard=goal.guarded,
        )
