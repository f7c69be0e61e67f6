"""Motion-capture emulation of the head pose: fixed rate, optional noise, latency and dropouts.

Every error source is off by default.  No ROS here; the node turns the samples into geometry_msgs/PoseStamped.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MocapSettings:
    """How the emulated mocap system measures the head.

    Attributes
    ----------
    rate_hz : float
        Frame rate [1/s] of sim time.
    position_noise_m : float
        Standard deviation of white Gaussian noise on x, y and z [m].
    yaw_noise_rad : float
        Standard deviation of white Gaussian noise on the yaw [rad].
    latency_s : float
        Delay from capture to publication [s]; the stamp is the capture time.
    latency_jitter_s : float
        Extra delay per frame, uniform in ``[0, latency_jitter_s]`` [s]; frames stay in order
        (a frame never leaves before the one captured ahead of it), as a mocap stream does.
    dropout_probability : float
        Probability that a frame is lost, independently per frame [-].
    seed : int
        Seed of the noise and dropout generator (runs repeat exactly).
    """

    rate_hz: float = 120.0
    position_noise_m: float = 0.0
    yaw_noise_rad: float = 0.0
    latency_s: float = 0.0
    latency_jitter_s: float = 0.0
    dropout_probability: float = 0.0
    seed: int = 0

    def __post_init__(self):
        if not self.rate_hz > 0.0:
            raise ValueError('mocap rate must be positive')
        for name in ('position_noise_m', 'yaw_noise_rad', 'latency_s', 'latency_jitter_s'):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f'{name} must not be negative')
        if not 0.0 <= self.dropout_probability <= 1.0:
            raise ValueError('dropout_probability must be in [0, 1]')


@dataclass(frozen=True)
class MocapFrame:
    """One measured head pose.

    Attributes
    ----------
    stamp_ns : int
        Capture time [ns] of sim time.
    position : numpy.ndarray, shape (3,)
        Head link centre [m].
    quaternion : numpy.ndarray, shape (4,)
        Head link orientation ``(x, y, z, w)``.
    """

    stamp_ns: int
    position: np.ndarray
    quaternion: np.ndarray


class RateGrid:
    """Says at which calls a fixed-rate sample is due, on the grid ``start + k / rate_hz``.

    The grid starts at the first call; there is no accumulated drift, 1 ns of slack absorbs
    whole-nanosecond step times, and a step too coarse for the rate skips grid points rather
    than bunching samples.

    Parameters
    ----------
    rate_hz : float
        Sample rate [1/s].
    """

    def __init__(self, rate_hz: float):
        if not rate_hz > 0.0:
            raise ValueError('rate must be positive')
        self.period_ns = 1e9 / rate_hz
        self._start_ns: int | None = None
        self._index = 0

    def due(self, now_ns: int) -> bool:
        """Return True when a sample is due at ``now_ns`` [ns]; each grid point fires once."""
        if self._start_ns is None:
            self._start_ns = now_ns
        elapsed = now_ns - self._start_ns + 1.0
        if elapsed < self._index * self.period_ns:
            return False
        self._index = math.floor(elapsed / self.period_ns) + 1
        return True


def _quaternion_multiply(a, b) -> np.ndarray:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


class MocapEmulator:
    """Turns true head poses into mocap frames: rate, noise, latency, dropouts.

    Call :meth:`due` once per physics step with the sim time and the true pose; it returns
    the frames to publish at that time (oldest first).

    Parameters
    ----------
    settings : MocapSettings
        Rate and error model.
    """

    def __init__(self, settings: MocapSettings | None = None):
        self.settings = settings or MocapSettings()
        self.reset()

    def reset(self) -> None:
        """Forget queued frames and restart the sample clock and the random generator."""
        self._rng = np.random.default_rng(self.settings.seed)
        self._grid = RateGrid(self.settings.rate_hz)
        self._queue: collections.deque[tuple[int, MocapFrame]] = collections.deque()
        self.captured = 0
        self.dropped = 0

    def due(self, now_ns: int, read_pose) -> list[MocapFrame]:
        """Capture a frame if one is due at ``now_ns``; return the frames whose latency is over.

        Parameters
        ----------
        now_ns : int
            Sim time [ns].
        read_pose : callable
            Returns the true head ``(position (3,) [m], quaternion (x, y, z, w))``; called
            only when a frame is captured.

        Returns
        -------
        list of MocapFrame
            Frames to publish now, oldest first.
        """
        if self._grid.due(now_ns):
            self._capture(now_ns, *read_pose())
        out = []
        while self._queue and self._queue[0][0] <= now_ns:
            out.append(self._queue.popleft()[1])
        return out

    def _capture(self, now_ns, position, quaternion) -> None:
        s = self.settings
        self.captured += 1
        # Draw every number whether or not the frame is dropped, so that changing the dropout
        # probability does not change the noise of the frames that remain.
        noise_p = self._rng.normal(0.0, 1.0, 3) * s.position_noise_m
        noise_yaw = self._rng.normal(0.0, 1.0) * s.yaw_noise_rad
        lost = self._rng.random() < s.dropout_probability
        # Drawn only with jitter, so that the noise of a run without it stays as it was.
        jitter = self._rng.uniform(0.0, s.latency_jitter_s) if s.latency_jitter_s > 0.0 else 0.0
        if lost:
            self.dropped += 1
            return
        half = 0.5 * noise_yaw
        dq = np.array([0.0, 0.0, math.sin(half), math.cos(half)])
        quat = _quaternion_multiply(dq, np.asarray(quaternion, dtype=float))
        frame = MocapFrame(now_ns, np.asarray(position, dtype=float) + noise_p, quat / np.linalg.norm(quat))
        release_ns = now_ns + round((s.latency_s + jitter) * 1e9)
        if self._queue:
            release_ns = max(release_ns, self._queue[-1][0])
        self._queue.append((release_ns, frame))
