"""Models of the servo bus between the robot interface and the physics, each testable alone.

- :class:`DelayLine`: a value that takes effect ``latency_s`` after it was sent (bus latency);
- :func:`torque_limit`: the MX-106's torque-speed line (stall torque at rest, zero at the
  no-load speed);
- :class:`YawServoModel`: a velocity-mode servo as the Dynamixel driver drives it: the command
  rounded to the Goal Velocity unit (nearest, or with the remainder carried), delayed by the
  command latency, followed by a first-order velocity loop, with the torque-speed limit;
- :class:`PitchServoModel`: a position-mode servo behind the same latency and torque limit;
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


class PitchServoModel:
    """The pitch servos in position mode: the goal behind the bus latency, the torque-speed limit.

    Parameters are those of :class:`YawServoModel`; ``initial`` is the goal at the start [rad].
    """

    def __init__(self, initial, settings: RealismSettings, stall_nm: float, no_load_rad_s: float):
        self.settings = settings
        self.stall_nm = stall_nm
        self.no_load_rad_s = no_load_rad_s
        self.goal = DelayLine(initial, settings.command_latency_s)

    def command(self, positions, now_s: float) -> None:
        """Send goal positions [rad] at ``now_s``."""
        self.goal.send(positions, now_s)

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
