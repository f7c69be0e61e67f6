"""Kinematic simulator: a sampled controller driving the wheel-constraint model.

The controller computes ``u`` once per sampling period and it is held; between samples the plant
integrates the wheel constraints with RK4 (:meth:`SnakeModel.integrate`), so the log shows what a
sampled controller really does to the head.  The plant uses the controller's own
:class:`SnakeModel`: one implementation of the kinematics.

A run is judged from the plant's state, not from the controller's view
(:func:`~snake_shape_ros.core.acceptance.judge`): the controller says only whether its phases
ran out; the head's largest errors, the smallest joint-limit margin and self-distance over every
sample and the final joint error are the plant's.  ``result`` is the accepted code
(:meth:`~snake_shape_ros.core.acceptance.Verdict.code`), ``success`` the verdict.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from snake_shape_ros.core import geometry
from snake_shape_ros.core.acceptance import AcceptanceLimits, GoalEvidence, Verdict, judge
from snake_shape_ros.core.runlog import RunLog
from snake_shape_ros.core.status import ResultCode


@dataclass
class SimulationResult:
    """Outcome and figures of one simulated shape change (SI units).

    Attributes
    ----------
    result : ResultCode
        The goal's code from the plant's truth: SUCCESS only when accepted, the code of the
        first broken guarantee when the phases ran out but a guarantee broke, otherwise the
        controller's (DEADLOCK, TIMEOUT).
    message : str
        The controller's word on it, and the verdict's when not accepted.
    elapsed_s : float
        Simulated time to the end [s].
    head_pos_err_max_m, head_yaw_err_max_rad : float
        Largest ``|(x0, y0) - (x0d, y0d)|`` and ``|theta0 - theta0d|`` over the run.
    final_joint_err_max_rad : float
        ``max_i |phi_i - phi_di|`` at the end.
    phi_max_rad : float
        Largest ``|phi_i|`` at any sample.
    joint_limit_violations : int
        Samples with some ``|phi_i| > phi_limit``.
    d_min_m : float
        Smallest self-distance (``|i - j| >= 3``) at any sample.
    max_input_step_rad_s : float
        Largest change of any joint rate from one sample to the next.
    max_switch_step_rad_s : float
        The same, only at mode switches and phase shifts.
    max_lateral_slip_m_s : float
        Largest lateral velocity of a grounded wheel over the hold intervals (every RK4 stage).
    joint_limit_margin_min_rad : float
        Smallest ``phi_limit - |phi_i|`` over the joints and the samples [rad] (negative once
        a joint passed its limit).
    infeasible_selections : int
        Mode selections in which no candidate met (22)-(23).
    relief_phases : int
        Relief phases pushed (deadlock recovery).
    deferred_phases : int
        Main phases left for a later sweep (``defer_timeout_s``).
    phase_elapsed_s : list of float
        Simulated time spent in each phase 1..n [s] (relief phases count to the phase they
        relieve; a refinement sweep adds to the phases it repeats).
    control_step_s : list of float
        Wall times of the control steps [s].
    selection_s : list of tuple
        ``(phase, wall time [s], CPU time [s], work)`` of every mode selection (``work``:
        :attr:`Selection.work`).
    log : RunLog or None
        The samples.
    controller_result : ResultCode or None
        The controller's own code (SUCCESS once its phases ran out); default ``result``.
    verdict : Verdict or None
        The acceptance check of the run.
    """

    result: ResultCode
    message: str
    elapsed_s: float
    head_pos_err_max_m: float
    head_yaw_err_max_rad: float
    final_joint_err_max_rad: float
    phi_max_rad: float
    joint_limit_violations: int
    d_min_m: float
    max_input_step_rad_s: float
    max_switch_step_rad_s: float
    max_lateral_slip_m_s: float
    joint_limit_margin_min_rad: float = math.nan
    infeasible_selections: int = 0
    relief_phases: int = 0
    deferred_phases: int = 0
    phase_elapsed_s: list = field(default_factory=list)
    control_step_s: list = field(default_factory=list)
    selection_s: list = field(default_factory=list)
    log: RunLog | None = None
    controller_result: ResultCode | None = None
    verdict: Verdict | None = None

    def __post_init__(self):
        if self.controller_result is None:
            self.controller_result = self.result

    @property
    def success(self) -> bool:
        """True when the run was accepted: every guarantee held on the plant."""
        if self.verdict is not None:
            return self.verdict.accepted
        return self.result == ResultCode.SUCCESS

    @property
    def broken(self) -> tuple[str, ...]:
        """The broken guarantees (:data:`~snake_shape_ros.core.acceptance.GUARANTEES` names)."""
        return self.verdict.broken if self.verdict is not None else ()


def simulate(
    controller,
    phi0,
    target,
    w0=None,
    substeps: int = 1,
    record: bool = True,
    progress=None,
    w_desired=None,
    time_limit_s: float = 0.0,
    target_attraction: float | None = None,
) -> SimulationResult:
    """Run one shape change of ``controller`` on the kinematic plant.

    Parameters
    ----------
    controller : ShapeController or NaiveController
        Configured controller; its ``gains.sampling_time_s`` is the sampling period.
    phi0, target : array_like, shape (n,)
        Start and target joint angles [rad].
    w0 : array_like, shape (3,), optional
        Start head pose; default ``gains.head_pose`` (Table I).
    substeps : int
        RK4 steps per sampling period.  ``u`` is held, so ``phi`` is exact; one step has a
        local head error of order ``dt^5``.
    record : bool
        Keep the :class:`RunLog`.
    progress : callable, optional
        Called as ``progress(t, output)`` after every step (for progress lines); an exception
        it raises ends the run there.
    w_desired, time_limit_s, target_attraction
        Passed to :meth:`ShapeController.start`: the head pose to hold (default ``w0``), the
        time limit (0: the profile's) and ``a_g`` of this goal (default the profile's).

    Raises
    ------
    GoalError
        For an invalid start or target shape (before anything moves).
    """
    gains = controller.gains
    model = controller.model
    dt = gains.sampling_time_s
    w = np.array(gains.head_pose if w0 is None else w0, dtype=float)
    w_d = w.copy() if w_desired is None else np.array(w_desired, dtype=float).reshape(3)
    phi = np.array(phi0, dtype=float)
    target = np.asarray(target, dtype=float)
    controller.start(
        0.0, w, phi, target, w_desired=w_d, time_limit_s=time_limit_s, target_attraction=target_attraction
    )
    log = RunLog(target=target.copy(), w_d=w_d.copy()) if record else None
    phi_limit = controller.robot.phi_limit_rad

    slip = step_max = switch_max = 0.0
    error = w - w_d
    pos_err = float(np.hypot(error[0], error[1]))
    yaw_err = float(abs(geometry.wrap_angle(error[2])))
    phi_max = float(np.abs(phi).max())
    violations = 0
    d_min = float(geometry.min_self_distance(model.link_centres(w, phi)))
    step_times, selection_times = [], []
    phase_steps = np.zeros(controller.n, dtype=int)
    u_prev, lifted_prev, phase_prev = np.zeros(controller.n), None, None
    k = 0
    while True:
        t = k * dt
        started = time.perf_counter()
        out = controller.step(t, w, phi)
        step_times.append(time.perf_counter() - started - out.selection_time_s)
        if out.selection is not None:
            selection_times.append(
                (out.phase, out.selection.wall_time_s, out.selection.cpu_time_s, out.selection.work)
            )
        # The controller measured the self-distance of this state already.
        d_min = min(d_min, out.min_self_distance)
        change = float(np.abs(out.u - u_prev).max())
        step_max = max(step_max, change)
        switched = (lifted_prev is not None and not np.array_equal(out.lifted, lifted_prev)) or (
            phase_prev is not None and out.phase != phase_prev
        )
        if switched or out.finished:
            switch_max = max(switch_max, change)
        if log is not None:
            log.append(t, w, phi, out.u, ~out.lifted, out.phase, out.mode_index)
        if progress is not None:
            progress(t, out)
        if out.finished:
            break
        phase_steps[(out.main_phase or out.phase or 1) - 1] += 1
        grounded = ~out.lifted
        w, phi, interval_slip = model.integrate_with_slip(w, phi, out.u, grounded, dt, substeps)
        slip = max(slip, interval_slip)
        error = w - w_d
        pos_err = max(pos_err, float(np.hypot(error[0], error[1])))
        yaw_err = max(yaw_err, float(abs(geometry.wrap_angle(error[2]))))
        phi_max = max(phi_max, float(np.abs(phi).max()))
        violations += int(np.abs(phi).max() > phi_limit)
        u_prev, lifted_prev, phase_prev = out.u, out.lifted, out.phase
        k += 1
    final_error = float(np.abs(phi - target).max())
    evidence = GoalEvidence(
        phases_done=out.result == ResultCode.SUCCESS,
        final_joint_error_rad=final_error,
        head_position_error_max_m=pos_err,
        head_yaw_error_max_rad=yaw_err,
        joint_limit_margin_min_rad=phi_limit - phi_max,
        d_min_m=d_min,
    )
    verdict = judge(evidence, AcceptanceLimits.from_params(controller.robot, gains))
    message = out.message if verdict.accepted else f'{out.message}; {verdict.message}'
    return SimulationResult(
        result=verdict.code(out.result),
        message=message,
        elapsed_s=out.elapsed_s,
        head_pos_err_max_m=pos_err,
        head_yaw_err_max_rad=yaw_err,
        final_joint_err_max_rad=final_error,
        phi_max_rad=phi_max,
        joint_limit_violations=violations,
        joint_limit_margin_min_rad=phi_limit - phi_max,
        d_min_m=d_min,
        max_input_step_rad_s=step_max,
        max_switch_step_rad_s=switch_max,
        max_lateral_slip_m_s=slip,
        infeasible_selections=out.infeasible_selections,
        relief_phases=out.relief_phases,
        deferred_phases=out.deferred_phases,
        phase_elapsed_s=(phase_steps * dt).tolist(),
        control_step_s=step_times,
        selection_s=selection_times,
        log=log,
        controller_result=ResultCode(out.result),
        verdict=verdict,
    )
