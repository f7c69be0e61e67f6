"""The ``controller`` node's entry point: ``main`` (the ``controller`` console script).

The node is a thin ROS shell over the shape controller of :mod:`snake_shape_ros.core`: it reads
the mocap head pose and the joint states, runs one controller step per sampling period and
publishes yaw-rate and pitch-position commands; goals come through the ``change_shape`` action.
The node class and its parts (goal life cycle, control loop, topic I/O, selection worker) live in
:mod:`snake_shape_ros.nodes.controller`.  Topics, parameters and result codes: the manual's
reference page (``doc/reference.md``).
"""

from __future__ import annotations

import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.signals import SignalHandlerOptions

from snake_shape_ros.core.precompile import load_kernels
from snake_shape_ros.nodes.controller.node import ShapeControllerNode
from snake_shape_ros.nodes.controller.selection import GIL_SWITCH_INTERVAL_S
from snake_shape_ros.ros.executor import PromptExecutor
from snake_shape_ros.ros.stop_signal import StopRequest

__all__ = ['GIL_SWITCH_INTERVAL_S', 'ShapeControllerNode', 'main']


# Bound on the callbacks still running after the safe state [s]: the goal's execute callback
# returns once the goal has ended, and no other callback waits on anything.
CALLBACK_DRAIN_TIMEOUT_S = 2.0


def main(args=None):
    """Run the ``controller`` node until Ctrl-C or SIGTERM.

    The executor is :class:`~snake_shape_ros.ros.executor.PromptExecutor` (multi-threaded), and the
    heap is frozen once the node is up (:mod:`~snake_shape_ros.nodes.controller.heap`).
    """
    # rclpy's own SIGINT handler would shut the context down before we can publish the safe
    # state; a signal sets a stop request instead (see StopRequest) and the loop cleans up.
    sys.setswitchinterval(min(sys.getswitchinterval(), GIL_SWITCH_INTERVAL_S))
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = StopRequest()
    node = None
    executor = PromptExecutor(num_threads=5)
    try:
        # Load (or, the first time, compile) the core's numba kernels before the node takes
        # goals, so that no control step of the first goal waits for the compiler.
        logger = rclpy.logging.get_logger('controller')
        load_kernels(lambda line: logger.info(line))  # one call site, one severity
        node = ShapeControllerNode()
        executor.add_node(node)
        node.settle_heap(full=True)  # the start-up heap, out of every later collection
        stop.arm()
        # Short waits, not spin(): with a paused /clock nothing would wake the wait, and the
        # stop request is checked between waits.
        while rclpy.ok() and not stop.is_set():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            if stop.is_set():
                node.get_logger().info(f'{stop.signal_name}: safe state, then stopping')
            # Safe state first (ends the goal, zero rates, wheels down), then let the callbacks
            # in flight return before their node and context go away under them.
            node.safe_stop()
            if not executor.shutdown(timeout_sec=CALLBACK_DRAIN_TIMEOUT_S):
                node.get_logger().warning(
                    f'callbacks still running {CALLBACK_DRAIN_TIMEOUT_S} s after the safe state'
                )
            node.destroy_node()
        else:
            executor.shutdown(timeout_sec=0.0)
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
