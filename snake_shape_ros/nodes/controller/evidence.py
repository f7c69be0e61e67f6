"""What the ``controller`` node measures of a goal, for the acceptance check.

The node's truth is what its sensors report: every valid mocap head pose and every valid joint
state that arrives while the goal runs, not only the ones a control step used.  From them a
:class:`GoalWitness` keeps the running extremes that
:func:`snake_shape_ros.core.acceptance.judge` needs: the head error against the pose the goal
holds, the smallest joint-limit margin and the smallest self distance d_min.

The head error is that of the mean pose over the last ``head_window_s`` (the node's
``head_verdict_window_s``), by the node-clock times the poses arrived at, as the sensor ages
are (a mocap driver that leaves its header stamps at zero must not make the window endless):
the largest of thousands of raw mocap poses is the head's largest error plus about four
standard deviations of the mocap's noise, and a mean of N poses divides that by sqrt(N).  The
joint figures take every reading as it came.
"""

from __future__ import annotations

import collections
import math
import threading

import numpy as np

from snake_shape_ros.core import geometry
from snake_shape_ros.core.acceptance import GoalEvidence


class GoalWitness:
    """Running extremes of one goal's measured head poses and joint states (SI units).

    Thread-safe: the sensor callbacks feed it in parallel; after :meth:`close` it ignores
    readings, so the figures of an ended goal stay as they were judged.

    Parameters
    ----------
    model : snake_shape_ros.core.model.SnakeModel
        Gives the link centres of a joint state, for d_min.
    phi_limit_rad : float
        The yaw joint limit phi_limit [rad] of constraint (23).
    w_hold : array_like, shape (3,), optional
        The head pose the goal holds, (x0d, y0d, theta0d) [m, m, rad]; None for a goal that
        never started (only the joint figures are kept).
    head_window_s : float
        The head error is that of the mean error of the poses taken within this long before the
        newest one [s]; 0 (or a pose without a time) takes each pose as it came.
    """

    def __init__(self, model, phi_limit_rad: float, w_hold=None, head_window_s: float = 0.0):
        self._model = model
        self._phi_limit = float(phi_limit_rad)
        self._w_hold = None if w_hold is None else np.asarray(w_hold, dtype=float).reshape(3)
        self._head_window_s = float(head_window_s)
        self._recent = collections.deque()  # (stamp [s], error (3,)) within the window
        self._lock = threading.Lock()
        self._closed = False
        self.head_position_error_max = 0.0
        self.head_yaw_error_max = 0.0
        self.joint_limit_margin_min = math.inf
        self.min_self_distance = math.inf
        self.head_readings = 0
        self.joint_readings = 0

    def head(self, w, stamp_s: float | None = None) -> None:
        """Take one head pose (x0, y0, theta0) [m, m, rad], received at ``stamp_s`` [s]."""
        if self._w_hold is None:
            return
        error = np.asarray(w, dtype=float) - self._w_hold
        error[2] = geometry.wrap_angle(error[2])
        with self._lock:
            if self._closed:
                return
            if self._head_window_s > 0.0 and stamp_s is not None:
                if self._recent and stamp_s < self._recent[-1][0]:
                    self._recent.clear()  # the clock went back (a restarted simulation)
                self._recent.append((stamp_s, error))
                while self._recent[0][0] <= stamp_s - self._head_window_s:
                    self._recent.popleft()
                error = np.mean([e for _, e in self._recent], axis=0)
            position = float(math.hypot(error[0], error[1]))
            yaw = float(abs(error[2]))
            self.head_position_error_max = max(self.head_position_error_max, position)
            self.head_yaw_error_max = max(self.head_yaw_error_max, yaw)
            self.head_readings += 1

    def joints(self, phi) -> None:
        """Take one joint state phi [rad], shape (n,)."""
        phi = np.asarray(phi, dtype=float)
        margin = float(np.min(self._phi_limit - np.abs(phi)))
        d_min = float(geometry.min_self_distance(self._model.link_centres(np.zeros(3), phi)))
        with self._lock:
            if self._closed:
                return
            self.joint_limit_margin_min = min(self.joint_limit_margin_min, margin)
            self.min_self_distance = min(self.min_self_distance, d_min)
            self.joint_readings += 1

    def close(self) -> None:
        """Ignore every later reading."""
        with self._lock:
            self._closed = True

    def evidence(self, phases_done: bool, final_joint_error_rad: float) -> GoalEvidence:
        """Return the goal's evidence for :func:`~snake_shape_ros.core.acceptance.judge`.

        Parameters
        ----------
        phases_done : bool
            The controller ended the goal SUCCESS (its last phase passed (18)).
        final_joint_error_rad : float
            max_i |phi_i - phi_di| of the last joint state [rad].
        """
        with self._lock:
            return GoalEvidence(
                phases_done=bool(phases_done),
                final_joint_error_rad=float(final_joint_error_rad),
                head_position_error_max_m=self.head_position_error_max,
                head_yaw_error_max_rad=self.head_yaw_error_max,
                joint_limit_margin_min_rad=self.joint_limit_margin_min,
                d_min_m=self.min_self_distance,
            )
