"""``change_shape`` exits non-zero whenever the goal did not end SUCCEEDED with code SUCCESS (issue 10).

A server that fails inside its execute callback answers ABORTED with a default result (code 0 =
SUCCESS, no message); the client once printed ``SUCCESS (0)`` and exited 0 for it.
"""

import subprocess
import sys

import pytest
import rclpy
from action_msgs.msg import GoalStatus
from controller_harness import unique_namespace
from rclpy.action import ActionServer
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from snake_shape_interfaces.action import ChangeShape
from snake_shape_ros.apps.change_shape_client import EXIT_FAILED, EXIT_OK, exit_status
from snake_shape_ros.ros.spin_thread import SpinThread

R = ChangeShape.Result


@pytest.mark.parametrize(
    ('status', 'code', 'exit_code'),
    [
        (GoalStatus.STATUS_SUCCEEDED, R.SUCCESS, EXIT_OK),
        (GoalStatus.STATUS_ABORTED, R.SUCCESS, EXIT_FAILED),  # a default result
        (GoalStatus.STATUS_SUCCEEDED, R.TIMEOUT, EXIT_FAILED),
        (GoalStatus.STATUS_ABORTED, R.TIMEOUT, EXIT_FAILED),
        (GoalStatus.STATUS_CANCELED, R.CANCELED, EXIT_FAILED),
        (GoalStatus.STATUS_UNKNOWN, R.SUCCESS, EXIT_FAILED),
    ],
)
def test_exit_status(status, code, exit_code):
    assert exit_status(status, R(error_code=code)) == exit_code


class FakeServer(Node):
    """A change_shape server whose execute callback ends every goal the way the test says."""

    def __init__(self, context, namespace, ending):
        super().__init__('fake_controller', context=context, namespace=namespace)
        self.ending = ending
        self.server = ActionServer(self, ChangeShape, 'change_shape', self._execute)

    def _execute(self, handle):
        if self.ending == 'crash':
            raise ValueError('Logger severity cannot be changed between calls.')
        handle.succeed()
        return R(error_code=R.SUCCESS, message='target shape reached')


@pytest.mark.parametrize(('ending', 'exit_code'), [('crash', EXIT_FAILED), ('success', EXIT_OK)])
def test_client_process_exit_code(ros_domain, ending, exit_code):
    namespace = unique_namespace()
    context = rclpy.Context()
    rclpy.init(context=context)
    node = FakeServer(context, namespace, ending)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    thread = SpinThread(executor)
    try:
        done = subprocess.run(
            [
                sys.executable,
                '-m',
                'snake_shape_ros.apps.change_shape_client',
                '--target=0,0,0,0,0,0,0,0',
                '--server-wait',
                '20',
                '--ros-args',
                '-r',
                f'__ns:={namespace}',
            ],
            capture_output=True,
            text=True,
            timeout=60,
        )
    finally:
        thread.stop()
        node.server.destroy()
        node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=context)
    assert done.returncode == exit_code, (done.stdout, done.stderr)
    if ending == 'crash':
        assert 'ended ABORTED without a result' in done.stderr, done.stderr
