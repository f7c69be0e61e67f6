"""Phases of a shape change: the SCP's cam, the convergence test (18), relief phases, sweeps.

A goal runs phases i = 1..n from head to tail (Section III).  In phase i joint i is the SCP; its
desired value follows a cam from its angle at the phase shift to its target
(:class:`~snake_shape_ros.core.cam.CamCurve`, (17)).  At a switching time ``t_k`` (4) the
convergence test (18) ``|phi_i - phi_id| < epsilon_p`` (with the cam finished) shifts the phase
to i + 1.  This module keeps that bookkeeping in :class:`GoalState` and the functions that move
it; :class:`~snake_shape_ros.core.controller.ShapeController` calls them once per step, the
input law (9)-(11) itself lives in :mod:`~snake_shape_ros.core.joint_input`.

Beyond the paper (which names deadlock avoidance as future work):

- **Relief phases** (:func:`recover_from_stall`).  In phase i the joints behind the SCP follow
  its motion; when one of them, j, reaches its limit, (28) stops tracking and the SCP stalls.
  The null space could move j back only with wheel j lifted, and that mode may be statically
  unstable, which is the paper's deadlock.  So, at a switching time, when the SCP moved less
  than ``relief_min_progress_rad`` over the last period while a rear joint j is within
  ``relief_margin_rad`` of its limit, a *relief phase* with SCP j is pushed: wheels 1..j-1 are
  grounded, so joints 1..j-1 (phase i's work included) and the head stay where they are, and
  j's cam swings it ``relief_swing_rad`` away from the limit (to at most ``phi_limit - k0``
  beyond zero).  When it has converged (18), phase i resumes with a new cam from where its SCP
  stands.  With the target attraction on (``a_g > 0``, :mod:`~snake_shape_ros.core.cost`), a
  joint j on the side of its own target (same sign) gets no relief phase: V_g draws it there,
  and a swing away would fight it.  Relief phases can nest; at most ``max_reliefs_per_phase``
  are pushed per phase, so the progress watch always has the last word.  Phase shifts still
  happen only at switching times and only after (18), where ``u_t`` is near zero, so the input
  keeps its continuity.
- **Refinement sweeps** (:func:`convergence_test`).  On a real or simulated robot, wheel slip
  and the pitch motion of lifting move joints that an earlier phase had finished (the paper's
  experiment ended 0.18 rad off).  When the last phase converges with some joint further than
  ``final_tolerance_rad`` from its target, the sweep starts again at the first such joint, up
  to ``max_sweeps`` sweeps.  A refinement sweep runs only the phases of the joints that are
  further than ``final_tolerance_rad`` off when it reaches them (:func:`sweep_next_phase`).
- **Deferred phases** (:func:`defer_stalled_phase`, ``defer_timeout_s``).  A main phase whose
  SCP makes no progress for ``defer_timeout_s`` (every mode of the phase tips the body or has
  no feasible posture at the present shape, so the phase holds or creeps) is left for later:
  the goal goes on with the next phase, joint i stays where it stands (wheel i is grounded from
  then on), and once the sweep's last phase converges a refinement sweep comes back to it,
  when the rear has moved and the support may hold.  Each deferral allows one sweep beyond
  ``max_sweeps``; at most ``max_deferrals`` per goal, so the progress watch still ends a goal
  that never gets on.  The last phase is never deferred.  Benchmark trial 473 (seed 0): at its
  start every phase-1 mode puts the centre of gravity 5.8 mm or more outside the support.
- **Shift on the cam's tail** (``shift_on_cam_tail``, :func:`cam_settled`).
- **Shift on convergence** (``shift_on_convergence``, :func:`converged_now`): the paper tests
  (18) at the switching times only, so a converged phase waits up to ``Delta T`` for its shift
  and the goal for its end.  With it, the first sample at which the test would shift the phase
  becomes a switching time: the next SCP's mode is selected there and the switching clock
  restarts, so modes still last ``Delta T`` from one selection to the next.
- **A new SCP's cam starts from rest** (:func:`input_too_fast_to_drop`): with the input step
  bound on, a phase shift, the goal's end and a relief phase wait while ``max |u| > a dt``.
- **Shape guard** (``shape_guard_rad``, :func:`update_guard`): with the wheels ahead of the SCP
  grounded, the head can only be corrected by moving the joints that earlier phases finished,
  and on a real body the front's wheels slip (the head turns as one piece with the finished
  links), so every correction of the head leaves finished joints off their targets.  Measured
  on the pybullet bridge (``hardware``, Fig. 5, one process, ``tools/plant_run``): with the
  head feedback's dead zones the finished joints ended 19 mrad off; with no head feedback
  (1 m / 1 rad dead zones), 3 mrad, the head 7.2 mm / 0.037 rad off.  So once a finished joint
  (1 .. i-1 in phase i) is ``shape_guard_rad`` off, the head feedback takes the wider dead
  zones ``shape_guard_deadband_m`` and ``shape_guard_deadband_rad`` for the rest of the goal:
  the head budget is spent instead of the shape's, and the head is still corrected beyond them.
- **Progress watch** (:func:`watch_progress`): with no phase shift and no new best SCP error
  for ``deadlock_timeout_s`` the goal ends DEADLOCK.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from snake_shape_ros.core.cam import CamCurve
from snake_shape_ros.core.status import ResultCode

# A new best SCP error must beat the old one by this much to count as progress [rad].
PROGRESS_STEP_RAD = 1e-3


@dataclass
class PendingSelection:
    """A mode selection running in the controller's worker, for SCP ``scp`` with the cam ``cam``."""

    scp: int
    cam: CamCurve
    future: object


@dataclass
class GoalState:
    """State of a running shape change (angles [rad], times [s])."""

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
    # The lift pattern applied at the last step, and while a switch's pitch move runs
    # (transition_constraints), the pattern of the wheels lifted in both modes and its end [s].
    applied_lifted: np.ndarray | None = None
    interim_lifted: np.ndarray | None = None
    interim_until: float = -math.inf
    # A relief phase is due but u is still moving: brake to rest, push it at the next t_k.
    braking: bool = False
    infeasible_selections: int = 0
    relief_phases: int = 0
    deferrals: int = 0  # main phases left for a later sweep (defer_stalled_phase)
    reposed_selections: int = 0  # worker selections without a posture at the measured angles
    posture_reselections: int = 0  # selections within a period: the mode's posture failed
    # The shape guard is on: the head feedback takes the guard's dead zones.
    guarded: bool = False
    # a_g of the target attraction V_g in this goal [1/rad^2] (0: off, the paper).
    a_g: float = 0.0
    # Origin of the switching times t_k = clock_origin + k Delta T [s]: the goal's start, or the
    # last shift on convergence (shift_on_convergence); nan means t0.
    clock_origin: float = math.nan
    # With a selection worker: the selection started selection_lead_samples before the next switching
    # time (ahead), and the one whose result the present period waits for (pending).
    ahead: PendingSelection | None = None
    pending: PendingSelection | None = None

    def __post_init__(self) -> None:
        if math.isnan(self.clock_origin):
            self.clock_origin = self.t0

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.target.size)

    @property
    def scp(self) -> int:
        """The joint (1..n) that is the SCP now: the main phase's, or a relief phase's."""
        return self.reliefs[-1][0] if self.reliefs else self.phase


def enter_phase(goal: GoalState, gains, scp: int, desired: float, phi, t_s: float) -> None:
    """Make joint ``scp`` the SCP with a cam from its present angle to ``desired`` [rad] at ``t_s``."""
    goal.scp_target = desired
    start = float(phi[scp - 1])
    goal.cam = CamCurve.plan(start, desired, gains.cam_min_duration_s, gains.cam_peak_rate_rad_s)
    goal.best_error = math.inf
    goal.last_progress_t = t_s
    goal.scp_at_switch = None


def input_too_fast_to_drop(goal: GoalState, gains) -> bool:
    """Tell whether a new SCP (its cam starts at rest) would make u step beyond its bound.

    At a phase shift, the end of the goal or a relief phase the input restarts from the
    new SCP's cam, at zero rate, while the rear joints may still follow the old SCP's
    feedback several times faster than it moves (``input_step_limit_rad_s2``; never with
    the bound off).
    """
    last = goal.last_u
    if gains.input_step_limit_rad_s2 <= 0.0 or last is None:
        return False
    return float(np.abs(last).max()) > gains.input_step_limit_rad_s2 * gains.sampling_time_s


def cam_settled(goal: GoalState, gains) -> bool:
    """Return True once the cam has ended or its tail moves slower than (18) lets the feedback move.

    With ``|phi_i - phi_id| < epsilon_p`` the SCP feedback of (10) asks at most
    ``K'_scp epsilon_p``; a cam rate below that adds no more to ``u_t``, so the phase may shift
    without waiting a whole switching period for the last of the cycloid's tail
    (``shift_on_cam_tail``; not in the paper, whose cam has no stated length).
    """
    cam = goal.cam
    if cam.finished:
        return True
    if not gains.shift_on_cam_tail:
        return False
    _, rate = cam.reference()
    return abs(float(rate)) <= gains.k_gains[3] * gains.eps_p_rad


def _scp_converged(goal: GoalState, gains, phi) -> bool:
    """(18) for the present SCP, with its cam settled (:func:`cam_settled`)."""
    return cam_settled(goal, gains) and abs(phi[goal.scp - 1] - goal.scp_target) < gains.eps_p_rad


def converged_now(goal: GoalState, gains, phi) -> bool:
    """Tell whether :func:`convergence_test` would shift the phase or end the goal at ``phi`` now.

    With ``shift_on_convergence`` the controller asks this at every sample between switching
    times; when it holds, that sample becomes a switching time (the switching clock restarts
    there), so a phase does not wait up to ``Delta T`` with its SCP on target.
    """
    return not input_too_fast_to_drop(goal, gains) and _scp_converged(goal, gains, phi)


def convergence_test(goal: GoalState, gains, t_s: float, phi) -> bool:
    """(18) at a switching time; shifts the phase, returns True when the last one converged.

    A converged relief phase returns to the phase below it; the last phase with a joint beyond
    ``final_tolerance_rad`` starts a refinement sweep at the first such joint (up to
    ``max_sweeps``).
    """
    if input_too_fast_to_drop(goal, gains):
        return False
    while _scp_converged(goal, gains, phi):
        if goal.reliefs:
            goal.reliefs.pop()
            scp = goal.scp
            desired = goal.reliefs[-1][1] if goal.reliefs else float(goal.target[scp - 1])
            enter_phase(goal, gains, scp, desired, phi, t_s)
            continue
        following = sweep_next_phase(goal, gains, phi)
        if following is None:
            off = _refinement_due(goal, gains, phi)
            if off is None:
                return True
            goal.sweep += 1
            following = int(off[0]) + 1
        _enter_main_phase(goal, gains, following, phi, t_s)
    return False


def _enter_main_phase(goal: GoalState, gains, phase: int, phi, t_s: float) -> None:
    """Start main phase ``phase`` (1-based) towards its joint's target, with no relief phase yet."""
    goal.phase = phase
    goal.reliefs_in_phase = 0
    enter_phase(goal, gains, phase, float(goal.target[phase - 1]), phi, t_s)


def _refinement_due(goal: GoalState, gains, phi) -> np.ndarray | None:
    """At the sweep's last phase: the joints off (:func:`joints_off`) when a new sweep is due, else None."""
    off = joints_off(goal, gains, phi)
    if off.size == 0 or goal.sweep >= gains.max_sweeps + goal.deferrals:
        return None
    return off


def defer_stalled_phase(goal: GoalState, gains, t_s: float, phi) -> bool:
    """Leave a stalled main phase for a later sweep (module docstring); True when it did.

    Called at a switching time ``t_s`` [s], after :func:`convergence_test`.  The phase is
    deferred when ``defer_timeout_s`` > 0, its SCP has made no progress (:func:`watch_progress`)
    for that long, it is not the sweep's last phase, fewer than ``max_deferrals`` phases were
    deferred, and u is slow enough to restart from the next SCP's cam at rest.  Its relief
    phases go with it.
    """
    if gains.defer_timeout_s <= 0.0 or goal.deferrals >= gains.max_deferrals:
        return False
    if t_s - goal.last_progress_t < gains.defer_timeout_s:
        return False
    following = sweep_next_phase(goal, gains, phi)
    if following is None or input_too_fast_to_drop(goal, gains):
        return False
    goal.deferrals += 1
    goal.reliefs.clear()
    _enter_main_phase(goal, gains, following, phi, t_s)
    return True


def sweep_next_phase(goal: GoalState, gains, phi) -> int | None:
    """Return the phase after the present main phase, or None when the present one is the sweep's last.

    The first sweep runs every phase.  A refinement sweep (``goal.sweep > 1``) aims at
    ``final_tolerance_rad``, so it runs only the phases of the joints behind the present SCP
    that are further than that from their targets: re-running a joint within it (and beyond
    ``eps_p``) would move the joints behind it again for no gain of the sweep's own aim.
    """
    if goal.sweep <= 1:
        return goal.phase + 1 if goal.phase < goal.n else None
    off = joints_off(goal, gains, phi, first=goal.phase)
    return int(off[0]) + 1 if off.size else None


def joints_off(goal: GoalState, gains, phi, first: int = 0) -> np.ndarray:
    """Return the joints further than ``final_tolerance_rad`` from their targets.

    0-based indices, ascending, of the joints ``first`` .. n - 1 at ``phi`` (n,) [rad].
    """
    error = np.abs(np.asarray(phi, dtype=float)[first:] - goal.target[first:])
    return first + np.flatnonzero(error > gains.final_tolerance_rad)


def recover_from_stall(goal: GoalState, gains, phi_limit: float, t_s: float, phi) -> None:
    """Push a relief phase when a rear joint at its limit has stalled the SCP (module docstring).

    Parameters
    ----------
    phi_limit : float
        The joints' limit [rad] (23).
    """
    scp = goal.scp
    if goal.scp_at_switch is None or scp == goal.n or goal.cam.finished:
        return
    # Relief phases reset the progress watch, so bound them: a body that never gets on
    # must still end DEADLOCK.
    if goal.reliefs_in_phase >= gains.max_reliefs_per_phase:
        return
    if abs(phi[scp - 1] - goal.scp_at_switch) >= gains.relief_min_progress_rad:
        return
    rear = np.arange(scp, goal.n)  # 0-based indices of joints scp+1..n
    margins = phi_limit - np.abs(phi[rear])
    blocking = int(rear[np.argmin(margins)])
    if margins.min() >= gains.relief_margin_rad:
        return
    if goal.a_g > 0.0 and np.sign(goal.target[blocking]) == np.sign(phi[blocking]):
        # V_g draws this joint towards its own target's side: a swing away would fight it.
        return
    if input_too_fast_to_drop(goal, gains):
        goal.braking = True
        return
    bound = phi_limit - gains.k0_rad
    swing = phi[blocking] - math.copysign(gains.relief_swing_rad, phi[blocking])
    desired = float(np.clip(swing, -bound, bound))
    goal.reliefs.append((blocking + 1, desired))
    goal.reliefs_in_phase += 1
    goal.relief_phases += 1
    enter_phase(goal, gains, blocking + 1, desired, phi, t_s)


def update_guard(goal: GoalState, gains, phi) -> None:
    """Turn the shape guard on once a joint that an earlier phase finished is off its target."""
    limit = gains.shape_guard_rad
    if goal.guarded or limit <= 0.0 or goal.phase < 2:
        return
    finished = np.abs(phi[: goal.phase - 1] - goal.target[: goal.phase - 1])
    goal.guarded = bool(finished.max() >= limit)


def watch_progress(goal: GoalState, t_s: float, phi) -> None:
    """Note a new best SCP error (better by ``PROGRESS_STEP_RAD``) as progress at ``t_s``."""
    error = abs(phi[goal.scp - 1] - goal.scp_target)
    if error < goal.best_error - PROGRESS_STEP_RAD:
        goal.best_error = error
        goal.last_progress_t = t_s


def success_message(goal: GoalState, gains, phi) -> str:
    """Write the message of a goal whose phases ran out, naming the joints beyond ``final_tolerance_rad``.

    Every phase converged (18), but the head feedback moves finished joints, and
    ``max_sweeps`` (plus one sweep per deferred phase) bounds the refinement; the acceptance check
    (:mod:`~snake_shape_ros.core.acceptance`) judges the residual, this message names it.
    """
    off = joints_off(goal, gains, phi)
    if off.size == 0:
        return 'target shape reached'
    error = np.abs(np.asarray(phi, dtype=float) - goal.target)
    joints = ', '.join(str(int(j) + 1) for j in off)
    return (
        f'every phase converged, but joints {joints} are {float(error.max()):.3f} rad off at most '
        f'(final_tolerance_rad {gains.final_tolerance_rad:g}) after '
        f'{goal.sweep} sweep(s)'
    )
