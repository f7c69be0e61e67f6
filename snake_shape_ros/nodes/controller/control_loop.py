"""The control loop of the ``controller`` node: one core controller step per sampling period.

The control timer runs in a callback group of its own; each tick takes the newest sensor
snapshot, steps the goal's controller (or keeps the idle safe state), publishes the commands,
the feedback and the status.
"""

from __future__ import annotations

import math
import time

import numpy as np

from snake_shape_interfaces.action import ChangeShape
from snake_shape_ros.nodes.controller.goals import RunningGoal

R = ChangeShape.Result


class ControlLoop:
    """Mixin of :class:`~snake_shape_ros.nodes.controller.node.ShapeControllerNode`: the timer tick.

    Uses the goal life cycle (``_goal``, ``_end_goal``), the topic I/O (``_snapshot``,
    ``_publish_*``) and the node's ``_lock``, ``_controller`` and ``_gains``.
    """

    def _on_control_timer(self) -> None:
        now = self._now_s()
        w, phi, head_age, joint_age, problem = self._snapshot(now)
        with self._lock:
            goal = self._goal
            u, lifted = self._zeros, self._down
            if goal is not None:
                if problem:
                    self._end_goal(goal, R.SENSOR_TIMEOUT, problem)
                else:
                    u, lifted = self._step(goal, now, w, phi)
                self._publish_commands(u, lifted)  # zero and wheels down if it has just ended
                self._idle_sent = self._goal is None
            elif phi is not None and (not self._idle_sent or self.get_parameter('idle_hold').value):
                # Idle: the safe state once (another commander, e.g. a teleop, may take over),
                # and never before joint_states were heard (the driver may hold a lifted pose).
                self._publish_commands(u, lifted)
                self._idle_sent = True
            self._publish_status(head_age, joint_age, problem)
            at_rest = self._heap_stale and self._goal is None and not self._running_executes
            if at_rest:
                self._heap_stale = False
        self._publish_markers(now, w, phi, lifted)
        if at_rest:
            # After the safe state went out, with no goal and no preview: ~0.1 s of the next
            # period (nodes/controller/heap.py).
            self.settle_heap(full=True)

    def _step(self, goal: RunningGoal, now: float, w, phi):
        """One controller step; returns the (u, lifted) to publish (caller holds the lock)."""
        try:
            begin = time.perf_counter()
            out = self._controller.step(now, w, phi)
            goal.step_time_max_s = max(goal.step_time_max_s, time.perf_counter() - begin)
            u = np.asarray(out.u, dtype=float)
            lifted = np.asarray(out.lifted, dtype=bool)
            if u.shape != self._zeros.shape or lifted.shape != self._down.shape or not np.all(np.isfinite(u)):
                raise ValueError(f'controller output of the wrong shape or not finite: u = {u}')
        except ValueError as exc:
            code = getattr(exc, 'code', R.HARDWARE_FAULT)
            self._end_goal(goal, code, f'controller error: {getattr(exc, "message", exc)}')
            return self._zeros, self._down
        limit = self._gains.u_limit_rad_s
        u = np.clip(u, -limit, limit)  # the core promises this; the node makes sure
        self._last_output = out
        goal.elapsed_s = float(out.elapsed_s)
        self._report_selection(goal, out)
        self._report_shape_guard(goal, out)
        goal.handle.publish_feedback(
            ChangeShape.Feedback(
                phase=int(out.phase),
                num_phases=int(out.num_phases),
                mode=int(out.mode_index),
                lifted=[bool(v) for v in lifted],
                joint_angles=[float(v) for v in phi],
                scp_error=float(out.scp_error),
                head_position_error=float(out.head_position_error),
                head_yaw_error=float(out.head_yaw_error),
                min_self_distance=float(out.min_self_distance),
                joint_limit_margin=float(out.joint_limit_margin),
                elapsed_s=float(out.elapsed_s),
                mode_feasible=bool(getattr(out, 'mode_feasible', True)),
                holding=bool(getattr(out, 'holding', False)),
                relief=bool(getattr(out, 'relief', False)),
                infeasible_selections=goal.infeasible_selections,
                relief_phases=goal.relief_phases,
                deferred_phases=goal.deferred_phases,
            )
        )
        if out.finished:
            result = out.result if out.result is not None else R.HARDWARE_FAULT
            self._end_goal(goal, int(result), out.message)
            return self._zeros, self._down
        return u, lifted

    def _report_selection(self, goal: RunningGoal, out) -> None:
        """Count and log an infeasible mode selection, a relief phase and a deferred phase (never silent)."""
        selection = getattr(out, 'selection', None)
        relief_phases = int(getattr(out, 'relief_phases', 0))
        if relief_phases > goal.relief_phases:
            goal.relief_phases = relief_phases
            self.get_logger().info(
                f'relief phase {relief_phases}: joint {out.phase} swings away from its limit '
                f'before the main phase goes on'
            )
        deferred_phases = int(getattr(out, 'deferred_phases', 0))
        if deferred_phases > goal.deferred_phases:
            goal.deferred_phases = deferred_phases
            self.get_logger().warning(
                f'deferral {deferred_phases} of this goal: a phase made no progress for defer_timeout_s '
                f'and waits for a later sweep; the goal goes on with phase {out.main_phase}'
            )
        if selection is None or selection.any_feasible:
            return
        count = getattr(out, 'infeasible_selections', goal.infeasible_selections + 1)
        goal.infeasible_selections = int(count)
        margin = float(np.max(selection.support_margin)) if len(selection.support_margin) else math.nan
        action = (
            'holding: zero input, every wheel down, until a candidate is feasible'
            if getattr(out, 'holding', False)
            else f'applying the least-violating mode {out.mode_index}'
        )
        self.get_logger().warning(
            f'phase {out.phase}: no candidate mode meets the stability and joint-limit constraints '
            f'(22)-(23) (best predicted stability margin {margin * 1e3:.1f} mm, '
            f'{goal.infeasible_selections} in this goal); {action}'
        )

    def _report_shape_guard(self, goal: RunningGoal, out) -> None:
        """Log the step at which the shape guard turns on (wider head dead zones for the goal)."""
        if goal.shape_guard or not getattr(out, 'shape_guard', False):
            return
        goal.shape_guard = True
        g = self._gains
        self.get_logger().info(
            f'phase {out.phase}: a finished joint is {g.shape_guard_rad:.3f} rad or more off target: shape '
            f'guard on, the head feedback leaves errors up to {1e3 * g.shape_guard_deadband_m:.0f} mm / '
            f'{g.shape_guard_deadband_rad:.3f} rad alone for the rest of the goal'
        )
