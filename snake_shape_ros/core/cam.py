"""Cam curve for the next SCP's desired value at a phase shift (Section III-B).

At the shift from phase i to i + 1, ``u_t`` is near zero (18).  The desired value of the new
SCP starts at its present angle ``phi'_{i+1}`` and moves to the target along a cycloidal cam
``s(tau) = tau - sin(2 pi tau) / (2 pi)``, whose velocity *and* acceleration are zero at both
ends, so ``u_t`` rises from zero without a jump.  The paper names no curve or duration; we
choose the cycloid for its smooth start and end, and the duration
``T = max(cam_min_duration_s, 2 |Delta| / cam_peak_rate_rad_s)`` so that the reference never
moves faster than ``cam_peak_rate_rad_s`` (the cycloid peaks at ``2 Delta / T``), which keeps
room under ``u_limit`` for the null-space input.

The paper's cam runs on time, ``tau = t / T``.  With ``cam_waits_for_k_t`` (not in the paper) its
progress advances at ``k_t(Phi) / T``: when (28) weakens tracking near a joint limit, the
reference waits instead of running away from the SCP.  With
``cam_waits_for_input_limit`` its rate is also multiplied by ``k_u``, the scaling of (30): when the
joints behind the SCP would need more than ``u_limit``, (30) slows the whole input and the
reference slows with it, so the cam's time follows the input margin the shape actually has
(the SCP's feedforward ``k_t d phi_d / dt`` scaled by ``k_u`` is then the reference's own rate,
and no tracking error piles up while the input saturates).  Not in the paper.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass
class CamCurve:
    """Cycloidal reference from ``start`` to ``goal`` [rad] over ``duration`` [s]."""

    start: float
    goal: float
    duration: float
    progress: float = 0.0  # tau in [0, 1]

    @classmethod
    def plan(cls, start: float, goal: float, min_duration: float, peak_rate: float) -> CamCurve:
        """Cam whose peak rate is at most ``peak_rate`` [rad/s] and lasting >= ``min_duration`` [s]."""
        duration = max(min_duration, 2.0 * abs(goal - start) / peak_rate, 1e-6)
        return cls(float(start), float(goal), duration)

    @property
    def finished(self) -> bool:
        """True once the reference has reached the goal."""
        # Summed steps of dt / T fall short of 1 by rounding; without the slack the convergence
        # test would wait a whole extra switching period.
        return self.progress >= 1.0 - 1e-9

    def reference(self, progress=None):
        """Desired angle [rad] and its un-warped rate ``d phi_d / dt`` [rad/s].

        Parameters
        ----------
        progress : float or numpy.ndarray, optional
            ``tau`` (default: the curve's own); an array gives arrays.
        """
        tau = np.clip(self.progress if progress is None else progress, 0.0, 1.0)
        delta = self.goal - self.start
        angle = self.start + delta * (tau - np.sin(2.0 * math.pi * tau) / (2.0 * math.pi))
        rate = delta * (1.0 - np.cos(2.0 * math.pi * tau)) / self.duration
        return angle, rate

    def advance(self, dt: float, speed: float = 1.0) -> None:
        """Move ``tau`` on by ``speed * dt / T`` (``speed`` = k_t in [0, 1])."""
        self.progress = min(1.0, self.progress + max(speed, 0.0) * dt / self.duration)


def cam_speed(terms, gains) -> np.ndarray:
    """Rate factor of the cam's progress per state: ``k_cam``, times ``k_t`` (28) and ``k_u`` (30) if enabled.

    ``k_cam`` is the self-collision brake of the SCP's feedforward
    (:mod:`snake_shape_ros.core.joint_input`), 1 when off or when ``u_t`` is not braked.

    Parameters
    ----------
    terms : InputTerms
        The input evaluated for the states (``k_t`` and ``k_u``, shape (M,)).
    gains : ShapeControlParams
        ``cam_waits_for_k_t`` switches the ``k_t`` factor, ``cam_waits_for_input_limit`` the
        ``k_u`` factor.
    """
    rate = terms.k_t * terms.k_cam if gains.cam_waits_for_k_t else terms.k_cam
    if gains.cam_waits_for_input_limit:
        return rate * terms.k_u
    return rate
