"""``change_shape`` exits 0 only for an accepted goal: SUCCEEDED with code SUCCESS.

Any other end exits 1: the controller's failures, the codes of a broken guarantee (HEAD_NOT_HELD,
FINAL_SHAPE_MISSED, JOINT_LIMIT_PASSED, SELF_DISTANCE_BROKEN), and a server that fails inside its
execute callback, which answers ABORTED with a default result (code 0 = SUCCESS, no message).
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
        (GoalStatus.STATUS_ABORTED, R.HEAD_NOT_HELD, EXIT_FAILED),
        (GoalStatus.STATUS_ABORTED, R.FINAL_SHAPE_MISSED, EXIT_FAILED),
        (GoalStatus.STATUS_ABORTED, R.JOINT_LIMIT_PASSED, EXIT_FAILED),
        (GoalStatus.STATUS_ABORTED, R.SELF_DISTANCE_BROKEN, EXIT_FAILED),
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
        if self.ending == 'head_not_held':
            handle.abort()
            return R(
                error_code=R.HEAD_NOT_HELD,
                message='not accepted: head moved 15.0 mm > 10.0 mm; the controller: target shape reached',
                head_position_error_max=0.015,
                min_self_distance=0.25,
                joint_limit_margin_min=0.3,
            )
        handle.succeed()
        return R(error_code=R.SUCCESS, message='target shape reached', min_self_distance=0.25)


@pytest.mark.parametrize(
    ('ending', 'exit_code'), [('crash', EXIT_FAILED), ('success', EXIT_OK), ('head_not_held', EXIT_FAILED)]
)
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
    if ending == 'head_not_held':
        assert 'HEAD_NOT_HELD (8): not accepted: head moved 15.0 mm' in done.stdout, done.stdout
        assert 'head position error max 15.0 mm' in done.stdout, done.stdout
        assert 'min self distance 0.2500 m, joint limit margin min 0.3000 rad' in done.stdout, done.stdout
