"""Goal life cycle of the ``controller`` node: the ``change_shape`` action server's callbacks.

Single-goal policy: a new valid goal preempts the running one.  Every goal is accepted by the
server and then either refused at once (with a code and a message the client can print) or
started; it ends by the core's result, a cancel, a preemption, a sensor timeout or a fault, and
its execute callback returns the result.

A goal the core ends SUCCESS is judged by :func:`snake_shape_ros.core.acceptance.judge` on what
the node measured while it ran (:mod:`.evidence`): the result says SUCCESS only when every
guarantee held, otherwise the code of the first broken one (HEAD_NOT_HELD, FINAL_SHAPE_MISSED,
JOINT_LIMIT_PASSED, SELF_DISTANCE_BROKEN) with a message that says by how much.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field

import numpy as np
from rclpy.action import CancelResponse, GoalResponse

from snake_shape_interfaces.action import ChangeShape
from snake_shape_ros import params as P  # noqa: N812 - short name for the shared loader
from snake_shape_ros.core.acceptance import AcceptanceLimits, judge
from snake_shape_ros.core.preview import PreviewStoppedError
from snake_shape_ros.core.status import ResultCode, code_name
from snake_shape_ros.nodes.controller import heap
from snake_shape_ros.nodes.controller.evidence import GoalWitness

R = ChangeShape.Result
# Results after which the status stays STATE_ERROR until the next goal.
FAILURE_CODES = (
    R.DEADLOCK,
    R.TIMEOUT,
    R.SENSOR_TIMEOUT,
    R.HARDWARE_FAULT,
    R.HEAD_NOT_HELD,
    R.FINAL_SHAPE_MISSED,
    R.JOINT_LIMIT_PASSED,
    R.SELF_DISTANCE_BROKEN,
)


@dataclass
class RunningGoal:
    """One accepted goal: its handle, the way it ended and its measured figures."""

    handle: object
    target: np.ndarray
    done: threading.Event = field(default_factory=threading.Event)
    code: int | None = None
    message: str = ''
    start_s: float = 0.0
    elapsed_s: float = 0.0
    head_position_error_max: float = 0.0
    head_yaw_error_max: float = 0.0
    final_joint_error_max: float = float('nan')
    min_self_distance: float = float('nan')
    joint_limit_margin_min: float = float('nan')
    witness: GoalWitness | None = None  # what the node measures while the goal runs
    step_time_max_s: float = 0.0  # wall time of the slowest controller step (mode selection)
    infeasible_selections: int = 0
    relief_phases: int = 0
    deferred_phases: int = 0
    shape_guard: bool = False
    serial: int = 0  # order of arrival: a goal whose preview ends after a newer one arrived yields
    preview_note: str = ''  # what the goal preview chose, for the result message

    @property
    def key(self) -> bytes:
        """Goal UUID bytes."""
        return bytes(self.handle.goal_id.uuid)


class GoalLifeCycle:
    """Mixin of :class:`~snake_shape_ros.nodes.controller.node.ShapeControllerNode`: its goals.

    Uses the node's ``_lock``, ``_controller``, ``_gains``, the selection worker's
    ``_controller_for_goal`` and the topic I/O's ``_snapshot``, ``_joints`` and
    ``_publish_commands``.
    """

    def _on_goal(self, request) -> GoalResponse:
        # Accept everything: a refused goal is aborted at once with a code and a message,
        # which the client can print (a rejection carries neither).
        if self._shutting_down:
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _on_cancel(self, goal_handle) -> CancelResponse:
        with self._lock:
            goal = self._goal
            if goal is not None and goal.key == bytes(goal_handle.goal_id.uuid):
                self._end_goal(goal, R.CANCELED, 'canceled by the client')
                self._publish_commands(self._zeros, self._down)  # now, not at the next tick
                self._idle_sent = True
        return CancelResponse.ACCEPT

    def _execute(self, goal_handle):
        with self._lock:
            self._running_executes += 1
        try:
            return self._run_goal(goal_handle)
        finally:
            with self._lock:
                self._running_executes -= 1

    def _run_goal(self, goal_handle):
        goal = RunningGoal(goal_handle, np.asarray(goal_handle.request.target_joint_angles, dtype=float))
        with self._lock:
            self._goal_serial += 1
            goal.serial = self._goal_serial
        refusal, a_g, previewed = None, None, False
        try:
            controller = self._controller_for_goal()
        except (P.ParameterError, ValueError, ImportError) as exc:
            controller, refusal = None, (R.INVALID_GOAL, f'cannot build the controller: {exc}')
        wants_preview = self._gains.goal_preview and getattr(controller, 'supports_preview', False)
        if controller is not None and wants_preview:
            previewed = True
            refusal, a_g = self._preview(goal, goal_handle, controller)
        if controller is not None and refusal is None:
            self.settle_heap(full=False)  # the preview's objects, out of the goal's collections
            if previewed:
                self._await_fresh_state()
        with self._lock:
            if controller is None or refusal is not None:
                pass
            elif goal_handle.is_cancel_requested:
                refusal = (R.CANCELED, 'canceled before it started')
            elif previewed and goal.serial != self._goal_serial:
                refusal = (R.PREEMPTED, 'a newer goal arrived during its goal preview')
            else:
                refusal = self._start_goal(goal, goal_handle.request, controller, a_g)
        if refusal is not None:
            goal.code, goal.message = refusal
            goal.final_joint_error_max = self._measured_shape_error(goal.target)
            self._measure_refused(goal)
            with self._lock:
                self._last_code, self._last_message = goal.code, goal.message
            self.get_logger().warning(f'goal refused: {code_name(goal.code)}: {goal.message}')
            return self._finish_handle(goal)
        self.get_logger().info(f'goal accepted: target {np.round(goal.target, 3).tolist()}')
        goal.done.wait()
        if goal.preview_note:
            goal.message = f'{goal.message} ({goal.preview_note})'
        text = (
            f'goal ended: {code_name(goal.code)}: {goal.message} ({goal.elapsed_s:.1f} s, '
            f'slowest step {goal.step_time_max_s * 1e3:.0f} ms)'
        )
        # One severity per call site: rclpy raises when one site changes its severity.
        if goal.code == R.SUCCESS:
            self.get_logger().info(text)
        else:
            self.get_logger().warning(text)
        return self._finish_handle(goal)

    def _await_fresh_state(self) -> None:
        """Wait up to ``sensor_timeout_s`` of wall time for readings that arrive after the preview.

        The preview computes in this process, so on a loaded machine it can hold the sensor
        callbacks back until the newest readings are nearly ``sensor_timeout_s`` old, or older,
        although the robot still publishes.  A goal started on a reading just inside the timeout
        would end SENSOR_TIMEOUT at its first step.  So when either reading is more than half
        the timeout old (the other half leaves the next one several control periods), the start
        waits for a head pose and a joint state that arrived after the preview ended.  The start
        check after this wait refuses the goal (SENSOR_TIMEOUT) when none came.
        """
        timeout = self.get_parameter('sensor_timeout_s').value
        since = self._now_s()
        _, _, head_age, joint_age, _ = self._snapshot(since)
        if 0.0 <= head_age < 0.5 * timeout and 0.0 <= joint_age < 0.5 * timeout:
            return
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not self._shutting_down:
            with self._sensor_lock:
                arrived = min(self._head.stamp_s, self._joints.stamp_s)
            if arrived >= since:
                return
            time.sleep(0.005)

    def _measured_shape_error(self, target: np.ndarray) -> float:
        """max_i |phi_i - phi_di| of the newest joint state [rad]; NaN without one or its shape."""
        with self._sensor_lock:
            phi = self._joints.value
        if phi is None or phi.shape != target.shape:
            return float('nan')
        return float(np.max(np.abs(phi - target)))

    def _measure_refused(self, goal: RunningGoal) -> None:
        """Give a refused goal the joint figures of the newest joint state (NaN without one)."""
        with self._sensor_lock:
            phi = self._joints.value
        if phi is None:
            return
        witness = GoalWitness(self._model, self._robot.phi_limit_rad)
        witness.joints(phi)
        goal.min_self_distance = witness.min_self_distance
        goal.joint_limit_margin_min = witness.joint_limit_margin_min

    def _finish_handle(self, goal: RunningGoal):
        result = ChangeShape.Result(
            error_code=int(goal.code),
            message=goal.message,
            final_joint_error_max=float(goal.final_joint_error_max),
            head_position_error_max=float(goal.head_position_error_max),
            head_yaw_error_max=float(goal.head_yaw_error_max),
            min_self_distance=float(goal.min_self_distance),
            joint_limit_margin_min=float(goal.joint_limit_margin_min),
            elapsed_s=float(goal.elapsed_s),
            infeasible_selections=int(goal.infeasible_selections),
            relief_phases=int(goal.relief_phases),
            deferred_phases=int(goal.deferred_phases),
        )
        handle = goal.handle
        try:
            if goal.code == R.SUCCESS:
                handle.succeed()
            elif goal.code == R.CANCELED:
                # The server marks the goal CANCELING just after our cancel callback returns.
                deadline = time.monotonic() + 1.0
                while not handle.is_cancel_requested and time.monotonic() < deadline:
                    time.sleep(0.005)
                handle.canceled() if handle.is_cancel_requested else handle.abort()
            else:
                handle.abort()
        except Exception as exc:  # a goal ending during shutdown must not raise
            self.get_logger().debug(f'could not set the goal state: {exc}')
        return result

    def _checked_goal(self, goal: RunningGoal, request, controller):
        """Return ``(refusal, (w, phi, w_desired, core_limit))``: refusal (code, message) or None.

        The checks of a goal against the newest robot state, shared by the preview and the start.
        """
        w, phi, _, _, problem = self._snapshot(self._now_s())
        if problem:
            return (R.SENSOR_TIMEOUT, f'no fresh robot state: {problem}'), None
        limit = request.time_limit_s
        if not math.isfinite(limit) or limit < 0.0:
            return (R.INVALID_GOAL, f'time_limit_s must be finite and >= 0, got {limit}'), None
        if limit == 0.0:
            limit = self.get_parameter('default_time_limit_s').value
        w_desired = None
        if request.use_head_pose:
            w_desired = np.array([request.head_x, request.head_y, request.head_yaw], dtype=float)
            if not np.all(np.isfinite(w_desired)):
                return (R.INVALID_GOAL, 'head pose has a non-finite value'), None
        try:
            controller.validate_goal(goal.target)
        except ValueError as exc:  # core GoalError is a ValueError with a code
            return (getattr(exc, 'code', R.INVALID_GOAL), str(getattr(exc, 'message', exc))), None
        try:
            controller.validate_state(w, phi)
        except ValueError as exc:
            message = f'start state: {getattr(exc, "message", exc)}'
            return (getattr(exc, 'code', R.INVALID_GOAL), message), None
        # The core takes a negative limit as none (and 0 as its own profile default).
        core_limit = float(limit) if limit > 0.0 else -1.0
        return None, (w, phi, w_desired, core_limit)

    def settle_heap(self, full: bool) -> None:
        """Collect and freeze the heap (:mod:`~snake_shape_ros.nodes.controller.heap`), with a debug line."""
        frozen, took = heap.settle_heap(full=full)
        self.get_logger().debug(f'heap: {frozen} objects frozen in {took * 1e3:.0f} ms (full {full})')

    def _preview(self, goal: RunningGoal, goal_handle, controller):
        """Run the goal on the kinematic model first (``goal_preview``); return (refusal, a_g).

        Runs in the goal's execute thread while the control loop keeps the safe state (or an
        older goal) going.  A cancel, a newer goal or a shutdown stops it.  When no strategy of
        the preview reaches the target, the goal is refused with the code of the profile's own
        run, and the robot has not moved.
        """
        refusal, checked = self._checked_goal(goal, goal_handle.request, controller)
        if refusal is not None:
            return refusal, None
        # The goal's own time limit bounds its motion, not its preview: a short limit still runs
        # (and ends TIMEOUT), so the preview uses the profile's.
        w, phi, w_desired, _ = checked

        def should_stop() -> bool:
            newer = goal.serial != self._goal_serial
            return bool(goal_handle.is_cancel_requested or self._shutting_down or newer)

        self.get_logger().info('goal preview: running the goal on the kinematic model before moving')
        try:
            with self._preview_lock:
                outcome = controller.preview(w, phi, goal.target, w_desired, 0.0, should_stop)
        except PreviewStoppedError:
            if goal_handle.is_cancel_requested or self._shutting_down:
                return (R.CANCELED, 'canceled during its goal preview'), None
            return (R.PREEMPTED, 'a newer goal arrived during its goal preview'), None
        except ValueError as exc:
            return (getattr(exc, 'code', R.INVALID_GOAL), str(getattr(exc, 'message', exc))), None
        except Exception as exc:  # a fault of the model run must end the goal with a code, not raise
            return (R.HARDWARE_FAULT, f'goal preview failed: {type(exc).__name__}: {exc}'), None
        self.get_logger().info(outcome.summary())
        if not outcome.success:
            code = int(outcome.attempts[0].result)
            message = f'{outcome.summary()}: no strategy reaches the target; the robot was not moved'
            return (code, message), None
        if len(outcome.attempts) > 1:
            goal.preview_note = f'goal preview: a_g {outcome.a_g:g}; {outcome.summary()}'
        return None, outcome.a_g

    def _start_goal(self, goal: RunningGoal, request, controller, a_g: float | None = None):
        """Validate and start a goal (caller holds the lock); return (code, message) on refusal.

        ``a_g`` is the target attraction the goal preview chose (None: the profile's).
        """
        now = self._now_s()
        refusal, checked = self._checked_goal(goal, request, controller)
        if refusal is not None:
            return refusal
        w, phi, w_desired, core_limit = checked
        old = self._goal
        if old is not None:
            self._end_goal(old, R.PREEMPTED, 'preempted by a newer goal')
        try:
            options = {} if a_g is None else {'target_attraction': a_g}
            controller.start(
                now, w, phi, goal.target, w_desired=w_desired, time_limit_s=core_limit, **options
            )
        except ValueError as exc:
            return getattr(exc, 'code', R.INVALID_GOAL), str(getattr(exc, 'message', exc))
        self._controller = controller
        self._ensure_timer(self._gains.sampling_time_s)
        goal.start_s = now
        goal.final_joint_error_max = float(np.max(np.abs(phi - goal.target)))
        self._watch(goal, w if w_desired is None else w_desired, w, phi)
        self._goal = goal
        return None

    def _watch(self, goal: RunningGoal, w_hold, w, phi) -> None:
        """Start measuring ``goal`` from its start state; the sensor callbacks feed it from now on."""
        window = self.get_parameter('head_verdict_window_s').value
        witness = GoalWitness(self._model, self._robot.phi_limit_rad, w_hold, window)
        with self._sensor_lock:
            arrived = self._head.stamp_s
        witness.head(w, arrived if arrived >= 0.0 else None)
        witness.joints(phi)
        goal.witness = witness
        with self._sensor_lock:
            self._witness = witness

    def _end_goal(self, goal: RunningGoal, code: int, message: str) -> None:
        """Stop the controller and wake the goal's execute callback (caller holds the lock)."""
        if goal.done.is_set():
            return
        self._controller.stop()
        goal.elapsed_s = max(0.0, self._now_s() - goal.start_s)
        with self._sensor_lock:
            phi = self._joints.value
            if self._witness is goal.witness:
                self._witness = None
        if phi is not None and phi.shape == goal.target.shape:
            goal.final_joint_error_max = float(np.max(np.abs(phi - goal.target)))
        code, message = self._judge(goal, code, message)
        goal.code, goal.message = code, message
        if self._goal is goal:
            self._goal = None
            self._last_output = None
        self._last_code, self._last_message = code, message
        self._heap_stale = True  # the control loop collects the goal's cycles once at rest
        goal.done.set()

    def _judge(self, goal: RunningGoal, code: int, message: str) -> tuple[int, str]:
        """Judge a started goal on what the node measured; return its (code, message).

        The core's SUCCESS only says that the phases ran out: the goal keeps it when every
        guarantee held, and gets the code of the first broken one otherwise.  Any other code of
        the core stands.  The measured figures go into the goal's result fields.
        """
        witness = goal.witness
        if witness is None:  # never started: nothing was measured
            return code, message
        witness.close()
        goal.head_position_error_max = witness.head_position_error_max
        goal.head_yaw_error_max = witness.head_yaw_error_max
        goal.min_self_distance = witness.min_self_distance
        goal.joint_limit_margin_min = witness.joint_limit_margin_min
        if code != R.SUCCESS:
            return code, message
        evidence = witness.evidence(True, goal.final_joint_error_max)
        verdict = judge(evidence, AcceptanceLimits.from_params(self._robot, self._gains))
        if verdict.accepted:
            return code, message
        return int(verdict.code(ResultCode.SUCCESS)), f'{verdict.message}; the controller: {message}'
