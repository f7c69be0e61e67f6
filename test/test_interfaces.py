"""Foundation: the core stays ROS-free, and the package's own ChangeShape action round-trips."""

import subprocess
import sys
import time
from pathlib import Path

import rclpy
from rclpy.action import ActionClient, ActionServer
from rclpy.executors import MultiThreadedExecutor

from snake_shape_interfaces.action import ChangeShape
from snake_shape_interfaces.msg import ShapeControlStatus
from snake_shape_ros.ros.spin_thread import SpinThread, wait_for

REPO = Path(__file__).resolve().parent.parent

# Every module of core/ (found, so that a new one cannot be missed), and the ROS-free tools.
CORE_MODULES = [
    'snake_shape_ros.params',
    'snake_shape_ros.core.runlog',
    'snake_shape_ros.robot_interface',
    *sorted(
        f'snake_shape_ros.core.{path.stem}' for path in (REPO / 'snake_shape_ros' / 'core').glob('[!_]*.py')
    ),
    'snake_shape_ros.apps.simulate',
    'snake_shape_ros.apps.benchmark',
]

# Runs with -I -S: no site-packages, so no ROS; numpy, scipy and yaml come from the venv's
# site-packages copied onto sys.path by hand, with every ROS package hidden.
PROBE = """
import importlib, sys
sys.path[:0] = [{repo!r}]
site = {site!r}
import importlib.abc
class HideRos(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        top = name.split('.')[0]
        if top in ('rclpy', 'rosidl_runtime_py', 'ament_index_python') or top.endswith('_msgs') \\
                or top.startswith('snake_shape_interfaces') or top == 'pybullet':
            raise ImportError('ROS is hidden from the core: ' + name)
        return None
sys.meta_path.insert(0, HideRos())
sys.path.append(site)
for module in {modules!r}:
    importlib.import_module(module)
loaded = sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'pybullet') or m.endswith('_msgs'))
print('ROS-LOADED:' + ','.join(loaded))
"""


def test_core_imports_without_ros():
    site = next(p for p in sys.path if p.endswith('site-packages'))
    code = PROBE.format(repo=str(REPO), site=site, modules=CORE_MODULES)
    result = subprocess.run(
        [sys.executable, '-I', '-S', '-c', code], capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == 'ROS-LOADED:', result.stdout


def test_core_sources_name_no_ros():
    for path in (REPO / 'snake_shape_ros' / 'core').glob('*.py'):
        text = path.read_text(encoding='utf-8')
        assert 'import rclpy' not in text and 'from rclpy' not in text, path


def test_change_shape_action_round_trip(ros_domain):
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('round_trip', context=context)
    executor = MultiThreadedExecutor(context=context)
    received = {}

    def execute(goal_handle):
        received['target'] = list(goal_handle.request.target_joint_angles)
        feedback = ChangeShape.Feedback(phase=2, num_phases=3, lifted=[False, True, False])
        goal_handle.publish_feedback(feedback)
        time.sleep(0.2)
        goal_handle.succeed()
        return ChangeShape.Result(error_code=ChangeShape.Result.SUCCESS, message='done', elapsed_s=1.5)

    server = ActionServer(node, ChangeShape, 'change_shape', execute)
    client = ActionClient(node, ChangeShape, 'change_shape')
    executor.add_node(node)
    spinner = SpinThread(executor)
    feedback = []
    try:
        assert client.wait_for_server(timeout_sec=10.0)
        goal = ChangeShape.Goal(target_joint_angles=[0.1, -0.2, 0.3], time_limit_s=5.0)
        # action calls on the spinning thread: see SpinThread.call (rclpy#1123)
        on_feedback = lambda m: feedback.append(m.feedback)  # noqa: E731
        future = spinner.call(lambda: client.send_goal_async(goal, feedback_callback=on_feedback), 10.0)
        handle = wait_for(future, 10.0, 'no goal response')
        assert handle.accepted
        result = wait_for(spinner.call(handle.get_result_async, 10.0), 10.0, 'no result').result
    finally:
        spinner.stop()
        executor.shutdown()
        server.destroy()
        client.destroy()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    assert received['target'] == [0.1, -0.2, 0.3]
    assert result.error_code == ChangeShape.Result.SUCCESS and result.message == 'done'
    assert result.elapsed_s == 1.5
    assert feedback and feedback[0].phase == 2 and list(feedback[0].lifted) == [False, True, False]


def test_result_codes_match_the_core():
    from snake_shape_ros.core.status import ResultCode

    for code in ResultCode:
        assert getattr(ChangeShape.Result, code.name) == code.value
    assert ShapeControlStatus.STATE_ACTIVE == 1
