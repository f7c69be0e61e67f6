"""In-process harness for the controller node tests: node, stand-in and action client in one context.

The controller spins in a PromptExecutor on a thread of its own (as in ``main``); the
stand-in and the action client spin in the test thread.  :meth:`Harness.close` always stops
everything and shuts the context down.
"""

from __future__ import annotations

import gc
import itertools
import os

import numpy as np
import rclpy
from kinematic_standin import KinematicStandin, spin_until
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from visualization_msgs.msg import MarkerArray

from snake_shape_interfaces.action import ChangeShape
from snake_shape_interfaces.msg import ShapeControlStatus
from snake_shape_ros.nodes.controller_node import ShapeControllerNode
from snake_shape_ros.ros.conversions import LATCHED_QOS
from snake_shape_ros.ros.executor import PromptExecutor
from snake_shape_ros.ros.spin_thread import SpinThread

_names = itertools.count()


def unique_namespace() -> str:
    """A namespace of this test's own: other test runs on the machine may share the ROS domain."""
    return f'/ctl_test_{os.getpid()}_{next(_names)}'


class Harness:
    """One ROS context with a controller node, a kinematic stand-in and a ChangeShape client."""

    def __init__(self, args=None, namespace=None):
        self.namespace = unique_namespace() if namespace is None else namespace
        self.context = rclpy.Context()
        rclpy.init(args=args, context=self.context)
        self.node = None
        self.node_executor = None
        self.thread = None
        self.executor = SingleThreadedExecutor(context=self.context)
        self.standin = None
        self.client = None
        self.statuses = []
        self.markers = []

    def start(
        self,
        overrides=None,
        factory=None,
        standin=True,
        realtime=True,
        controller=True,
        relaxed=True,
        **standin_kwargs,
    ):
        """Start the controller (with parameter ``overrides``), the stand-in and the client.

        With ``controller=False`` the controller is a separate process the test started.
        """
        if controller:
            # A loaded CI machine can stall the stand-in for a fraction of a second: tests that
            # are not about staleness use a longer sensor timeout (the staleness tests set 0.5 s).
            overrides = {**({'sensor_timeout_s': 2.0} if relaxed else {}), **(overrides or {})}
            params = [Parameter(k, value=v) for k, v in overrides.items()]
            self.node = ShapeControllerNode(
                controller_factory=factory,
                context=self.context,
                parameter_overrides=params,
                namespace=self.namespace,
            )
            self.node_executor = PromptExecutor(num_threads=4, context=self.context)
            self.node_executor.add_node(self.node)
            self.thread = SpinThread(self.node_executor)
        if standin:
            self.standin = KinematicStandin(context=self.context, namespace=self.namespace, **standin_kwargs)
            if realtime:
                self.standin.start_realtime()
            self.executor.add_node(self.standin)
            self.client = ActionClient(self.standin, ChangeShape, 'change_shape')
            self.standin.create_subscription(
                ShapeControlStatus, 'shape_control/status', self.statuses.append, LATCHED_QOS
            )
            self.standin.create_subscription(MarkerArray, 'shape_control/markers', self.markers.append, 5)
            # A controller process may take seconds to load its kernels on a loaded machine.
            assert self.client.wait_for_server(timeout_sec=30.0), 'no change_shape action server'
            if realtime:  # let the controller hear both sensors (broken ones: just wait 1 s)
                self.spin(1.0, self.sensors_fresh)
        return self

    def sensors_fresh(self) -> bool:
        """True when the newest status reports both sensors heard and fresh."""
        if not self.statuses:
            return False
        status = self.statuses[-1]
        return 0.0 <= status.head_pose_age_s < 0.3 and 0.0 <= status.joint_states_age_s < 0.3

    def spin(self, seconds: float, until=None) -> bool:
        """Spin the test-side nodes for ``seconds`` or until ``until()``."""
        return spin_until(self.executor, until or (lambda: False), seconds)

    def send(self, target, feedback=None, **fields):
        """Send a goal; return the accepted goal handle (asserting the server answered)."""
        goal = ChangeShape.Goal(target_joint_angles=[float(v) for v in target], **fields)
        future = self.client.send_goal_async(goal, feedback_callback=feedback)
        assert self.spin(5.0, future.done), 'no goal response'
        return future.result()

    def send_running(self, target, min_elapsed_s: float = 0.0, feedback=None, **fields):
        """Send a goal and wait until its feedback reports ``min_elapsed_s`` [s] of motion.

        The goal preview runs first and takes a host-dependent time, so a fixed wait after
        ``send`` may end before the goal has moved at all.
        """
        seen = []

        def record(message):
            seen.append(message.feedback)
            if feedback is not None:
                feedback(message)

        handle = self.send(target, feedback=record, **fields)
        running = self.spin(10.0, lambda: bool(seen) and seen[-1].elapsed_s >= min_elapsed_s)
        assert running, 'the goal runs (its preview is over)'
        return handle

    def result(self, handle, timeout: float = 10.0):
        """Wait for the result of ``handle``; return (status, result)."""
        future = handle.get_result_async()
        assert self.spin(timeout, future.done), f'no result within {timeout} s'
        return future.result().status, future.result().result

    def cancel(self, handle):
        """Request cancelation and wait for the answer."""
        future = handle.cancel_goal_async()
        assert self.spin(5.0, future.done), 'no cancel response'
        return future.result()

    def yaw_since(self, index: int) -> np.ndarray:
        """Yaw commands received after the first ``index`` ones, as an array (k, n)."""
        return np.array([data for _, data in self.standin.yaw_log[index:]], dtype=float)

    def close(self):
        """Stop everything (safe stop of the controller first); always called."""
        try:
            if self.thread is not None:
                self.thread.stop()
            if self.node is not None:
                self.node.destroy_node()  # publishes zero velocity and wheels down
            if self.node_executor is not None:
                self.node_executor.shutdown(timeout_sec=2.0)
            if self.client is not None:
                self.client.destroy()
            if self.standin is not None:
                self.standin.destroy_node()
            self.executor.shutdown(timeout_sec=1.0)
        finally:
            rclpy.try_shutdown(context=self.context)
            gc.unfreeze()  # the node froze this test process's heap (nodes/controller/heap.py)
