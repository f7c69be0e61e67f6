"""The naive baseline of the paper's Fig. 7(a): every joint to its target at once, every wheel down.

Each joint turns toward its target at the profile's ``u_limit`` and stops on it; no wheel is
lifted and the wheel constraints are ignored.  With every wheel grounded the constraints cannot
all hold, so the wheels slip and the head drifts: :meth:`SnakeModel.head_velocity` is the slip
model (least lateral slip).  It has the same interface as :class:`ShapeController`, so the
simulator, the node and the demo drive either.
"""

from __future__ import annotations

import numpy as np

from snake_shape_ros.core.controller import ControlOutput, ShapeController
from snake_shape_ros.core.status import ResultCode


class NaiveController(ShapeController):
    """All joints at once at ``u_limit``; see the module docstring."""

    supports_preview = False  # no deadlock to foresee: it always reaches the target (slipping)

    def step(self, t_s: float, w, phi) -> ControlOutput:
        """Rate ``sign(e) min(u_limit, |e| / dt)`` per joint; finished when every joint is there."""
        goal = self._running_goal()
        if goal is None:
            return self.idle_output()
        w = np.asarray(w, dtype=float)
        phi = np.asarray(phi, dtype=float)
        g = self.gains
        elapsed = t_s - goal.t0
        error = goal.target - phi
        if np.abs(error).max() < g.eps_p_rad:
            return self._finish(ResultCode.SUCCESS, 'target shape reached (wheels slipped)', t_s, w, phi)
        timeout = self._time_limit_output(t_s, w, phi, elapsed)
        if timeout is not None:
            return timeout
        goal.lifted = np.zeros(self.n, dtype=bool)
        u = np.sign(error) * np.minimum(g.u_limit_rad_s, np.abs(error) / g.sampling_time_s)
        return self._output(w, phi, u, elapsed)
