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
``final_tolerance_rad``, head within ``accept_head_position_m`` / ``accept_head_yaw_rad``, no joint
past its limit, d_min >= d_s); 1 any other end: a failure of the controller (INVALID_GOAL,
DEADLOCK, TIMEOUT, SENSOR_TIMEOUT, CANCELED by another client, PREEMPTED, HARDWARE_FAULT), a
broken guarantee (HEAD_NOT_HELD, FINAL_SHAPE_MISSED, JOINT_LIMIT_PASSED, SELF_DISTANCE_BROKEN),
or an ABORTED status that carries a default result (code 0 and no message); 2 bad arguments;
3 no action server, the goal was rejected or no result arrived; 130 interrupted (the goal was
canceled).
"""

from __future__ import annotations

import math
import signal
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


def _spin_until_done(node, future, timeout_s=None):
    deadline = None if timeout_s is None else time.monotonic() + timeout_s
    while not future.done():
        rclpy.spin_once(node, timeout_sec=0.1)
        if deadline is not None and time.monotonic() > deadline:
            return False
    return True


def run(argv: list[str]) -> int:
    """Parse ``argv`` (ROS arguments removed), send the goal and return the exit status."""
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
    handle = None
    try:
        if not client.wait_for_server(timeout_sec=args.server_wait):
            print(
                f'change_shape: no action server {node.resolve_topic_name(args.action)} '
                f'after {args.server_wait} s',
                file=sys.stderr,
            )
            return EXIT_NO_SERVER
        send = client.send_goal_async(goal, feedback_callback=progress)
        _spin_until_done(node, send)
        handle = send.result()
        if not handle.accepted:
            print('change_shape: the controller rejected the goal (shutting down?)', file=sys.stderr)
            return EXIT_NO_SERVER
        result_future = handle.get_result_async()
        _spin_until_done(node, result_future)
        progress.end_line()
        response = result_future.result()
        print(format_result(response.result))
        return exit_status(response.status, response.result)
    except KeyboardInterrupt:
        progress.end_line()
        if handle is None or not handle.accepted:
            return EXIT_INTERRUPTED
        print('change_shape: canceling the goal', file=sys.stderr)
        cancel = handle.cancel_goal_async()
        _spin_until_done(node, cancel, 5.0)
        result_future = handle.get_result_async()
        if _spin_until_done(node, result_future, 5.0):
            print(format_result(result_future.result().result))
        else:
            print('change_shape: no result after the cancel request', file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        client.destroy()
        node.destroy_node()


def main(args=None):
    """Console entry point ``change_shape``."""
    argv = sys.argv if args is None else args
    # Ctrl-C must reach us as KeyboardInterrupt while the context still works, to cancel.
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, signal.default_int_handler)  # also when started with SIGINT ignored
    try:
        code = run(remove_ros_args(argv)[1:])
    except KeyboardInterrupt:
        code = EXIT_INTERRUPTED
    finally:
        rclpy.try_shutdown()
    sys.exit(code)


if __name__ == '__main__':
    main()
