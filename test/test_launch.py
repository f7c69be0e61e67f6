"""The launch files, run for real with ``ros2 launch`` from a colcon build of this checkout.

Needs ``../shared/ros-tools`` installed into the venv (``make test`` does that when the folder
exists) and colcon (requirements/dev.txt); without them these tests skip and say so.  Every
command is the one a robot-PC user types: ``ros2 launch``, ``ros2 run``, ``ros2 param``,
``ros2 service call``, ``ros2 action send_goal``.
"""

import re
import signal

import pytest
from ros_workspace import (
    REPO,
    build_workspace,
    missing_tools,
    run_cli,
    stop_launch,
    wait_for_log,
)

from snake_shape_ros import params
from snake_shape_ros.dynamixel import control_table as ct
from snake_shape_ros.tools import reference

LAUNCH_DIR = REPO / 'launch'
LAUNCH_FILES = sorted(LAUNCH_DIR.glob('*.launch.py'))
IDS = list(range(1, 9)) + list(range(11, 19))  # the emulator's servos: config/dynamixel.yaml
# A small shape change [rad], head to tail: the robustness matrix's `short` start, its tail joint
# 0.1 rad towards straight (the Fig. 5 change itself runs end to end in test_demo.py).
GOAL_INITIAL = [0.4, -0.4, 0.4, -0.4, 0.4, -0.4, 0.4, -0.4]
GOAL_TARGET = [0.4, -0.4, 0.4, -0.4, 0.4, -0.4, 0.4, -0.3]
START_TIMEOUT_S = 120.0  # a node's start on a loaded 2-core machine, kernels already cached
SIGTERM_TIMEOUT_S = 30.0  # launch's wait after SIGINT before it sends SIGTERM
GOAL_TIMEOUT_S = 200.0  # the small change takes a few seconds of sim time; lockstep 1-3x real time


def _launch_argument_table():
    """The manual's launch arguments (generated from the files' source): {file: {name: default}}."""
    return {
        launch_file: {name: default for name, (default, _) in arguments.items()}
        for launch_file, arguments in reference.launch_arguments().items()
    }


def test_launch_files_exist_and_compile():
    names = {path.name for path in LAUNCH_FILES}
    assert {'robot.launch.py', 'sim.launch.py'} <= names
    for path in LAUNCH_FILES:
        compile(path.read_text(encoding='utf-8'), str(path), 'exec')


def test_the_manual_documents_the_arguments_of_every_launch_file():
    assert set(_launch_argument_table()) == {path.name for path in LAUNCH_FILES}


@pytest.fixture(scope='module')
def workspace():
    """The colcon build (and precompile) shared by the module's tests; skips without the tools."""
    reason = missing_tools()
    if reason:
        pytest.skip(reason)
    return build_workspace()


@pytest.fixture
def default_sigint():
    """Children must get SIGINT's default action, as from a terminal, even if pytest ignores it."""
    previous = signal.getsignal(signal.SIGINT)
    if previous == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


@pytest.fixture
def ros2(workspace, ros_domain, processes, default_sigint):
    """Runs one ``ros2`` command to its end in the test's domain; returns its output.

    Every verb runs without the ros2 daemon (``--no-daemon`` where it has one): a daemon would
    outlive the test, detached from its process group.  Checked afterwards.
    """
    yield lambda *args, timeout_s=60.0: run_cli(processes, workspace, ['ros2', *args], timeout_s)
    if 'is running' in run_cli(processes, workspace, ['ros2', 'daemon', 'status']):
        run_cli(processes, workspace, ['ros2', 'daemon', 'stop'])
        pytest.fail('a ros2 command of the test started the ros2 daemon (stopped now)')


def launch(processes, workspace, log_path, *args):
    """``ros2 launch snake_shape_ros ...`` in a process group of its own, output to ``log_path``.

    Without a display, so that ``gui:=true`` shows that it reached the bridge (which then warns
    and runs headless) and no window opens on a developer's desktop.

    The nodes get ``sigterm_timeout`` (launch's own setting, 5 s by default) to end after SIGINT
    before launch escalates to SIGTERM: a clean stop is one the node makes by itself, however
    slowly a loaded machine lets it (with the machine's load average at 43 the controller took
    more than 5 s).
    """
    env = {key: value for key, value in workspace.env().items() if key != 'DISPLAY'}
    args = ['ros2', 'launch', 'snake_shape_ros', *args, f'sigterm_timeout:={SIGTERM_TIMEOUT_S:g}']
    return processes.start(args, log_path=log_path, env=env)


def test_precompile_console_script_compiles_the_installed_copy(workspace):
    installed = workspace.site_packages / 'snake_shape_ros'
    match = re.search(r'numba kernels of (\S+) ready in ([\d.]+) s', workspace.precompile_output)
    assert match, workspace.precompile_output
    assert match[1] == str(installed.resolve()), workspace.precompile_output
    assert not installed.is_relative_to(REPO / 'snake_shape_ros')


@pytest.mark.parametrize('launch_file', [path.name for path in LAUNCH_FILES])
def test_declared_launch_arguments_are_the_documented_ones(ros2, launch_file):
    shown = ros2('launch', 'snake_shape_ros', launch_file, '--show-args')
    declared = dict(re.findall(r"^\s+'(\w+)':\n(?:.*\n)*?\s+\(default: '([^']*)'\)", shown, re.M))
    assert declared == _launch_argument_table()[launch_file], shown


def test_sim_launch_runs_a_goal_from_the_cli_and_stops_on_sigint(ros2, workspace, processes, tmp_path):
    log = tmp_path / 'sim_launch.log'
    proc = launch(processes, workspace, log, 'sim.launch.py', 'lockstep:=true', 'gui:=true')
    wait_for_log(log, r'\[sim_bridge\]: sim_bridge up: .*lockstep, DIRECT', proc, START_TIMEOUT_S)
    assert 'gui: true but no DISPLAY' in log.read_text()
    wait_for_log(log, r'\[controller\]: controller ready', proc, START_TIMEOUT_S)
    assert 'Boolean value is: True' in ros2(
        'param', 'get', '--no-daemon', '--spin-time', '5', '/controller', 'use_sim_time'
    )

    angles = '[' + ', '.join(map(str, GOAL_INITIAL)) + ']'
    assert 'Set parameter successful' in ros2(
        'param', 'set', '--no-daemon', '--spin-time', '5', '/sim_bridge', 'initial_joint_angles', angles
    )
    assert 'success=True' in ros2('service', 'call', '/sim/reset', 'std_srvs/srv/Trigger')
    goal = '{target_joint_angles: [' + ', '.join(map(str, GOAL_TARGET)) + ']}'
    result = ros2(
        'action',
        'send_goal',
        '/change_shape',
        'snake_shape_interfaces/action/ChangeShape',
        goal,
        timeout_s=GOAL_TIMEOUT_S,
    )
    assert 'Goal finished with status: ' in result, result
    figures = dict(re.findall(r'^\s*(\w+): (\S+)$', result, re.M))
    # A change this small on a gentle shape is accepted on the paper's body, every guarantee held.
    assert figures['error_code'] == '0' and 'Goal finished with status: SUCCEEDED' in result, result
    profile = params.load_profile('experiment')
    # Sim time: a few control periods (the change itself took 2.0 s on the paper's body).
    assert profile.sampling_time_s <= float(figures['elapsed_s']) < 100.0, result
    assert float(figures['final_joint_error_max']) <= profile.accept_final_rad, result
    assert float(figures['head_position_error_max']) <= profile.accept_head_position_m, result
    stop_launch(proc, log)


def test_sim_launch_in_real_time_comes_up_and_stops_on_sigint(
    workspace, ros_domain, processes, default_sigint, tmp_path
):
    log = tmp_path / 'sim_realtime_launch.log'
    proc = launch(processes, workspace, log, 'sim.launch.py', 'lockstep:=false', 'gui:=false')
    wait_for_log(log, r'\[sim_bridge\]: sim_bridge up: .*real time x1, DIRECT', proc, START_TIMEOUT_S)
    wait_for_log(log, r'\[controller\]: controller ready', proc, START_TIMEOUT_S)
    assert 'gui: true' not in log.read_text()
    stop_launch(proc, log)


def test_robot_launch_drives_the_emulated_bus_and_sigint_turns_torque_off(
    emulator, ros2, workspace, processes, tmp_path
):
    # The emulator comes first, so that it is stopped last: after the launch, even on failure.
    log = tmp_path / 'robot_launch.log'
    proc = launch(
        processes, workspace, log, 'robot.launch.py', f'port:={emulator.port}', 'profile:=simulation'
    )
    wait_for_log(log, r'\[controller\]: controller ready: profile simulation', proc, START_TIMEOUT_S)
    assert 'String value is: simulation' in ros2(
        'param', 'get', '--no-daemon', '--spin-time', '5', '/controller', 'profile'
    )
    assert [emulator.get(i, ct.TORQUE_ENABLE) for i in IDS] == [1] * len(IDS)
    reads = emulator.count(0x82)  # SYNC_READ: the driver's state loop is running
    output = ros2(
        'topic',
        'echo',
        '--once',
        '--no-daemon',
        '--qos-reliability',
        'best_effort',  # sensor-data QoS; the type is given, so no discovery race
        '/joint_states',
        'sensor_msgs/msg/JointState',
        timeout_s=60.0,
    )
    assert 'yaw_joint_1' in output and 'pitch_joint_8' in output, output
    assert emulator.count(0x82) > reads

    stop_launch(proc, log)
    assert [emulator.get(i, ct.TORQUE_ENABLE) for i in IDS] == [0] * len(IDS)
