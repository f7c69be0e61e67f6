r"""Acceptance of a shape change: one check that a goal kept every guarantee.

One function, :func:`judge`, shared by the controller node's result, ``simulate``, ``benchmark``,
the demo and the robustness matrix.  Each caller fills :class:`GoalEvidence` from the best truth
it has: the plant's ground truth in a simulation (kinematic state or pybullet), the measured head
pose and joint states on the robot.  The controller's own phase bookkeeping only says whether the
phases ran out (``phases_done``); every other guarantee is a number measured on the plant.

A goal is accepted when all of these hold (names in :data:`GUARANTEES`):

- ``phases``: the last phase passed its convergence test (18);
- ``final_shape``: :math:`\max_i |\phi_i - \phi_{id}| \le` ``accept_final_rad`` at the end (above
  ``final_tolerance_rad``, the refinement's own target, so that the line is not met by construction);
- ``head``: :math:`\max_t \|(x_0, y_0)(t) - (x_{0d}, y_{0d})\| \le` ``head_position_tolerance_m``
  and :math:`\max_t |\theta_0(t) - \theta_{0d}| \le` ``head_yaw_tolerance_rad``;
- ``joint_limit``: :math:`\min_t \min_i (\phi_{limit} - |\phi_i(t)|) \ge 0`, constraint (23);
- ``self_distance``: :math:`d_{min} = \min_t \min_{|i-j| \ge 3} d_{\{i,j\}}(t) \ge d_s`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from snake_shape_ros.core.status import ResultCode

#: The guarantees, in the order a broken one is reported (the first broken one names the code).
GUARANTEES = ('joint_limit', 'self_distance', 'head', 'final_shape', 'phases')

#: The result code of each broken guarantee; ``phases`` keeps the controller's own code.
BROKEN_CODE = {
    'joint_limit': ResultCode.JOINT_LIMIT_PASSED,
    'self_distance': ResultCode.SELF_DISTANCE_BROKEN,
    'head': ResultCode.HEAD_NOT_HELD,
    'final_shape': ResultCode.FINAL_SHAPE_MISSED,
}


@dataclass(frozen=True)
class AcceptanceLimits:
    """The pass lines of :func:`judge` (SI units).

    Attributes
    ----------
    final_error_rad : float
        Largest final joint error accepted [rad].
    head_position_tolerance_m : float
        Largest head position error accepted at any time [m].
    head_yaw_tolerance_rad : float
        Largest head yaw error accepted at any time [rad].
    self_collision_distance_m : float
        d_s: smallest distance between link centres with |i - j| >= 3 accepted [m].
    """

    final_error_rad: float
    head_position_tolerance_m: float
    head_yaw_tolerance_rad: float
    self_collision_distance_m: float

    @classmethod
    def from_params(cls, robot, gains) -> AcceptanceLimits:
        """Take the pass lines of a robot and a profile.

        Parameters
        ----------
        robot : RobotParams
            ``self_collision_distance_m`` (d_s).
        gains : ShapeControlParams
            ``accept_final_rad``, ``accept_head_position_m`` and ``accept_head_yaw_rad``.
        """
        return cls(
            final_error_rad=float(gains.accept_final_rad),
            head_position_tolerance_m=float(gains.accept_head_position_m),
            head_yaw_tolerance_rad=float(gains.accept_head_yaw_rad),
            self_collision_distance_m=float(robot.self_collision_distance_m),
        )


@dataclass(frozen=True)
class GoalEvidence:
    """What a goal did, measured on the plant (SI units).

    Attributes
    ----------
    phases_done : bool
        The last phase passed (18): the controller's word, the only one taken from it.
    final_joint_error_rad : float
        max_i |phi_i - phi_di| at the end [rad].
    head_position_error_max_m : float
        Largest |(x0, y0) - (x0d, y0d)| during the goal [m].
    head_yaw_error_max_rad : float
        Largest |theta0 - theta0d| during the goal [rad].
    joint_limit_margin_min_rad : float
        Smallest phi_limit - |phi_i| over the joints and the goal [rad]; negative once a joint
        passed its limit.
    d_min_m : float
        Smallest distance between link centres with |i - j| >= 3 during the goal [m].
    """

    phases_done: bool
    final_joint_error_rad: float
    head_position_error_max_m: float
    head_yaw_error_max_rad: float
    joint_limit_margin_min_rad: float
    d_min_m: float


@dataclass(frozen=True)
class Verdict:
    """The outcome of :func:`judge`.

    Attributes
    ----------
    accepted : bool
        Every guarantee held.
    broken : tuple of str
        The broken guarantees, in :data:`GUARANTEES` order; empty when accepted.
    message : str
        One line for a person: what broke and by how much, or that every guarantee held.
    """

    accepted: bool
    broken: tuple[str, ...]
    message: str

    def code(self, controller_code: ResultCode) -> ResultCode:
        """Give the result code of the goal.

        Parameters
        ----------
        controller_code : ResultCode
            The controller's own outcome (SUCCESS when its phases ran out).

        Returns
        -------
        ResultCode
            SUCCESS when accepted; the code of the first broken guarantee when the controller
            saw SUCCESS; otherwise the controller's code (DEADLOCK, TIMEOUT, ...), which already
            says the goal was not accepted.
        """
        if self.accepted:
            return ResultCode.SUCCESS
        if controller_code != ResultCode.SUCCESS:
            return ResultCode(controller_code)
        for name in self.broken:
            if name in BROKEN_CODE:
                return BROKEN_CODE[name]
        return ResultCode.DEADLOCK


def phases_done(code) -> bool:
    """Tell whether a result code says the phases ran out (SUCCESS, or a broken guarantee's code).

    A client that reads a node's result (the demo, the robustness matrix) judges the goal again
    from its own truth; the phases are the one guarantee it takes from the code.
    """
    return int(code) == ResultCode.SUCCESS or int(code) in {int(c) for c in BROKEN_CODE.values()}


#: The keys of a run's figures (a benchmark trial, a demo summary, a robustness row) that
#: :func:`evidence_from_figures` reads, per :class:`GoalEvidence` field.
FIGURE_KEYS = {
    'final_joint_error_rad': 'final_joint_err_max_rad',
    'head_position_error_max_m': 'head_pos_err_max_m',
    'head_yaw_error_max_rad': 'head_yaw_err_max_rad',
    'joint_limit_margin_min_rad': 'joint_limit_margin_min_rad',
    'd_min_m': 'd_min_m',
}


def evidence_from_figures(figures) -> GoalEvidence:
    """Return the evidence in a run's figures (a mapping with :data:`FIGURE_KEYS` and ``phases_done``).

    A missing figure is NaN, so its guarantee counts as broken; a missing ``phases_done`` is
    False.
    """
    values = {field: float(figures.get(key, math.nan)) for field, key in FIGURE_KEYS.items()}
    return GoalEvidence(phases_done=bool(figures.get('phases_done', False)), **values)


def _bad(value: float) -> bool:
    return not math.isfinite(value)


def judge(evidence: GoalEvidence, limits: AcceptanceLimits) -> Verdict:
    """Judge a goal against every guarantee (module docstring).

    A non-finite figure counts as broken: a guarantee that could not be measured did not hold.

    Parameters
    ----------
    evidence : GoalEvidence
        The goal's figures from the plant.
    limits : AcceptanceLimits
        The pass lines.

    Returns
    -------
    Verdict
        Accepted, or the broken guarantees with a message that gives each figure and its line.
    """
    e, lim = evidence, limits
    failures: dict[str, str] = {}
    if _bad(e.joint_limit_margin_min_rad) or e.joint_limit_margin_min_rad < 0.0:
        failures['joint_limit'] = f'a joint passed its limit by {-e.joint_limit_margin_min_rad:.4f} rad'
    if _bad(e.d_min_m) or e.d_min_m < lim.self_collision_distance_m:
        failures['self_distance'] = f'd_min {e.d_min_m:.4f} m < d_s {lim.self_collision_distance_m:.4f} m'
    head = []
    if _bad(e.head_position_error_max_m) or e.head_position_error_max_m > lim.head_position_tolerance_m:
        head.append(
            f'{e.head_position_error_max_m * 1e3:.1f} mm > {lim.head_position_tolerance_m * 1e3:.1f} mm'
        )
    if _bad(e.head_yaw_error_max_rad) or e.head_yaw_error_max_rad > lim.head_yaw_tolerance_rad:
        head.append(f'{e.head_yaw_error_max_rad:.4f} rad > {lim.head_yaw_tolerance_rad:.4f} rad')
    if head:
        failures['head'] = 'head moved ' + ', '.join(head)
    if _bad(e.final_joint_error_rad) or e.final_joint_error_rad > lim.final_error_rad:
        failures['final_shape'] = (
            f'final joint error {e.final_joint_error_rad:.4f} rad > {lim.final_error_rad:.4f} rad'
        )
    if not e.phases_done:
        failures['phases'] = 'the phases did not finish'
    broken = tuple(name for name in GUARANTEES if name in failures)
    if not broken:
        return Verdict(True, (), 'accepted: every guarantee held')
    return Verdict(False, broken, 'not accepted: ' + '; '.join(failures[name] for name in broken))
