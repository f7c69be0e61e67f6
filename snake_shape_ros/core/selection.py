"""Predictive mode selection (21)-(25), over every candidate mode of the phase at once.

At each switching time ``t_k`` the selector predicts ``q^(t, sigma)`` over ``[t_k, t_k + Delta T]``
for every candidate by integrating the joint input (9) (:class:`JointInput`, the same code the
controller runs) and the head error dynamics (13), and picks

    min_sigma  J = a_scp V_scp(q^(t_{k+1})) + integral V(q^(tau)) dtau            (21), (24)
    s.t.       statically stable on [t_k, t_{k+1}]                                 (22)
               |phi_i(t)| <= phi_limit on [t_k, t_{k+1}]                          (23)

with ``V_scp = 1 / |phi^_{n'}(t_{k+1}) - phi_{n'}(t_k)|`` (25), the deadlock term.  The
candidates are one batch: a step of the prediction is one call of the input law for all of
them.  When no candidate meets (22)-(23), the one with the smallest violation is taken and the
selection says so (``feasible`` is False).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from snake_shape_ros.core import stability
from snake_shape_ros.core.cam import cam_speed
from snake_shape_ros.core.joint_input import null_space_gain


@dataclass
class Selection:
    """Outcome of one mode selection.

    Attributes
    ----------
    index : int
        Chosen row of the candidate table.
    lifted : numpy.ndarray of bool, shape (n,)
        Its lift pattern.
    cost : numpy.ndarray, shape (N_modes,)
        J (24) of every candidate (``inf`` for an infeasible one).
    feasible : numpy.ndarray of bool, shape (N_modes,)
        Which candidates meet (22) and (23) over the horizon.
    support_margin : numpy.ndarray, shape (N_modes,)
        Smallest predicted stability margin [m].
    wall_time_s : float
        Wall time of the selection [s].
    """

    index: int
    lifted: np.ndarray
    cost: np.ndarray
    feasible: np.ndarray
    support_margin: np.ndarray
    wall_time_s: float

    @property
    def any_feasible(self) -> bool:
        """True when at least one candidate met the constraints."""
        return bool(self.feasible.any())


class ModeSelector:
    """Solves (21)-(25) by predicting every candidate of the phase.

    Parameters
    ----------
    model : SnakeModel
        Kinematics.
    gains : ShapeControlParams
        ``switching_period_s``, ``prediction_step_s``, ``k_eta``, ``a_scp``,
        ``stability_margin_m``, cam settings.
    robot : RobotParams
        ``track_m`` and ``phi_limit_rad``.
    """

    def __init__(self, model, gains, robot):
        self.model = model
        self.gains = gains
        self.phi_limit = robot.phi_limit_rad
        self.track = robot.track_m
        self.steps = max(1, round(gains.switching_period_s / gains.prediction_step_s))
        self.h = gains.switching_period_s / self.steps
        self._margin = stability.BatchSupportMargin(2 * model.n)

    def support_margins(self, centres, theta, lifted) -> np.ndarray:
        """Stability margin (22) [m] of a batch of states, shape (M,)."""
        points = stability.contact_points_all(centres, theta, self.track)  # (M, n, 2, 2)
        m = points.shape[0]
        valid = np.repeat(~lifted, 2, axis=-1)
        cog = centres.mean(axis=-2)
        return self._margin(points.reshape(m, -1, 2), valid, cog)

    def select(self, joint_input, candidates, w, phi, w_d, cam) -> Selection:
        """Choose the mode for the next switching period.

        Parameters
        ----------
        joint_input : JointInput
            The input law of the present phase.
        candidates : numpy.ndarray of bool, shape (N_modes, n)
            Lift patterns of the phase.
        w, phi : numpy.ndarray
            Measured state at ``t_k``: (3,) [m, m, rad] and (n,) [rad].
        w_d : numpy.ndarray, shape (3,)
            Desired head pose.
        cam : CamCurve
            The SCP reference; its progress is copied, not changed.
        """
        started = time.perf_counter()
        gains = self.gains
        count = candidates.shape[0]
        w_hat = np.tile(np.asarray(w, dtype=float), (count, 1))
        phi_hat = np.tile(np.asarray(phi, dtype=float), (count, 1))
        scp = joint_input.scp
        scp_start = float(phi[scp])
        progress = np.full(count, cam.progress)

        integral = np.zeros(count)
        worst_margin = np.full(count, np.inf)
        worst_limit = np.abs(phi_hat).max(axis=-1)
        previous_value = None
        for step in range(self.steps + 1):
            tau = step * self.h
            k_eta = null_space_gain(tau, gains.switching_period_s, gains.k_eta)
            # One reference per candidate: the cam waits with k_t, which differs by mode.
            scp_ref, scp_rate = cam.reference(progress)
            terms = joint_input(w_hat, phi_hat, candidates, w_d, scp_ref, scp_rate, k_eta)
            worst_margin = np.minimum(
                worst_margin, self.support_margins(terms.centres, terms.theta, candidates)
            )
            worst_limit = np.maximum(worst_limit, np.abs(phi_hat).max(axis=-1))
            if previous_value is not None:
                integral += 0.5 * (previous_value + terms.value) * self.h
            previous_value = terms.value
            if step == self.steps:
                break
            phi_hat = phi_hat + self.h * terms.u
            w_hat = w_hat + self.h * terms.head_rate
            progress = np.minimum(1.0, progress + cam_speed(terms, gains) * self.h / cam.duration)

        rotation = np.abs(phi_hat[:, scp] - scp_start)
        cost = gains.a_scp / np.maximum(rotation, 1e-9) + integral
        feasible = (worst_margin >= gains.stability_margin_m) & (worst_limit <= self.phi_limit)
        if feasible.any():
            index = int(np.argmin(np.where(feasible, cost, np.inf)))
        else:
            violation = np.maximum(gains.stability_margin_m - worst_margin, 0.0)
            violation = violation + np.maximum(worst_limit - self.phi_limit, 0.0)
            index = int(np.lexsort((cost, violation))[0])
        return Selection(
            index=index,
            lifted=candidates[index].copy(),
            cost=np.where(feasible, cost, np.inf),
            feasible=feasible,
            support_margin=worst_margin,
            wall_time_s=time.perf_counter() - started,
        )
