"""Recorded runs: the rosbag2 MCAP writer, the recorder node part, and the bag reader + plots CLI."""

import json
import time

import numpy as np
import pytest
import yaml
from builtin_interfaces.msg import Time
from mcap.reader import make_reader
from mcap_ros2._dynamic import generate_dynamic
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message

from snake_shape_ros import params
from snake_shape_ros.apps import plots
from snake_shape_ros.bag.reader import read_bag
from snake_shape_ros.bag.writer import McapBagWriter, message_definition, qos_yaml
from snake_shape_ros.ros.conversions import LATCHED_QOS, float64_array, joint_state, pose_stamped

ROBOT = params.load_robot()
N = ROBOT.n_joints


def _types():
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped
    from rcl_interfaces.msg import Log, ParameterEvent
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    from visualization_msgs.msg import MarkerArray

    from snake_shape_interfaces.msg import ShapeControlStatus

    return {
        'geometry_msgs/msg/PoseStamped': PoseStamped,
        'sensor_msgs/msg/JointState': JointState,
        'std_msgs/msg/Float64MultiArray': Float64MultiArray,
        'snake_shape_interfaces/msg/ShapeControlStatus': ShapeControlStatus,
        'visualization_msgs/msg/MarkerArray': MarkerArray,
        'diagnostic_msgs/msg/DiagnosticArray': DiagnosticArray,
        'rosgraph_msgs/msg/Clock': Clock,
        'rcl_interfaces/msg/Log': Log,
        'rcl_interfaces/msg/ParameterEvent': ParameterEvent,
    }


@pytest.mark.parametrize('type_name', list(_types()))
def test_definitions_of_every_recorded_type_decode_what_rclpy_serialised(type_name):
    cls = _types()[type_name]
    text = message_definition(cls)
    decoders = generate_dynamic(type_name, text)
    msg = cls()
    decoded = decoders[type_name](serialize_message(msg))
    # Every field of the message comes back under its own name.
    assert all(hasattr(decoded, name) for name in cls.get_fields_and_field_types())


def test_definition_keeps_constants_and_lists_each_nested_type_once():
    from snake_shape_interfaces.msg import ShapeControlStatus

    text = message_definition(ShapeControlStatus)
    assert 'uint8 STATE_ACTIVE=1' in text
    assert text.count('MSG: std_msgs/Header') == 1 and text.count('MSG: builtin_interfaces/Time') == 1


def test_qos_yaml_is_rosbag2_version_9():
    from rclpy.qos import qos_profile_sensor_data

    profiles = yaml.safe_load(qos_yaml([qos_profile_sensor_data, LATCHED_QOS]))
    assert profiles[0]['reliability'] == 'best_effort' and profiles[0]['depth'] == 5
    assert profiles[1]['durability'] == 'transient_local' and profiles[1]['history'] == 'keep_last'
    assert set(profiles[1]['deadline']) == {'sec', 'nsec'}


def _status(state, phase, mode, lifted, t_ns=0):
    from snake_shape_interfaces.msg import ShapeControlStatus

    msg = ShapeControlStatus(
        state=state, phase=phase, num_phases=N, mode=mode, lifted=[bool(v) for v in lifted]
    )
    msg.header.stamp = Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9)
    return msg


def _synthetic_bag(path, head_topic='/sim/head_pose_truth', goals=((1.0, 3.0),), period=0.2, head_clock_s=0):
    """A bag like the controller and bridge make: per period states, pitch, yaw, then status.

    Returns the expected rows (t, phi[0], u[0], lifted[0], phase) of every goal.
    """
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from snake_shape_interfaces.msg import ShapeControlStatus

    writer = McapBagWriter(path)
    for topic, cls in (
        (head_topic, PoseStamped),
        ('/joint_states', JointState),
        ('/pitch_position_controller/commands', Float64MultiArray),
        ('/yaw_velocity_controller/commands', Float64MultiArray),
        ('/shape_control/status', ShapeControlStatus),
    ):
        writer.add_topic(topic, f'{cls.__module__.split(".")[0]}/msg/{cls.__name__}', message_definition(cls))
    names = list(ROBOT.yaw_joint_names)
    expected = [[] for _ in goals]
    for k in range(int(5.0 / period)):
        t_ns = int(round(k * period * 1e9))
        phi = np.full(N, 0.01 * k)
        stamp = Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9)
        # The states of the period arrive after its commands (a lockstep burst): read by stamp.
        writer.write('/joint_states', t_ns + 5000, serialize_message(joint_state(stamp, names, phi)))
        head_stamp = Time(sec=t_ns // 10**9 + head_clock_s, nanosec=t_ns % 10**9)
        head = pose_stamped(head_stamp, 'world', [0.001 * k, 0.0, np.pi])
        writer.write(head_topic, t_ns + 5000 if head_clock_s == 0 else t_ns, serialize_message(head))
        active = [g for g, (a, b) in enumerate(goals) if a <= k * period < b]
        phase = 1 + k % N if active else 0
        lifted = np.zeros(N, bool)
        lifted[k % N] = bool(active)
        u = np.full(N, 0.1 * k if active else 0.0)
        writer.write(
            '/pitch_position_controller/commands',
            t_ns + 1000,
            serialize_message(float64_array(ROBOT.pitch_commands(lifted))),
        )
        writer.write('/yaw_velocity_controller/commands', t_ns + 2000, serialize_message(float64_array(u)))
        state = ShapeControlStatus.STATE_ACTIVE if active else ShapeControlStatus.STATE_IDLE
        writer.write(
            '/shape_control/status', t_ns + 3000, serialize_message(_status(state, phase, k, lifted, t_ns))
        )
        for g, (a, b) in enumerate(goals):
            if a <= k * period < b + period - 1e-9:  # the period after the goal: its zero input
                expected[g].append((k * period, phi[0], u[0], lifted[0], phase))
    writer.add_metadata('snake_shape_ros', {'target_joint_angles': json.dumps([0.5] * N)})
    writer.close()
    return expected


def test_reader_makes_one_run_log_per_goal_with_the_states_before_each_command(tmp_path):
    path = tmp_path / 'run.mcap'
    expected = _synthetic_bag(path, goals=((1.0, 2.0), (3.0, 4.0)))
    found = read_bag(path, ROBOT, time_origin=0.0)
    assert (
        found.topics['head'] == '/sim/head_pose_truth' and found.topics['status'] == '/shape_control/status'
    )
    assert len(found.runs) == 2
    for log, rows in zip(found.runs, expected, strict=True):
        data = log.arrays()
        rows = np.array(rows, dtype=float)
        # Each command at its period's time: the stamp of the status sent after it.
        np.testing.assert_allclose(data['t'], rows[:, 0], atol=1e-9)
        np.testing.assert_allclose(data['phi'][:, 0], rows[:, 1])
        np.testing.assert_allclose(data['u'][:, 0], rows[:, 2])
        # Lifted from the pitch command of the period, phase from the status after the command;
        # the period that ends the goal keeps the goal's last phase.
        np.testing.assert_array_equal(~data['grounded'][:, 0], rows[:, 3].astype(bool))
        np.testing.assert_array_equal(data['phase'][:-1], rows[:-1, 4])
        assert data['phase'][-1] == rows[-2, 4] and data['u'][-1, 0] == 0.0
        np.testing.assert_allclose(log.target, [0.5] * N)
        np.testing.assert_allclose(log.w_d, data['w'][0])


def test_reader_takes_the_mocap_head_and_refuses_a_bag_without_commands(tmp_path):
    path = tmp_path / 'robot.mcap'
    # A mocap PC whose clock is 1000 s off: its poses are placed by their receive times.
    _synthetic_bag(path, head_topic='/head_pose', head_clock_s=1000)
    found = read_bag(path, ROBOT, time_origin=0.0)
    assert found.topics['head'] == '/head_pose'
    data = found.runs[0].arrays()
    np.testing.assert_allclose(data['w'][:, 0], 0.001 * np.round(data['t'] / 0.2))
    empty = McapBagWriter(tmp_path / 'empty.mcap')
    empty.close()
    with pytest.raises(ValueError, match='yaw_velocity_controller/commands'):
        read_bag(tmp_path / 'empty.mcap', ROBOT)


def test_writer_output_is_a_rosbag2_mcap_file(tmp_path):
    path = tmp_path / 'run.mcap'
    _synthetic_bag(path)
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        assert {s.encoding for s in summary.schemas.values()} == {'ros2msg'}
        assert {c.message_encoding for c in summary.channels.values()} == {'cdr'}
        assert all('offered_qos_profiles' in c.metadata for c in summary.channels.values())
        assert summary.statistics.message_count == 5 * 25
        records = {m.name: m.metadata for m in reader.iter_metadata()}
        info = yaml.safe_load(records['rosbag2']['serialized_metadata'])['rosbag2_bagfile_information']
        assert records['rosbag2']['ROS_DISTRO'] == 'jazzy' and info['storage_identifier'] == 'mcap'
        assert info['message_count'] == 125 and len(info['topics_with_message_count']) == 5
        # Every message decodes from the file's own schemas (what Foxglove does).
        assert sum(1 for _ in reader.iter_decoded_messages()) == 125


def test_plots_cli_draws_every_goal_of_a_bag(tmp_path, capsys):
    path = tmp_path / 'run.mcap'
    _synthetic_bag(path, goals=((1.0, 2.0), (3.0, 4.0)))
    summary = tmp_path / 'fig' / 'summary.json'
    assert (
        plots.main(['--bag', str(path), '--out', str(tmp_path / 'fig'), '--csv', '--summary', str(summary)])
        == 0
    )
    info = json.loads(summary.read_text())
    assert info['messages'] == 125 and info['message_counts']['/joint_states'] == 25
    assert info['goals']['goal 2']['rows'] == 6 and info['goals']['goal 2']['final_joint_err_max_rad'] > 0
    for name in ('run_goal1_time_response.png', 'run_goal2_top_view.png', 'run_head_error.png'):
        assert (tmp_path / 'fig' / name).stat().st_size > 1000, name
    assert len(open(tmp_path / 'fig' / 'run_goal1_log.csv').readlines()) == 1 + 6
    assert plots.main(['--bag', str(tmp_path / 'missing.mcap'), '--out', str(tmp_path)]) == 2
    assert 'missing.mcap' in capsys.readouterr().err


def test_recorder_records_what_a_node_publishes_with_its_qos(tmp_path, ros_domain):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from snake_shape_interfaces.msg import ShapeControlStatus
    from snake_shape_ros.nodes.bag_recorder_node import TopicRecorder

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain)
    executor = SingleThreadedExecutor(context=context)
    talker = Node('talker', context=context)
    listener = Node('listener', context=context)
    try:
        joints = talker.create_publisher(JointState, 'joint_states', qos_profile_sensor_data)
        status = talker.create_publisher(ShapeControlStatus, 'shape_control/status', LATCHED_QOS)
        hidden = talker.create_publisher(Float64MultiArray, 'x/_hidden', 10)
        status.publish(_status(1, 2, 3, [False] * N))  # before the recorder: latched, still recorded
        for node in (talker, listener):
            executor.add_node(node)
        recorder = TopicRecorder(listener, McapBagWriter(tmp_path / 'rec.mcap'))
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and len(recorder.writer.topics) < 2:
            executor.spin_once(timeout_sec=0.05)
        for k in range(20):
            joints.publish(joint_state(Time(), list(ROBOT.yaw_joint_names), np.full(N, 0.1 * k)))
            hidden.publish(float64_array([1.0]))
            executor.spin_once(timeout_sec=0.02)
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.02)
        recorder.close()
    finally:
        executor.shutdown()
        talker.destroy_node()
        listener.destroy_node()
        rclpy.try_shutdown(context=context)
    counts = recorder.writer.message_counts()
    assert '/x/_hidden' not in counts
    assert counts['/shape_control/status'] == 1 and counts['/joint_states'] >= 15
    with open(tmp_path / 'rec.mcap', 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        channels = {c.topic: c for c in reader.get_summary().channels.values()}
        offered = yaml.safe_load(channels['/shape_control/status'].metadata['offered_qos_profiles'])
        assert offered[0]['durability'] == 'transient_local'
        assert channels['/joint_states'].metadata['topic_type_hash'].startswith('RIHS01_')
        phis = [m.position[0] for _s, c, _m, m in reader.iter_decoded_messages(topics=['/joint_states'])]
        assert np.allclose(phis, 0.1 * np.arange(20)[-len(phis) :])
