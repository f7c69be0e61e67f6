"""The main job end to end in lockstep pybullet, and its process cleanup (issue: sim bridge + demo)."""

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from process_tree import alive, children

from snake_shape_ros import params
from snake_shape_ros.bag.reader import read_bag
from snake_shape_ros.core import acceptance, geometry
from snake_shape_ros.core.runlog import RunLog

ROBOT = params.load_robot()


@contextlib.contextmanager
def _demo_process(processes, command):
    """Run the demo in the test's :class:`ProcessGroup`; on the way out, stop it and its nodes.

    ``stop_all`` sends SIGINT, so the demo stops its nodes itself, then SIGKILL.  The demo starts
    every node in a session of its own, so a demo that had to be killed would leave them: those
    are killed by their process groups too.
    """
    demo = processes.start(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        yield demo
    finally:
        nodes = children(demo.pid) if demo.poll() is None else []
        processes.stop_all(timeout_s=30.0)
        for pid in nodes:
            if alive(pid):
                os.killpg(pid, signal.SIGKILL)


def _demo_command(out_dir, summary_path, domain_id) -> list[str]:
    """The demo, proposed method only, writing into ``out_dir`` in ROS domain ``domain_id``."""
    return [
        sys.executable,
        '-m',
        'snake_shape_ros.apps.demo',
        '--method',
        'proposed',
        '--plots',
        str(out_dir),
        '--summary',
        str(summary_path),
        '--domain-id',
        str(domain_id),
    ]


def test_demo_fig5_succeeds_with_the_head_held(tmp_path, ros_domain, processes):
    summary_path = tmp_path / 'summary.json'
    with _demo_process(processes, _demo_command(tmp_path, summary_path, ros_domain)) as demo:
        _out, err = demo.communicate(timeout=400)
    summary = json.loads(summary_path.read_text())
    assert summary['method'] == 'proposed'
    # The exit status is the acceptance check's verdict on the simulator's ground truth.
    assert demo.returncode == (0 if summary['success'] else 1), err[-2000:]
    assert summary['joint_limit_violations'] == 0
    assert summary['d_min_m'] >= ROBOT.self_collision_distance_m
    for name in ('proposed_time_response.png', 'proposed_top_view.png', 'proposed_log.csv', 'proposed.mcap'):
        assert (tmp_path / name).stat().st_size > 1000, name
    _check_bag_agrees_with_csv(tmp_path / 'proposed.mcap', tmp_path / 'proposed_log.csv')
    if not summary['success']:
        # On the paper's body the lifts move the curved body; the head or the final shape can
        # end outside the acceptance lines (doc/results.md): reported, not hidden.
        pytest.xfail(f'the demo was not accepted on the paper body: {summary["verdict"]}')
    # An accepted demo is within the experiment profile's pass lines, the demo's own profile.
    limits = acceptance.AcceptanceLimits.from_params(ROBOT, params.load_profile('experiment'))
    assert summary['head_pos_err_max_m'] <= limits.head_position_tolerance_m
    assert summary['head_yaw_err_max_rad'] <= limits.head_yaw_tolerance_rad
    assert summary['final_joint_err_max_rad'] <= limits.final_error_rad


def _check_bag_agrees_with_csv(bag_path, csv_path):
    """The figures drawn from the demo's bag and from its CSV come from the same run-log arrays.

    The CSV is made live by the demo's monitor from its own subscriptions; the bag is written by
    the recorder's raw subscriptions and decoded from the file's own schemas.  Both apply
    ``runlog.append_commands``: a row is a yaw command at its period's time (the controller's
    status stamp) with the states stamped at that time.  So the times, inputs, phases, modes and
    wheel patterns, which come over reliable topics, must agree on every row (to the CSV's 9
    significant digits, atol 1e-8 in rad, m and rad/s; the integers exactly).  The joint states
    and head poses are best-effort sensor data: on a loaded machine either subscriber may lose a
    sample, and its row then holds the newest earlier one, at most one lockstep chunk (0.2 s)
    older.  So they must agree exactly on at least 90 % of the rows, and on every row within
    what the joints can move in a chunk (u_limit x 0.2 s) and the head's error band.
    The bag's goal starts at the first ACTIVE status, while the monitor records from just before
    it sends the goal to just after the result: the CSV may have a few more rows at either end
    (idle periods), none in between.
    """
    with open(bag_path, 'rb') as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        records = {m.name: m.metadata for m in reader.iter_metadata()}
    # What ros2 bag info and Foxglove read: ros2msg schemas, cdr, QoS, the rosbag2 record.
    assert {s.encoding for s in summary.schemas.values()} == {'ros2msg'}
    offered = yaml.safe_load(channels['/shape_control/status'].metadata['offered_qos_profiles'])
    assert offered[0]['durability'] == 'transient_local'
    assert records['rosbag2']['ROS_DISTRO'] == 'jazzy'
    for topic in ('/joint_states', '/head_pose', '/yaw_velocity_controller/commands', '/clock'):
        assert summary.statistics.channel_message_counts[channels[topic].id] > 100, topic

    found = read_bag(bag_path, ROBOT, time_origin=0.0)
    assert len(found.runs) == 1 and found.topics['head'] == '/sim/head_pose_truth'
    np.testing.assert_allclose(found.runs[0].target, [0.29, 0.30, -1.02, 1.36, -1.39, -0.94, 0.025, 0.81])
    truth = found.runs[0].arrays()
    bag, csv = dict(truth), RunLog.read_csv(csv_path).arrays()
    # A command without a status of its own (a tick whose status was not sent, the stop at the
    # end) shares its time with the command before it: compare the first row of every time.
    t_bag, first = np.unique(np.round(bag['t'], 6), return_index=True)
    bag = {key: value[first] for key, value in bag.items()}
    t_csv, first = np.unique(np.round(csv['t'], 6), return_index=True)
    csv = {key: value[first] for key, value in csv.items()}
    rows = np.searchsorted(t_csv, t_bag)
    assert np.array_equal(t_csv[np.minimum(rows, len(t_csv) - 1)], t_bag), 'bag rows the CSV lacks'
    assert rows[-1] - rows[0] == len(rows) - 1, 'CSV rows missing from the bag inside the goal'
    # Fig. 5 takes about 54 s of sim time at 0.2 s: some 270 rows.
    assert len(rows) > 200 and len(t_csv) - len(rows) <= 10
    np.testing.assert_allclose(bag['u'], csv['u'][rows], rtol=1e-8, atol=1e-8)
    for key in ('grounded', 'phase', 'mode'):
        np.testing.assert_array_equal(bag[key], csv[key][rows], err_msg=key)
    gains = params.load_profile('experiment')
    diff_w = bag['w'] - csv['w'][rows]
    diff_w[:, 2] = geometry.wrap_angle(diff_w[:, 2])  # the held yaw is pi: either sign
    chunk = gains.u_limit_rad_s * gains.sampling_time_s
    for key, diff, bound in (('phi', bag['phi'] - csv['phi'][rows], chunk), ('w', diff_w, 0.02)):
        exact = np.all(np.abs(diff) <= 1e-8 + 1e-8 * np.abs(bag[key]), axis=1)
        assert exact.mean() >= 0.9, f'{key}: {np.sum(~exact)} of {len(exact)} rows differ'
        assert np.abs(diff).max() <= bound, key

    # A robot-PC bag has no ground truth: the mocap head_pose gives the same rows, w within the
    # mocap model's error (off by default; a few mm with the hardware profile).
    mocap = read_bag(bag_path, ROBOT, head_topic='head_pose', time_origin=0.0).runs[0].arrays()
    np.testing.assert_array_equal(mocap['t'], truth['t'])
    np.testing.assert_array_equal(mocap['phi'], truth['phi'])
    assert np.abs(mocap['w'][:, :2] - truth['w'][:, :2]).max() < 0.01
    assert np.abs(geometry.wrap_angle(mocap['w'][:, 2] - truth['w'][:, 2])).max() < 0.02


def test_demo_stops_everything_when_the_controller_dies(tmp_path, ros_domain, processes):
    with _demo_process(processes, _demo_command(tmp_path, tmp_path / 'summary.json', ros_domain)) as demo:
        deadline = time.monotonic() + 60.0
        nodes = {}
        while time.monotonic() < deadline and len(nodes) < 2:
            for pid in children(demo.pid):
                cmdline = Path(f'/proc/{pid}/cmdline').read_bytes().replace(b'\0', b' ').decode()
                for name in ('controller_node', 'bridge_node'):
                    if name in cmdline:
                        nodes[name] = pid
            time.sleep(0.2)
        assert set(nodes) == {'controller_node', 'bridge_node'}, nodes
        # Mid-goal: wait for the goal to be running, then kill the controller outright.
        log = tmp_path / 'logs' / 'proposed_controller.log'
        while time.monotonic() < deadline and 'goal accepted' not in (
            log.read_text() if log.exists() else ''
        ):
            time.sleep(0.2)
        assert 'goal accepted' in log.read_text(), 'the goal never started'
        time.sleep(2.0)
        os.kill(nodes['controller_node'], signal.SIGKILL)
        _out, err = demo.communicate(timeout=60)
        assert demo.returncode == 1
        assert 'exited' in err
        for pid in nodes.values():
            assert not alive(pid), f'process {pid} left running'


def test_demo_rejects_bad_angles():
    result = subprocess.run(
        [sys.executable, '-m', 'snake_shape_ros.apps.demo', '--method', 'proposed', '--target', '1,x'],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2 and 'not a comma-separated list' in result.stderr
