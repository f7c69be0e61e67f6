"""YAML profiles -> typed, validated parameters, the one loader for the core and every node.

``config/robot.yaml`` holds the geometry, limits and joint names (:class:`RobotParams`).
``config/controller.yaml`` holds the ``controller`` node's ``ros__parameters``, including the
paper's two gain profiles, ``simulation`` (Table I) and ``experiment`` (Section VI)
(:class:`ShapeControlParams`).  Every field carries a description and a range in its
metadata, so that the ROS nodes declare and validate parameters from the same source.

This module imports no ROS package.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

PACKAGE_NAME = 'snake_shape_ros'


class ParameterError(ValueError):
    """A parameter file or value is missing, malformed or out of range."""


def spec(
    description: str,
    low: float | None = None,
    high: float | None = None,
    choices: tuple[str, ...] | None = None,
):
    """Return dataclass field metadata: a description and an optional range or choice set.

    Parameters
    ----------
    description : str
        One line for a person, with the unit.
    low, high : float, optional
        Inclusive bounds of a number (for lists: of every element).
    choices : tuple of str, optional
        The allowed values of a string.
    """
    return {'description': description, 'low': low, 'high': high, 'choices': choices}


def _field(default, description, low=None, high=None, choices=None):
    """Dataclass field with :func:`spec` metadata; list defaults are copied per instance."""
    meta = spec(description, low, high, choices)
    if isinstance(default, list):
        return field(default_factory=lambda: list(default), metadata=meta)
    return field(default=default, metadata=meta)


def config_dir() -> Path:
    """Return the folder with the package's YAML files.

    In a source checkout (editable install) that is ``<repo>/config``; in a colcon install
    it is ``share/snake_shape_ros/config`` found through the ament index.
    """
    source = Path(__file__).resolve().parent.parent / 'config'
    if (source / 'robot.yaml').is_file():
        return source
    try:
        from ament_index_python.packages import get_package_share_directory
    except ImportError as exc:  # pragma: no cover - only without a ROS install
        raise ParameterError(f'cannot find the config folder: no {source} and no ament index') from exc
    return Path(get_package_share_directory(PACKAGE_NAME)) / 'config'


def validate(params) -> None:
    """Check every field of a parameter dataclass against its metadata.

    Raises
    ------
    ParameterError
        Naming the field, its value and the allowed range.
    """
    for f in dataclasses.fields(params):
        check_value(f, getattr(params, f.name))
    post = getattr(params, 'check', None)
    if post is not None:
        post()


def check_value(f: dataclasses.Field, value) -> None:
    """Check one value against the type and range of dataclass field ``f``."""
    meta = f.metadata
    values = value if isinstance(value, (list, tuple)) else [value]
    for v in values:
        if isinstance(v, bool) or isinstance(v, str):
            continue
        if not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ParameterError(f'{f.name}: {v!r} is not a finite number')
        if meta.get('low') is not None and v < meta['low']:
            raise ParameterError(f'{f.name}: {v} is below {meta["low"]}')
        if meta.get('high') is not None and v > meta['high']:
            raise ParameterError(f'{f.name}: {v} is above {meta["high"]}')
    if meta.get('choices') and value not in meta['choices']:
        raise ParameterError(f'{f.name}: {value!r} is not one of {", ".join(meta["choices"])}')


def from_mapping(cls, data: dict, where: str):
    """Build dataclass ``cls`` from a mapping, refusing unknown keys and converting types."""
    names = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise ParameterError(f'{where}: unknown parameter(s) {", ".join(unknown)}')
    kwargs = {}
    for name, value in data.items():
        default = names[name].default
        if default is dataclasses.MISSING:
            default = names[name].default_factory()
        try:
            # YAML true/false must not pass for a number (bool is an int subclass in Python).
            if not isinstance(default, bool) and (
                isinstance(value, bool)
                or (isinstance(value, list) and any(isinstance(v, bool) for v in value))
            ):
                raise TypeError
            if isinstance(default, bool):
                if not isinstance(value, bool):
                    raise TypeError
            elif isinstance(default, float):
                value = float(value)
            elif isinstance(default, int):
                if isinstance(value, bool) or int(value) != value:
                    raise TypeError
                value = int(value)
            elif isinstance(default, list):
                value = [type(default[0])(v) for v in value] if default else list(value)
            elif isinstance(default, str):
                value = str(value)
        except (TypeError, ValueError) as exc:
            raise ParameterError(f'{where}: {name}: {value!r} has the wrong type') from exc
        kwargs[name] = value
    params = cls(**kwargs)
    try:
        validate(params)
    except ParameterError as exc:
        raise ParameterError(f'{where}: {exc}') from exc
    return params


@dataclass
class RobotParams:
    """Geometry, limits and joint names of the passive-wheeled snake (SI units).

    The model convention is in :mod:`snake_shape_ros.core.geometry`.
    """

    n_joints: int = _field(8, 'n, the number of yaw joints (n + 1 links)', 2, 32)
    half_link_length_m: float = _field(0.091, 'l [m]: every link is 2 l long', 0.01, 1.0)
    link_mass_kg: float = _field(0.45, 'mass of each link, centre of mass at its centre [kg]', 0.01, 50.0)
    link_mass_axle_fraction: float = _field(
        0.5, 'share of the mass of links 2..n+1 at the axle, the rest spread along the link [-]', 0.0, 1.0
    )
    wheel_radius_m: float = _field(0.035, 'passive wheel radius [m]', 0.005, 0.5)
    track_m: float = _field(0.10, 'distance between the wheels of a pair [m]', 0.01, 1.0)
    phi_limit_rad: float = _field(math.pi / 2, 'yaw joint limit phi_limit [rad]', 0.1, math.pi)
    self_collision_distance_m: float = _field(
        0.18, 'link centres (|i - j| >= 3) closer than this count as self-collision [m]', 0.0, 2.0
    )
    yaw_joint_names: list = _field([], 'yaw joint names, head to tail')
    pitch_joint_names: list = _field([], 'pitch joint names; pitch joint i is at the axle of wheel pair i')
    lift_mechanism: str = _field(
        'pitch_at_axle',
        'how pitch joints lift wheels: pitch_at_axle (the paper: a posture of every pitch joint per '
        'mode, core/posture.py) or carrier_arm (pitch joint i swings pair i alone by pitch_lifted_rad)',
        choices=('pitch_at_axle', 'carrier_arm'),
    )
    pitch_grounded_rad: float = _field(0.0, 'carrier_arm: pitch angle with the wheels down [rad]', -1.0, 1.0)
    pitch_lifted_rad: float = _field(0.35, 'carrier_arm: pitch angle that lifts the wheels [rad]', -1.0, 1.0)
    pitch_limit_rad: float = _field(0.6, 'pitch joint limit [rad]', 0.0, 1.6)
    lift_clearance_m: float = _field(
        0.01, 'pitch_at_axle: lowest wheel bottom of a lifted pair above the floor [m]', 0.001, 0.2
    )
    body_ground_clearance_m: float = _field(
        0.015, 'underside of the link bodies above the floor with every wheel down [m]', 0.0, 0.5
    )
    pitch_torque_fraction: float = _field(
        0.6, 'posture screen: largest static pitch torque as a share of servo_stall_torque_nm [-]', 0.05, 1.0
    )
    pitch_servo_stiffness_nm_per_rad: float = _field(
        36.8, 'position-loop stiffness of a pitch servo [N m/rad]', 0.1, 1e5
    )
    pitch_load_compensation: bool = _field(
        True,
        "pitch_at_axle: add each servo's static deflection (torque / stiffness) to its posture command, "
        'so that the loaded body takes the posture; false: the command is the posture and the body sags',
    )
    wheel_contact_stiffness_n_per_m: float = _field(
        2e4, 'wheel-floor contact stiffness of the load model [N/m]', 10.0, 1e8
    )
    load_sharing: str = _field(
        'rigid',
        'pitch_at_axle with load compensation: how the commands share the weight among more than three '
        'wheels: rigid (as a body rigid in pitch), least_torque (the least squared pitch torques that '
        'keep min_pair_load_n on every grounded pair, the rigid sharing where that fails)',
        choices=('rigid', 'least_torque'),
    )
    min_pair_load_n: float = _field(
        2.0,
        'least floor force on a grounded pair that holds the body: a feasible posture has three such '
        "pairs at least, least_torque keeps it on every grounded pair, the controller's hold_min "
        'counts only those pairs [N]',
        0.0,
        100.0,
    )
    wheel_contact_tolerance_m: float = _field(
        0.001, 'a grounded pair this close to the floor under load counts as down [m]', 0.0, 0.01
    )
    servo_stall_torque_nm: float = _field(8.0, 'servo stall torque [N m]', 0.1, 100.0)
    servo_max_speed_rad_s: float = _field(4.71, 'servo no-load speed [rad/s]', 0.1, 50.0)
    pitch_profile_velocity_rad_s: float = _field(
        2.0, 'pitch servo Profile Velocity, top speed of a lift; 0 = full speed [rad/s]', 0.0, 50.0
    )
    pitch_profile_acceleration_rad_s2: float = _field(
        20.0, 'pitch servo Profile Acceleration of a lift; 0 = a step [rad/s^2]', 0.0, 12000.0
    )

    def check(self) -> None:
        """Cross-field checks: one name per joint, no duplicates, lift within limits."""
        for key in ('yaw_joint_names', 'pitch_joint_names'):
            names = getattr(self, key)
            if len(names) != self.n_joints:
                raise ParameterError(f'{key}: {len(names)} names for {self.n_joints} joints')
        every = list(self.yaw_joint_names) + list(self.pitch_joint_names)
        if len(set(every)) != len(every):
            raise ParameterError('joint names must be unique')
        for key in ('pitch_grounded_rad', 'pitch_lifted_rad'):
            if abs(getattr(self, key)) > self.pitch_limit_rad:
                raise ParameterError(f'{key} is beyond pitch_limit_rad')

    def lift_time_s(self) -> float:
        """Duration [s] of one lift or lowering under the pitch servos' trapezoidal profile.

        A move of ``d = |pitch_lifted_rad - pitch_grounded_rad|`` at Profile Velocity ``v`` and
        Profile Acceleration ``a`` takes ``d / v + v / a`` when ``d >= v^2 / a`` (trapezoid),
        else ``2 sqrt(d / a)`` (triangle); a zero ``v`` means the servo's top speed
        ``servo_max_speed_rad_s``, a zero ``a`` an instant start.
        """
        return self.move_time_s(abs(self.pitch_lifted_rad - self.pitch_grounded_rad))

    def move_time_s(self, d: float) -> float:
        """Duration [s] of a pitch move of ``d`` [rad] under the servos' profile (see :meth:`lift_time_s`)."""
        d = abs(float(d))
        v = self.pitch_profile_velocity_rad_s or self.servo_max_speed_rad_s
        v = min(v, self.servo_max_speed_rad_s)
        a = self.pitch_profile_acceleration_rad_s2
        if a <= 0.0:
            return d / v
        if d >= v * v / a:
            return d / v + v / a
        return 2.0 * math.sqrt(d / a)

    def pitch_commands(self, lifted) -> list[float]:
        """Pitch-joint angles [rad] that realise a lift pattern (sequence of n bools)."""
        return [self.pitch_lifted_rad if up else self.pitch_grounded_rad for up in lifted]

    def lifted_from_pitch(self, pitch) -> np.ndarray:
        """Return the lift pattern (n bools) of pitch angles [rad]: past halfway to lifted is lifted."""
        threshold = 0.5 * (self.pitch_grounded_rad + self.pitch_lifted_rad)
        sign = np.sign(self.pitch_lifted_rad - self.pitch_grounded_rad) or 1.0
        return sign * (np.asarray(pitch, dtype=float) - threshold) > 0.0


# What the controller does at a switching time when no candidate mode meets (22)-(23).
INFEASIBLE_POLICIES = ('least_violating', 'hold')


@dataclass
class ShapeControlParams:
    """Gains and settings of the shape controller, one paper profile (Table I or Section VI)."""

    sampling_time_s: float = _field(0.02, 'sampling time of the control input [s]', 1e-3, 1.0)
    switching_period_s: float = _field(3.0, 'Delta T, mode switching period [s]', 0.1, 60.0)
    c_phi_rad: float = _field(math.pi / 4, 'c_phi, activation angle of V_L (19) [rad]', 0.0, math.pi)
    d0_m: float = _field(0.27, 'd_0, activation distance of V_c (19) [m]', 0.0, 5.0)
    a_l: float = _field(2.1, 'a_L, weight of the joint-limit cost V_L', 0.0, 1e6)
    a_c: float = _field(670.0, 'a_c, weight of the self-collision cost V_c', 0.0, 1e6)
    a_s: float = _field(2e-3, 'a_s, weight of the singularity cost V_s', 0.0, 1e6)
    a_g: float = _field(
        0.0,
        "a_g, weight of the target attraction V_g = sum_(i > n') (phi_i - phi_i^d)^2 / 2 of the rear "
        'joints, added to V (19); > 0 also keeps relief phases off a rear joint on its target side; '
        '0 = off (not in the paper) [1/rad^2]',
        0.0,
        1e6,
    )
    a_scp: float = _field(1e-4, 'a_scp, weight of the deadlock term V_scp (24)', 0.0, 1e6)
    k0_rad: float = _field(math.pi / 4, 'k_0, margin below which tracking fades (28) [rad]', 1e-3, math.pi)
    k_eta: float = _field(2.0, "k'_eta, null-space gain of (16)", 0.0, 1e3)
    null_space_rate_limit_rad_s: float = _field(
        1.0, 'bound of |u_ker| at the peak of k_eta (16), 0 = none (not in the paper) [rad/s]', 0.0, 10.0
    )
    collision_brake_m: float = _field(
        0.0,
        'self-collision brake: the distance d_s that the pairs the phase moves keep, '
        'd_dot >= -rate (d - d_s) on the tracking input; 0 = off (not in the paper) [m]',
        0.0,
        2.0,
    )
    collision_brake_rate: float = _field(
        10.0, 'self-collision brake: approach rate gain, d_dot >= -rate (d - d_s) [1/s]', 0.01, 100.0
    )
    input_step_limit_rad_s2: float = _field(
        0.0,
        'bound of the change of u per sample over the sampling time, by one common scale of u '
        '(keeps (1)); 0 = none (not in the paper) [rad/s^2]',
        0.0,
        1e3,
    )
    limit_guard_rad_s2: float = _field(
        0.0,
        'joint limit guard: the deceleration b with which a common scale of u keeps every joint moving '
        'towards its limit short of it; below input_step_limit_rad_s2 when that is on; 0 = off '
        '(not in the paper) [rad/s^2]',
        0.0,
        1e3,
    )
    head_feedback_ignores_k_t: bool = _field(
        False,
        "the head's feedback in (10) keeps its gains where k_t (28) weakens tracking near a rear "
        "joint's limit (k_t scales the SCP's only); needs limit_guard_rad_s2, which bounds the "
        'joints instead (not in the paper)',
    )
    k_gains: list = _field([1.0, 1.0, 0.5, 2.0], "K'_sigma diagonal (x0, y0, theta0, SCP) [1/s]", 0.0, 100.0)
    u_limit_rad_s: float = _field(math.pi / 4, 'u_limit, joint rate limit (30) [rad/s]', 0.01, 10.0)
    eps_p_rad: float = _field(0.005, 'epsilon_p, SCP convergence threshold (18) [rad]', 1e-5, 0.5)
    cam_min_duration_s: float = _field(3.0, 'shortest cam curve for the next SCP reference [s]', 0.0, 60.0)
    cam_peak_rate_rad_s: float = _field(0.2, 'peak rate of the SCP reference cam curve [rad/s]', 0.01, 10.0)
    cam_waits_for_input_limit: bool = _field(
        False, 'the cam advances at k_t k_u: it slows while (30) scales the input down (not in the paper)'
    )
    scp_feedforward: bool = _field(
        False,
        "the cam's rate enters (10) as the SCP's desired velocity, scaled by k_t (28) with the "
        'feedback (not in the paper: (17) sets the desired velocity to zero, k_t scales the gain only)',
    )
    cam_waits_for_k_t: bool = _field(
        False,
        'the cam advances at k_t / T: the reference waits while (28) weakens tracking near a joint '
        'limit (not in the paper, whose cam runs on time)',
    )
    collision_cost_head: bool = _field(
        False,
        'V_c (19) also sums the pairs of the head centre p_0 (j = 0), which can touch the tail too '
        '(not in the paper: j = 1 .. i - 3)',
    )
    shift_on_cam_tail: bool = _field(
        False, "phase shift once (18) holds and the cam's rate is below K'_scp epsilon_p (not in the paper)"
    )
    shift_on_convergence: bool = _field(
        False,
        'shift the phase (or end the goal) at the first sample at which (18) holds, not at the next '
        'switching time; the switching clock restarts there (not in the paper)',
    )
    prediction_step_s: float = _field(0.1, 'Euler step of the mode-selection prediction [s]', 1e-3, 5.0)
    stability_margin_m: float = _field(0.005, 'COG distance inside the support polygon (22) [m]', 0.0, 0.5)
    min_grounded_wheels: int = _field(3, 'fewest grounded wheels of a candidate mode', 3, 32)
    max_lifted_run: int = _field(
        0,
        'longest run of adjacent lifted wheel pairs of a candidate mode, the span the pitch '
        'servos hold up between two grounded pairs; 0: no limit (not in the paper)',
        0,
        32,
    )
    transition_support: bool = _field(
        False,
        '(22) holds at t_k also on the wheels grounded in both the present and the candidate mode, '
        'the support while the lifts move (not in the paper)',
    )
    posture_horizon: bool = _field(
        False,
        'the mode selection prefers the cheapest mode whose posture stays feasible at every '
        'predicted state of Delta T, not only at t_k (not in the paper)',
    )
    slide_limit_m: float = _field(
        0.0,
        'the mode selection prefers, of the cheapest modes with a posture, one whose posture slides '
        'the head (core/slide.py) by at most this; 0: no limit (not in the paper) [m]',
        0.0,
        0.5,
    )
    slide_limit_rad: float = _field(
        0.0,
        'as slide_limit_m, for the turn of the head that the posture makes; 0: no limit (not in the '
        'paper) [rad]',
        0.0,
        1.0,
    )
    hold_min: float = _field(
        0.0,
        'the mode selection prefers, of the cheapest modes with a posture, one whose grounded pairs '
        'with min_pair_load_n (robot) on them hold the body by themselves: SnakeModel.hold_sigma of '
        'them at least this; 0: off (not in the paper) [-]',
        0.0,
        1.0,
    )
    posture_reselection: bool = _field(
        False,
        'a mode whose posture turns infeasible within its period (at the measured angles, or one '
        'sample and actuation_delay_s ahead) is selected again at once (not in the paper)',
    )
    slide_compensation: bool = _field(
        False,
        "the head feedback's reference moves with the head slide of the mode's posture (core/slide.py), "
        'which the posture makes and undoes without a joint turning (not in the paper)',
    )
    transition_constraints: bool = _field(
        False,
        "while a switch's pitch joints move (their profile's time plus actuation_delay_s), u keeps the "
        'no-slip constraints of every wheel down in either mode (not in the paper)',
    )
    mode_table: str = _field(
        'all', 'candidate modes: all, or the paper Table II', choices=('all', 'paper_table_ii')
    )
    selection: str = _field(
        'fast',
        'mode selection: exhaustive (every candidate over the horizon, the reference) or fast '
        '(screening, ranking prediction, full prediction of the best)',
        choices=('exhaustive', 'fast'),
    )
    selection_keep: int = _field(
        16, 'fast selection: candidates predicted over the full horizon per round', 1, 4096
    )
    selection_budget: int = _field(
        6000,
        'fast selection: ranking prediction budget, candidates x Euler steps; a table with '
        'candidates x max(horizon steps, 5) within it is selected exhaustively',
        100,
        10**7,
    )
    selection_mean_gain: bool = _field(
        True,
        "fast selection: the ranking prediction takes each Euler step's mean k_eta (16); false: its "
        "value at the step's start, as the full prediction does",
    )
    selection_lead_samples: int = _field(
        1,
        'with a selection worker (the controller node), each selection starts this many samples '
        'before its switching time, from the state predicted that far ahead, so that it may take as '
        'long; below switching_period_s / sampling_time_s [samples]',
        1,
        100,
    )
    infeasible_policy: str = _field(
        'least_violating',
        'no candidate meets (22)-(23): apply the least-violating mode, or hold (u ramped to 0 '
        'within the input step bound, then every wheel down)',
        choices=INFEASIBLE_POLICIES,
    )
    head_deadband_m: float = _field(
        0.0, 'dead zone of the head position feedback: smaller errors are left alone [m]', 0.0, 0.1
    )
    head_deadband_rad: float = _field(0.0, 'dead zone of the head yaw feedback [rad]', 0.0, 0.5)
    shape_guard_rad: float = _field(
        0.0,
        'shape guard: once a joint an earlier phase finished is this far off its target, the head '
        'feedback takes the guard dead zones for the rest of the goal; 0 = off (not in the paper) [rad]',
        0.0,
        1.0,
    )
    shape_guard_deadband_m: float = _field(
        0.0, 'shape guard: dead zone of the head position feedback once the guard is on [m]', 0.0, 0.1
    )
    shape_guard_deadband_rad: float = _field(
        0.0, 'shape guard: dead zone of the head yaw feedback once the guard is on [rad]', 0.0, 0.5
    )
    final_tolerance_rad: float = _field(
        0.01,
        'refinement: after the last phase, joints further than this from target get another sweep [rad]',
        1e-6,
        1.0,
    )
    max_sweeps: int = _field(1, 'refinement: head-to-tail sweeps at most (1 = none)', 1, 20)
    accept_head_position_m: float = _field(
        0.01,
        'acceptance: largest head position error at any time for a goal to count as accepted [m]',
        1e-6,
        1.0,
    )
    accept_head_yaw_rad: float = _field(
        0.02,
        'acceptance: largest head yaw error at any time for a goal to count as accepted [rad]',
        1e-6,
        1.0,
    )
    accept_final_rad: float = _field(
        0.02,
        'acceptance: largest final joint error for a goal to count as accepted; above '
        'final_tolerance_rad, the refinement target [rad]',
        1e-6,
        1.0,
    )
    goal_preview: bool = _field(
        False,
        'before moving, run the goal on the kinematic simulator; when it would not end SUCCESS, '
        'try the target attractions of preview_fallback_a_g in turn, and refuse the goal when '
        'none succeeds (not in the paper)',
    )
    preview_fallback_a_g: list = _field(
        [3.0],
        'goal preview: the a_g [1/rad^2] to try, in order, after the profile a_g fails',
        0.0,
        1e6,
    )
    hold_compensation: bool = _field(
        True, 'evaluate u at the middle of the hold interval, predicted from the last input'
    )
    actuation_delay_s: float = _field(
        0.0,
        'hold compensation: the delay from a measured state to the motion its input makes (joint-state '
        'and command latency, velocity-loop time constant), added to the half sample [s]',
        0.0,
        1.0,
    )
    relief_margin_rad: float = _field(
        0.15, 'deadlock recovery: a rear joint this close to its limit may block the SCP [rad]', 0.0, 1.0
    )
    relief_min_progress_rad: float = _field(
        0.05, 'deadlock recovery: less SCP motion than this in a period is a stall [rad]', 0.0, 1.0
    )
    relief_swing_rad: float = _field(
        1.5707963267948966,
        'deadlock recovery: how far a relief phase swings the blocking joint [rad]',
        0.0,
        3.2,
    )
    max_reliefs_per_phase: int = _field(
        20, 'deadlock recovery: relief phases at most per phase, then the deadlock timer decides', 0, 1000
    )
    deadlock_timeout_s: float = _field(60.0, 'no phase progress this long is a deadlock [s]', 1.0, 1e5)
    defer_timeout_s: float = _field(
        0.0,
        'phase deferral: a main phase whose SCP made no progress this long is left for a later '
        'sweep, its joint held where it stands; 0 = off, and at or above deadlock_timeout_s the '
        'deadlock watch ends the goal first (not in the paper) [s]',
        0.0,
        1e5,
    )
    max_deferrals: int = _field(
        0, 'phase deferral: deferred phases at most per goal; each allows one sweep beyond max_sweeps', 0, 100
    )
    time_limit_s: float = _field(600.0, 'time limit of a shape change in the simulator [s]', 1.0, 1e6)
    head_pose: list = _field(
        [0.0, 0.0, math.pi], 'w_d of Table I: simulated head pose [m, m, rad]', -1e3, 1e3
    )

    def check(self) -> None:
        """Cross-field checks of the profile."""
        if len(self.k_gains) != 4:
            raise ParameterError("k_gains: K'_sigma needs 4 diagonal entries (x0, y0, theta0, SCP)")
        if len(self.head_pose) != 3:
            raise ParameterError('head_pose needs 3 values (x0, y0, theta0)')
        if self.sampling_time_s > self.switching_period_s:
            raise ParameterError('sampling_time_s must not exceed switching_period_s')
        steps = self.switching_period_s / self.sampling_time_s
        if abs(steps - round(steps)) > 1e-6:
            raise ParameterError('switching_period_s must be a whole number of sampling periods')
        if 0.0 < self.input_step_limit_rad_s2 <= self.limit_guard_rad_s2:
            raise ParameterError(
                f'limit_guard_rad_s2 ({self.limit_guard_rad_s2:g}) must be below input_step_limit_rad_s2 '
                f'({self.input_step_limit_rad_s2:g}): its braking must fit in the step bound'
            )
        if self.selection_lead_samples >= round(steps):
            raise ParameterError(
                f'selection_lead_samples ({self.selection_lead_samples}) must be below the '
                f'{round(steps)} samples of a switching period: a selection ahead would start '
                'before the switching time it follows'
            )
        if self.head_feedback_ignores_k_t and self.limit_guard_rad_s2 <= 0.0:
            raise ParameterError(
                'head_feedback_ignores_k_t needs limit_guard_rad_s2 > 0: without k_t (28) only the '
                'guard keeps the head feedback from driving a joint past its limit'
            )
        # A tolerance at its own pass line would meet the line by construction.
        if not self.final_tolerance_rad < self.accept_final_rad:
            raise ParameterError(
                f'final_tolerance_rad ({self.final_tolerance_rad:g}) must be below the acceptance '
                f'line accept_final_rad ({self.accept_final_rad:g})'
            )


PROFILES = ('simulation', 'experiment', 'paper')


def _read_yaml(path: Path) -> dict:
    try:
        with open(path, encoding='utf-8') as stream:
            data = yaml.safe_load(stream)
    except OSError as exc:
        raise ParameterError(f'cannot read {path}: {exc.strerror}') from exc
    except yaml.YAMLError as exc:
        raise ParameterError(f'{path} is not valid YAML: {exc}') from exc
    if not isinstance(data, dict):
        raise ParameterError(f'{path} holds no mapping')
    return data


def load_robot(path: str | Path | None = None) -> RobotParams:
    """Load :class:`RobotParams` from ``robot.yaml`` (default: the package's own)."""
    path = Path(path) if path else config_dir() / 'robot.yaml'
    data = _read_yaml(path)
    if 'robot' not in data:
        raise ParameterError(f'{path}: no "robot" section')
    return from_mapping(RobotParams, data['robot'], str(path))


def _numbered(names: list, count: int) -> list:
    """``count`` names on the pattern of ``names`` (``yaw_joint_1`` -> ``yaw_joint_1 .. _count``)."""
    stem = str(names[0]).rstrip('0123456789') if names else 'joint_'
    return [f'{stem}{i}' for i in range(1, count + 1)]


def robot_with_joints(robot: RobotParams, n_joints: int) -> RobotParams:
    """Return the same robot with ``n_joints`` yaw joints: links as in ``robot``, names renumbered.

    A longer or shorter snake of the same modules, so that robot files for other n are derived
    from ``config/robot.yaml`` rather than copied (see ``snake_shape_ros.tools.robot_variant``).
    """
    variant = dataclasses.replace(
        robot,
        n_joints=int(n_joints),
        yaw_joint_names=_numbered(robot.yaw_joint_names, n_joints),
        pitch_joint_names=_numbered(robot.pitch_joint_names, n_joints),
    )
    validate(variant)
    return variant


def controller_parameters(path: str | Path | None = None) -> dict:
    """Return the ``controller.ros__parameters`` mapping of ``controller.yaml``."""
    path = Path(path) if path else config_dir() / 'controller.yaml'
    data = _read_yaml(path)
    try:
        return data['controller']['ros__parameters']
    except (KeyError, TypeError) as exc:
        raise ParameterError(f'{path}: no controller.ros__parameters section') from exc


def load_profile(name: str = 'simulation', path: str | Path | None = None) -> ShapeControlParams:
    """Load one gain profile (``simulation``, ``experiment`` or ``paper``) of ``controller.yaml``."""
    if name not in PROFILES:
        raise ParameterError(f'unknown profile {name!r}: use one of {", ".join(PROFILES)}')
    section = controller_parameters(path)
    if name not in section:
        raise ParameterError(f'controller.yaml has no profile {name!r}')
    return from_mapping(ShapeControlParams, section[name], f'profile {name}')


def with_overrides(params, assignments, where: str = '--set'):
    """Return a copy of a parameter dataclass with ``NAME=VALUE`` assignments (YAML values), validated.

    Parameters
    ----------
    params : dataclass
        For example a :class:`ShapeControlParams` from :func:`load_profile`.
    assignments : iterable of str
        ``NAME=VALUE``, the value read as YAML (``true``, ``0.0``, ``[1, 2]``).
    where : str
        Names the source in error messages.

    Raises
    ------
    ParameterError
        For a malformed assignment, an unknown name, a wrong type or a value out of range.
    """
    values = {f.name: getattr(params, f.name) for f in dataclasses.fields(params)}
    for text in assignments:
        name, sep, raw = str(text).partition('=')
        if not sep or not name.strip():
            raise ParameterError(f'{where}: {text!r} is not NAME=VALUE')
        try:
            values[name.strip()] = yaml.safe_load(raw)
        except yaml.YAMLError as exc:
            raise ParameterError(f'{where}: {text!r}: {exc}') from exc
    return from_mapping(type(params), values, where)


def load_mode_table(n_joints: int, path: str | Path | None = None) -> dict[int, list[tuple[bool, ...]]]:
    """Load the paper's Table II: phase -> list of lift patterns (True = lifted)."""
    path = Path(path) if path else config_dir() / 'mode_table_ii.yaml'
    data = _read_yaml(path).get('mode_table', {})
    table = {}
    for phase, rows in data.items():
        patterns = []
        for row in rows:
            if len(row) != n_joints or set(row) - {'L', 'G'}:
                raise ParameterError(f'{path}: phase {phase}: bad row {row!r} for n = {n_joints}')
            patterns.append(tuple(c == 'L' for c in row))
        table[int(phase)] = patterns
    if sorted(table) != list(range(1, n_joints + 1)):
        raise ParameterError(f'{path}: the table must list phases 1..{n_joints}')
    return table
