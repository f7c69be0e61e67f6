"""``change_shape``: send one ChangeShape goal to the controller, show progress, print the result.

Usage::

    change_shape --target NAME|a1,...,an [--head x,y,yaw] [--timeout S] [--server-wait S] [--ros-args ...]
    change_shape --list

``--target`` is a shape of ``config/shapes.yaml`` by name (``--list`` prints them) or the
target yaw-joint angles [rad], head to tail; the goal carries the angles.  Lists may start
with a negative value as written (``--target -0.5,...``).  ``--head`` drives the head
to a pose [m, m, rad] in the mocap frame instead of holding the measured one.  ``--timeout``
is the goal's time limit [s] (the controller stops the robot and ends with TIMEOUT); without
it the node's ``default_time_limit_s`` applies.  Ctrl-C cancels the goal and waits for the
CANCELED result.

Exit status: 0 only for an accepted goal: it ended SUCCEEDED with code SUCCESS, which the
controller gives only when every guarantee held (phases done, final error within
``accept_final_rad``, head within ``accept_head_position_m`` / ``accept_head_yaw_rad``, no joint
past its limit, d_min >= d_s); 1 any other end: a failure of the controller (INVALID_GOAL,
DEADLOCK, TIMEOUT, SENSOR_TIMEOUT, CANCELED by another client, PREEMPTED, HARDWARE_FAULT), a
broken guarantee (HEAD_NOT_HELD, FINAL_SHAPE_MISSED, JOINT_LIMIT_PASSED, SELF_DISTANCE_BROKEN),
or an ABORTED status that carries a default result (code 0 and no message); 2 bad arguments;
3 no action server, the goal was rejected or no result arrived; 130 interrupted (the goal was
canceled).  SIGTERM cancels as Ctrl-C does.
"""

from __future__ import annotations

import math
import sys
import time

import rclpy
from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from snake_shape_interfaces.action import ChangeShape
from snake_shape_ros import shapes
from snake_shape_ros.apps import cli
from snake_shape_ros.core.status import code_name
from snake_shape_ros.params import ParameterError
from snake_shape_ros.ros.stop_signal import StopRequest

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_NO_SERVER, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
STATUS_NAMES = {
    GoalStatus.STATUS_SUCCEEDED: 'SUCCEEDED',
    GoalStatus.STATUS_CANCELED: 'CANCELED',
    GoalStatus.STATUS_ABORTED: 'ABORTED',
}


class UsageError(ValueError):
    """A command-line value that cannot be used."""


def build_parser() -> cli.ArgumentParser:
    """Return the argument parser of ``change_shape``."""
    parser = cli.ArgumentParser(prog='change_shape', description=__doc__.splitlines()[0])
    what = parser.add_mutually_exclusive_group(required=True)
    cli.add_shape_option(what, '--target', 'target shape, head to tail')
    what.add_argument('--list', action='store_true', help='print the named shapes and exit')
    parser.add_argument(
        '--head',
        type=cli.float_list(3),
        metavar='X,Y,YAW',
        help='head pose [m, m, rad] to drive to (default: hold)',
    )
    parser.add_argument('--timeout', type=float, default=0.0, help='goal time limit [s] (0: node default)')
    parser.add_argument('--server-wait', type=float, default=5.0, help='wait this long for the server [s]')
    parser.add_argument('--action', default='change_shape', help='action name (relative, remappable)')
    return parser


def make_goal(args) -> ChangeShape.Goal:
    """Build the goal from parsed arguments.

    Raises
    ------
    UsageError
        On a bad ``--timeout``.
    """
    goal = ChangeShape.Goal()
    goal.target_joint_angles = [float(v) for v in args.target]
    if args.head is not None:
        goal.head_x, goal.head_y, goal.head_yaw = args.head
        goal.use_head_pose = True
    if not math.isfinite(args.timeout) or args.timeout < 0.0:
        raise UsageError(f'--timeout: {args.timeout} must be a finite number >= 0')
    goal.time_limit_s = float(args.timeout)
    return goal


def format_feedback(fb) -> str:
    """One progress line: phase, mode, head errors, elapsed time."""
    lifted = ''.join('L' if v else 'G' for v in fb.lifted)
    return (
        f'phase {fb.phase}/{fb.num_phases}  mode {fb.mode} [{lifted}]  scp error {fb.scp_error:+.3f} rad  '
        f'head error {fb.head_position_error * 1e3:.1f} mm {math.degrees(fb.head_yaw_error):+.2f} deg  '
        f't {fb.elapsed_s:.1f} s'
    )


def format_result(result) -> str:
    """Return the result text: code name, message and the numbers."""
    name = code_name(result.error_code)
    return (
        f'{name} ({result.error_code}): {result.message}\n'
        f'  final joint error max {result.final_joint_error_max:.4f} rad, head position error max '
        f'{result.head_position_error_max * 1e3:.1f} mm, head yaw error max '
        f'{math.degrees(result.head_yaw_error_max):.2f} deg, elapsed {result.elapsed_s:.1f} s\n'
        f'  min self distance {result.min_self_distance:.4f} m, joint limit margin min '
        f'{result.joint_limit_margin_min:.4f} rad'
    )


class _Progress:
    """Feedback printer: one rewritten line on a terminal, one line a second otherwise."""

    def __init__(self, stream):
        self.stream = stream
        self.tty = stream.isatty()
        self.last = 0.0
        self.open_line = False

    def __call__(self, feedback_msg):
        line = format_feedback(feedback_msg.feedback)
        if self.tty:
            self.stream.write('\r\033[K' + line)
            self.open_line = True
        elif time.monotonic() - self.last >= 1.0:
            self.stream.write(line + '\n')
            self.last = time.monotonic()
        self.stream.flush()

    def end_line(self):
        if self.open_line:
            self.stream.write('\n')
            self.open_line = False


def exit_status(status: int, result) -> int:
    """EXIT_OK only for an accepted goal (SUCCEEDED with code SUCCESS); else EXIT_FAILED.

    A server that fails inside its execute callback answers ABORTED with a default result
    (code 0 = SUCCESS, no message): that is a failure, and it is said so.
    """
    if status == GoalStatus.STATUS_SUCCEEDED and result.error_code == ChangeShape.Result.SUCCESS:
        return EXIT_OK
    if result.error_code == ChangeShape.Result.SUCCESS:
        name = STATUS_NAMES.get(status, f'status {status}')
        print(f'change_shape: the goal ended {name} without a result from the controller', file=sys.stderr)
    return EXIT_FAILED


# Granularity of the waits [s]: a stop request is seen within one of them.
_WAIT_S = 0.1
# How long a stopped client waits for the goal's acceptance, its cancel and its result [s].
_CANCEL_WAIT_S = 5.0


def _spin_until_done(node, future, stop=None, timeout_s=None) -> bool:
    """Spin until ``future`` is done (True), ``stop`` is set or ``timeout_s`` passed (False)."""
    deadline = None if timeout_s is None else time.monotonic() + timeout_s
    while not future.done():
        if _stopped(stop):
            return False
        rclpy.spin_once(node, timeout_sec=_WAIT_S)
        if deadline is not None and time.monotonic() > deadline:
            return future.done()
    return True


def _stopped(stop) -> bool:
    return stop is not None and stop.is_set()


def _wait_for_server(client, timeout_s: float, stop=None) -> bool:
    """Wait up to ``timeout_s`` for the action server; False on timeout or a stop request."""
    deadline = time.monotonic() + timeout_s
    while not client.server_is_ready():
        if _stopped(stop) or time.monotonic() > deadline:
            return False
        time.sleep(_WAIT_S)
    return True


def _cancel(node, send, progress) -> int:
    """Cancel the goal of ``send`` (once accepted) and print the result it ends with."""
    progress.end_line()
    if not _spin_until_done(node, send, timeout_s=_CANCEL_WAIT_S) or not send.result().accepted:
        return EXIT_INTERRUPTED
    handle = send.result()
    print('change_shape: canceling the goal', file=sys.stderr)
    _spin_until_done(node, handle.cancel_goal_async(), timeout_s=_CANCEL_WAIT_S)
    result_future = handle.get_result_async()
    if _spin_until_done(node, result_future, timeout_s=_CANCEL_WAIT_S):
        print(format_result(result_future.result().result))
    else:
        print('change_shape: no result after the cancel request', file=sys.stderr)
    return EXIT_INTERRUPTED


def run(argv: list[str], stop: StopRequest | None = None) -> int:
    """Parse ``argv`` (ROS arguments removed), send the goal and return the exit status.

    ``stop``: the stop request that cancels the goal (None: nothing stops it but its end).
    """
    args = build_parser().parse_args(argv)
    if args.list:
        try:
            print(shapes.listing(shapes.package_shapes()))
        except ParameterError as exc:
            print(f'change_shape: {exc}', file=sys.stderr)
            return EXIT_USAGE
        return EXIT_OK
    try:
        goal = make_goal(args)
    except UsageError as exc:
        print(f'change_shape: {exc}', file=sys.stderr)
        return EXIT_USAGE
    node = Node('change_shape_client')
    client = ActionClient(node, ChangeShape, args.action)
    progress = _Progress(sys.stdout)
    try:
        if not _wait_for_server(client, args.server_wait, stop):
            if _stopped(stop):
                return EXIT_INTERRUPTED
            print(
                f'change_shape: no action server {node.resolve_topic_name(args.action)} '
                f'after {args.server_wait} s',
                file=sys.stderr,
            )
            return EXIT_NO_SERVER
        send = client.send_goal_async(goal, feedback_callback=progress)
        if not _spin_until_done(node, send, stop):
            return _cancel(node, send, progress)
        handle = send.result()
        if not handle.accepted:
            print('change_shape: the controller rejected the goal (shutting down?)', file=sys.stderr)
            return EXIT_NO_SERVER
        result_future = handle.get_result_async()
        if not _spin_until_done(node, result_future, stop):
            return _cancel(node, send, progress)
        progress.end_line()
        response = result_future.result()
        print(format_result(response.result))
        return exit_status(response.status, response.result)
    finally:
        client.destroy()
        node.destroy_node()


def main(args=None):
    """Console entry point ``change_shape``."""
    argv = sys.argv if args is None else args
    # Ctrl-C must be seen while the context still works, to cancel: a stop request, not
    # rclpy's handler (which shuts the context down) nor an exception raised inside rclpy.
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    stop = StopRequest()
    stop.arm()
    try:
        code = run(remove_ros_args(argv)[1:], stop)
    finally:
        rclpy.try_shutdown()
    sys.exit(code)


if __name__ == '__main__':
    main()
