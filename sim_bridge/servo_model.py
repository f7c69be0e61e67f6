"""Models of the servo bus between the robot interface and the physics, each testable alone.

- :class:`DelayLine`: a value that takes effect ``latency_s`` after it was sent (bus latency);
- :func:`torque_limit`: the MX-106's torque-speed line (stall torque at rest, zero at the
  no-load speed);
- :class:`YawServoModel`: a velocity-mode servo as the Dynamixel driver drives it: the command
  rounded to the Goal Velocity unit (nearest, or with the remainder carried), delayed by the
  command latency, followed by a first-order velocity loop, with the torque-speed limit;
- :class:`TrapezoidProfile`: the servo's position profile (Profile Velocity and Acceleration);
- :class:`PitchServoModel`: a position-mode servo behind the same latency and torque limit,
  following that profile;
- :class:`JointStateChannel`: ``joint_states`` as the driver delivers them: sampled at its rate,
  read as encoder counts (position unit, velocity unit), published ``latency_s`` later.

With every figure 0 (the ``ideal`` profile) each model passes its input through unchanged and at
once.  No ROS and no pybullet here; :class:`sim_bridge.plant.PybulletPlant` composes them.
"""

from __future__ import annotations

import collections
import math

import numpy as np

from sim_bridge.mocap import RateGrid
from sim_bridge.realism import RealismSettings
from snake_shape_ros.dynamixel.quantization import RateQuantizer
from snake_shape_ros.robot_interface import JointStateSI

# Times within this of each other count as equal [s]: physics steps are 1/240 s.
_TIME_EPS_S = 1e-9


class DelayLine:
    """A value that takes effect ``latency_s`` after :meth:`send`.

    Parameters
    ----------
    initial : numpy.ndarray
        The value in effect before anything was sent.
    latency_s : float
        Delay from :meth:`send` to taking effect [s].
    """

    def __init__(self, initial, latency_s: float = 0.0):
        if not latency_s >= 0.0:
            raise ValueError('latency must not be negative')
        self.latency_s = float(latency_s)
        self.value = np.array(initial, dtype=float)
        self._queue: collections.deque[tuple[float, np.ndarray]] = collections.deque()

    def send(self, value, now_s: float) -> None:
        """Send ``value`` at time ``now_s`` [s]."""
        self._queue.append((now_s + self.latency_s, np.array(value, dtype=float)))
        if self.latency_s == 0.0:
            self.current(now_s)

    def current(self, now_s: float) -> np.ndarray:
        """Return the value in effect at ``now_s`` [s] (the newest one whose delay is over)."""
        while self._queue and self._queue[0][0] <= now_s + _TIME_EPS_S:
            self.value = self._queue.popleft()[1]
        return self.value

    def pending(self) -> bool:
        """Tell whether a sent value has not taken effect yet."""
        return bool(self._queue)


def torque_limit(stall_nm: float, no_load_rad_s: float, speed_rad_s) -> np.ndarray:
    """Torque [N m] a DC servo can give at ``speed_rad_s``: ``stall (1 - |speed| / no_load)``, >= 0."""
    speed = np.abs(np.asarray(speed_rad_s, dtype=float))
    return stall_nm * np.clip(1.0 - speed / no_load_rad_s, 0.0, 1.0)


class YawServoModel:
    """The yaw servos in velocity mode, as the plant's motors see them.

    Parameters
    ----------
    n : int
        Number of yaw joints.
    settings : RealismSettings
        Velocity unit and rounding, latency, velocity-loop time constant, torque-speed limit.
    stall_nm, no_load_rad_s : float
        Servo stall torque [N m] and no-load speed [rad/s] (robot.yaml).
    """

    def __init__(self, n: int, settings: RealismSettings, stall_nm: float, no_load_rad_s: float):
        self.settings = settings
        self.stall_nm = stall_nm
        self.no_load_rad_s = no_load_rad_s
        self.quantizer = RateQuantizer(settings.velocity_unit_rad_s, n, settings.velocity_rounding == 'carry')
        self.goal = DelayLine(np.zeros(n), settings.command_latency_s)
        self.rate = np.zeros(n)
        self._asked = np.zeros(n)
        self._rewrite = RateGrid(settings.velocity_rewrite_hz) if settings.velocity_rewrite_hz > 0.0 else None

    def command(self, rates, now_s: float) -> np.ndarray:
        """Send commanded rates [rad/s] at ``now_s``; returns the goal velocities the servos get."""
        self._asked = np.array(rates, dtype=float)
        goal = self.quantizer.quantize(self._asked)
        self.goal.send(goal, now_s)
        return goal

    def step(self, now_s: float, dt: float, speed_rad_s) -> tuple[np.ndarray, np.ndarray]:
        """Advance the velocity loop by ``dt`` [s] at ``now_s``.

        Parameters
        ----------
        speed_rad_s : numpy.ndarray
            Measured joint rates [rad/s] (for the torque-speed limit).

        Returns
        -------
        rate : numpy.ndarray
            The loop's reference rate [rad/s] over the step.
        torque : numpy.ndarray
            The torque available [N m].
        """
        if self._rewrite is not None and self._rewrite.due(round(now_s * 1e9)):
            # The driver's loop re-sends the held rate: with the carry, the goal alternates
            # between the two units around it within a few cycles, not a few commands.
            self.goal.send(self.quantizer.quantize(self._asked), now_s)
        goal = self.goal.current(now_s)
        tau = self.settings.velocity_time_constant_s
        if tau > 0.0:
            self.rate = self.rate + (goal - self.rate) * (1.0 - math.exp(-dt / tau))
        else:
            self.rate = goal.copy()
        return self.rate, self._torque(speed_rad_s)

    def _torque(self, speed_rad_s) -> np.ndarray:
        if self.settings.torque_speed_limit:
            return torque_limit(self.stall_nm, self.no_load_rad_s, speed_rad_s)
        return np.full(self.rate.shape, self.stall_nm)


class TrapezoidProfile:
    """The Dynamixel's position profile: a trapezoid of velocity to each goal, re-planned on a new goal.

    From the present reference ``(p0, v0)`` at time ``t0`` to the goal ``g``, in the direction
    ``s = sign(g - p_stop)`` of the goal seen from the stopping point ``p_stop = p0 + v0 |v0| / (2 a)``,
    with ``u0 = s v0`` and ``D = s (g - p0)``:

    - ramp at ``a`` from ``u0`` to the peak ``u_p = min(v, sqrt(a D + u0^2 / 2))``, time
      ``|u_p - u0| / a``, distance ``(u_p^2 - u0^2) / (2 a)`` (signed);
    - cruise at ``u_p`` over ``D - (u_p^2 - u0^2) / (2 a) - u_p^2 / (2 a)``;
    - ramp at ``-a`` to rest at ``g``, time ``u_p / a``.

    From rest a move of ``d >= v^2 / a`` takes ``d / v + v / a`` (MX-106 e-manual, Profile
    Velocity addr 112 and Profile Acceleration addr 108: the trapezoidal profile), a shorter one
    ``2 sqrt(d / a)``; :meth:`snake_shape_ros.params.RobotParams.lift_time_s` gives the same.
    ``a = 0`` starts and stops at once (a rectangle).

    Parameters
    ----------
    velocity_rad_s : float
        Profile Velocity ``v`` [rad/s], > 0.
    acceleration_rad_s2 : float
        Profile Acceleration ``a`` [rad/s^2]; 0 = an instant start and stop.
    position_rad : float
        The reference at rest at the start [rad].
    """

    def __init__(self, velocity_rad_s: float, acceleration_rad_s2: float, position_rad: float = 0.0):
        if not velocity_rad_s > 0.0 or not acceleration_rad_s2 >= 0.0:
            raise ValueError('the profile needs a velocity > 0 and an acceleration >= 0')
        self.v = float(velocity_rad_s)
        self.a = float(acceleration_rad_s2)
        self.goal = float(position_rad)
        # Segments (start time [s], start position [rad], start velocity [rad/s], acceleration
        # [rad/s^2]); the last one ends at rest at the goal, at self.end_s.
        self._segments = [(0.0, self.goal, 0.0, 0.0)]
        self.end_s = 0.0

    def sample(self, t_s: float) -> tuple[float, float]:
        """Return the reference position [rad] and velocity [rad/s] at ``t_s`` [s] (the last plan on)."""
        if t_s >= self.end_s:
            return self.goal, 0.0
        start, p, v, acc = self._segments[0]
        for segment in self._segments:
            if segment[0] > t_s:
                break
            start, p, v, acc = segment
        dt = max(0.0, t_s - start)
        return p + v * dt + 0.5 * acc * dt * dt, v + acc * dt

    def plan(self, goal_rad: float, t_s: float) -> None:
        """Head for ``goal_rad`` from the reference at ``t_s`` [s] (a new Goal Position)."""
        p0, v0 = self.sample(t_s)
        self.goal = float(goal_rad)
        a, vmax = self.a, self.v
        if a == 0.0:
            d = self.goal - p0
            duration = abs(d) / vmax
            self._segments = [(t_s, p0, math.copysign(vmax, d) if d else 0.0, 0.0)]
            self.end_s = t_s + duration
            return
        p_stop = p0 + v0 * abs(v0) / (2.0 * a)
        s = math.copysign(1.0, self.goal - p_stop if self.goal != p_stop else v0)
        u0, dist = s * v0, s * (self.goal - p0)
        peak = min(vmax, math.sqrt(max(0.0, a * dist + 0.5 * u0 * u0)))
        # The stopping point lies behind the goal (the choice of s), so D >= u0 |u0| / (2 a) and
        # the peak is never below u0 (|v0| <= v: every reference keeps within the profile).
        peak = max(peak, u0)
        if peak <= 0.0:  # at rest on the goal
            self._segments, self.end_s = [(t_s, self.goal, 0.0, 0.0)], t_s
            return
        ramp = (peak - u0) / a
        cruise = max(0.0, (dist - (peak * peak - u0 * u0) / (2.0 * a) - peak * peak / (2.0 * a)) / peak)
        stop = peak / a
        t1, t2 = t_s + ramp, t_s + ramp + cruise
        p1 = p0 + s * (u0 * ramp + 0.5 * a * ramp * ramp)
        p2 = p1 + s * peak * cruise
        self._segments = [(t_s, p0, v0, s * a), (t1, p1, s * peak, 0.0), (t2, p2, s * peak, -s * a)]
        self.end_s = t2 + stop


class PitchServoModel:
    """The pitch servos in position mode: goal behind the bus latency, trapezoidal profile, torque limit.

    The goal in effect (after ``command_latency_s``) starts a new :class:`TrapezoidProfile` from
    the present reference, as the servo re-plans on a new Goal Position; the position loop
    tracks the profile's reference.

    Parameters
    ----------
    initial : numpy.ndarray
        Goal positions at the start [rad], shape (n,).
    settings : RealismSettings
        Latency, torque-speed limit, ``pitch_profile_time_scale``.
    stall_nm, no_load_rad_s : float
        Servo stall torque [N m] and no-load speed [rad/s] (robot.yaml).
    profile_velocity_rad_s, profile_acceleration_rad_s2 : float
        The driver's Profile Velocity and Acceleration (robot.yaml; 0 velocity = the no-load
        speed, 0 acceleration = a step); ``pitch_profile_time_scale`` s divides them by s and
        s^2, so that every move takes s times as long.
    """

    def __init__(
        self,
        initial,
        settings: RealismSettings,
        stall_nm: float,
        no_load_rad_s: float,
        profile_velocity_rad_s: float = 0.0,
        profile_acceleration_rad_s2: float = 0.0,
    ):
        self.settings = settings
        self.stall_nm = stall_nm
        self.no_load_rad_s = no_load_rad_s
        self.goal = DelayLine(initial, settings.command_latency_s)
        scale = settings.pitch_profile_time_scale
        velocity = min(profile_velocity_rad_s or no_load_rad_s, no_load_rad_s) / scale
        acceleration = profile_acceleration_rad_s2 / scale**2
        self.profiles = [TrapezoidProfile(velocity, acceleration, g) for g in self.goal.value]
        self._planned = np.array(self.goal.value, dtype=float)

    def command(self, positions, now_s: float) -> None:
        """Send goal positions [rad] at ``now_s``."""
        self.goal.send(positions, now_s)

    def reference(self, now_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Return the profile's reference positions [rad] and velocities [rad/s] at ``now_s``."""
        goal = self.goal.current(now_s)
        for k in np.flatnonzero(goal != self._planned):
            self.profiles[k].plan(goal[k], now_s)
        self._planned = goal.copy()
        samples = [profile.sample(now_s) for profile in self.profiles]
        return np.array([p for p, _ in samples]), np.array([v for _, v in samples])

    def moving(self, now_s: float) -> bool:
        """Tell whether a goal is pending or a profile has not reached its goal at ``now_s``."""
        return self.goal.pending() or any(now_s < profile.end_s for profile in self.profiles)

    def torque(self, speed_rad_s) -> np.ndarray:
        """Torque available [N m] at the measured rates."""
        if self.settings.torque_speed_limit:
            return torque_limit(self.stall_nm, self.no_load_rad_s, speed_rad_s)
        return np.full(np.shape(speed_rad_s), self.stall_nm)


def quantize(values, unit: float) -> np.ndarray:
    """Round ``values`` to whole multiples of ``unit`` (unchanged when the unit is 0)."""
    values = np.asarray(values, dtype=float)
    return values if unit == 0.0 else np.rint(values / unit) * unit


class JointStateChannel:
    """``joint_states`` as the driver delivers them: rate, encoder counts, latency.

    Parameters
    ----------
    settings : RealismSettings
        Position and velocity units, latency, rate (0: ``default_rate_hz``).
    default_rate_hz : float
        The rate when the profile gives none [1/s].
    """

    def __init__(self, settings: RealismSettings, default_rate_hz: float):
        self.settings = settings
        self.rate_hz = settings.joint_state_rate_hz or default_rate_hz
        self._grid = RateGrid(self.rate_hz)
        self._queue: collections.deque[tuple[int, JointStateSI]] = collections.deque()

    def read(self, state: JointStateSI) -> JointStateSI:
        """Return the state as the encoders report it: positions and velocities in whole counts."""
        s = self.settings
        return JointStateSI(
            stamp_s=state.stamp_s,
            yaw_position=quantize(state.yaw_position, s.position_unit_rad),
            yaw_velocity=quantize(state.yaw_velocity, s.velocity_unit_rad_s),
            pitch_position=quantize(state.pitch_position, s.position_unit_rad),
            pitch_velocity=quantize(state.pitch_velocity, s.velocity_unit_rad_s),
        )

    def due(self, now_ns: int, read_state) -> list[JointStateSI]:
        """Sample when due at ``now_ns``; return the states whose latency is over, oldest first.

        ``read_state`` returns the true :class:`JointStateSI` now; it is called only to sample.
        A returned state keeps its sample time in ``stamp_s``.
        """
        if self._grid.due(now_ns):
            self._queue.append((now_ns, self.read(read_state())))
        latency_ns = round(self.settings.joint_state_latency_s * 1e9)
        out = []
        while self._queue and self._queue[0][0] + latency_ns <= now_ns:
            out.append(self._queue.popleft()[1])
        return out

    def prime(self, now_ns: int) -> None:
        """Start the sample grid at ``now_ns`` without sampling (the first state goes out at once)."""
        self._grid.due(now_ns)
