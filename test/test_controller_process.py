"""The controller as a real process: 5 Hz command rate, zeros at shutdown, the change_shape command,
and the paper's Fig. 5 shape change through node + client against the kinematic stand-in in
lockstep sim time (faster than real time)."""

import dataclasses
import math
import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from kinematic_standin import FIG5_HEAD, FIG5_PHI0, FIG5_TARGET

from snake_shape_interfaces.msg import ShapeControlStatus
from snake_shape_ros import params as P  # noqa: N812
from snake_shape_ros.core.acceptance import AcceptanceLimits, GoalEvidence, judge
from snake_shape_ros.core.controller import ShapeController
from snake_shape_ros.core.model import SnakeModel
from snake_shape_ros.core.status import ResultCode

ROBOT = P.load_robot()
GAINS = P.load_profile('experiment')
CLIENT = [sys.executable, '-m', 'snake_shape_ros.apps.change_shape_client']


NO_DEAD_ZONE = ('experiment.head_deadband_m:=0.0', 'experiment.head_deadband_rad:=0.0')
KINEMATIC_GAINS = dataclasses.replace(GAINS, head_deadband_m=0.0, head_deadband_rad=0.0)
LIMITS = AcceptanceLimits.from_params(ROBOT, KINEMATIC_GAINS)


def _start_node(processes, namespace, log_path, *params, sim_time=False):
    args = [
        sys.executable,
        '-m',
        'snake_shape_ros.nodes.controller_node',
        '--ros-args',
        '-r',
        f'__ns:={namespace}',
    ]
    if sim_time:
        # /clock is absolute: give the test a clock of its own too
        args += ['-p', 'use_sim_time:=true', '-r', f'/clock:={namespace}/clock']
    for p in params:
        args += ['-p', p]
    return processes.start(args, log_path=log_path)


def test_5hz_rate_and_zeros_at_shutdown(harness, processes, tmp_path):
    node = _start_node(processes, harness.namespace, tmp_path / 'node.log')
    h = harness.start(controller=False)
    assert h.spin(5.0, h.sensors_fresh), 'the node hears the stand-in'
    h.spin(1.0)
    assert len(h.standin.yaw_log) == 1 and np.all(h.yaw_since(0) == 0.0), 'idle: the safe state once'
    assert np.all(np.array(h.standin.pitch_log) == ROBOT.pitch_grounded_rad), 'idle: wheels down'

    h.send(FIG5_TARGET)
    moving = lambda: np.any(h.yaw_since(len(h.standin.yaw_log) - 1) != 0.0)  # noqa: E731
    lifting = lambda: np.any(np.array(h.standin.pitch_log[-1]) != ROBOT.pitch_grounded_rad)  # noqa: E731
    assert h.spin(2.0, lambda: moving() and lifting()), 'a goal moves the joints and lifts wheels'
    mark = len(h.standin.yaw_log)
    h.spin(4.0)
    stamps = [t for t, _ in h.standin.yaw_log[mark:]]
    periods = np.diff(stamps)
    assert 16 <= len(stamps) <= 22 and abs(periods.mean() - 0.2) < 0.02, periods
    os.killpg(node.pid, signal.SIGINT)
    assert node.wait(timeout=10) == 0, (tmp_path / 'node.log').read_text()
    h.spin(0.5)
    assert np.all(np.array(h.standin.yaw_log[-1][1]) == 0.0), 'the last command before exit is zero'
    assert np.all(np.array(h.standin.pitch_log[-1]) == ROBOT.pitch_grounded_rad), 'and every wheel down'


@pytest.mark.parametrize(
    ('target', 'words'),
    [('0.1,abc', "'abc' is not a number"), ('0.1,,0.2', 'comma-separated'), ('0.1,nan', 'not finite')],
)
def test_client_bad_target_exits_2(ros_domain, target, words):
    done = subprocess.run([*CLIENT, f'--target={target}'], capture_output=True, text=True, timeout=30)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], done.stderr


def test_client_ctrl_c_cancels_the_goal(harness, processes, tmp_path):
    _start_node(processes, harness.namespace, tmp_path / 'node.log', 'sensor_timeout_s:=2.0')
    h = harness.start(controller=False)
    assert h.spin(5.0, h.sensors_fresh)
    target = ','.join(str(v) for v in FIG5_TARGET)
    client = processes.start(
        [*CLIENT, '--target', target, '--ros-args', '-r', f'__ns:={h.namespace}'],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert h.spin(10.0, lambda: h.statuses and h.statuses[-1].state == ShapeControlStatus.STATE_ACTIVE)
    h.spin(1.2)
    os.killpg(client.pid, signal.SIGINT)
    out, err = client.communicate(timeout=15)
    assert client.returncode == 130, (out, err)
    assert re.search(r'phase 1/8 +mode \d+', out), out
    assert 'CANCELED (5): canceled by the client' in out, out
    assert h.spin(2.0, lambda: h.statuses[-1].last_error_code == 5)
    h.spin(0.3)
    assert np.all(np.array(h.standin.yaw_log[-1][1]) == 0.0)


def test_client_ctrl_c_while_waiting_for_the_server_exits_130(ros_domain, processes, tmp_path):
    client = processes.start(
        [*CLIENT, '--target', 'fig5_target', '--server-wait', '60', '--ros-args', '-r', '__ns:=/nobody_here'],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(3.0)  # past start-up: the client waits for the server
    started = time.monotonic()
    os.killpg(client.pid, signal.SIGINT)
    out, err = client.communicate(timeout=10)
    assert client.returncode == 130, (out, err)
    assert time.monotonic() - started < 2.0, 'the stop request is seen within a wait'
    assert 'Traceback' not in err, err


def test_sigterm_mid_goal_publishes_the_safe_state_and_exits_0(harness, processes, tmp_path):
    log = tmp_path / 'node.log'
    node = _start_node(processes, harness.namespace, log)
    h = harness.start(controller=False)
    assert h.spin(5.0, h.sensors_fresh)
    h.send(FIG5_TARGET)
    assert h.spin(5.0, lambda: any(np.any(np.array(v) != 0.0) for _, v in h.standin.yaw_log))
    started = time.monotonic()
    os.killpg(node.pid, signal.SIGTERM)
    assert node.wait(timeout=10) == 0, log.read_text()
    assert time.monotonic() - started < 5.0, log.read_text()
    h.spin(0.5)
    assert np.all(np.array(h.standin.yaw_log[-1][1]) == 0.0), 'the last command before exit is zero'
    assert np.all(np.array(h.standin.pitch_log[-1]) == ROBOT.pitch_grounded_rad), 'and every wheel down'
    assert 'Traceback' not in log.read_text()


def _core_reference():
    """The core's own kinematic simulation of Fig. 5 at the node's sampling time.

    Returns the last output, the largest head error before it [m], the final shape and the
    run's acceptance evidence from every state it passed (the plant's truth).
    """
    model = SnakeModel.from_params(ROBOT)
    controller = ShapeController(ROBOT, KINEMATIC_GAINS)
    w, phi = np.array(FIG5_HEAD), np.array(FIG5_PHI0)
    controller.start(0.0, w, phi, FIG5_TARGET, time_limit_s=-1.0)
    t, worst, outs = 0.0, 0.0, []
    for _ in range(3000):
        out = controller.step(t, w, phi)
        outs.append(out)
        if out.finished:
            evidence = GoalEvidence(
                phases_done=int(out.result) == ResultCode.SUCCESS,
                final_joint_error_rad=float(np.max(np.abs(phi - FIG5_TARGET))),
                head_position_error_max_m=max(o.head_position_error for o in outs),
                head_yaw_error_max_rad=max(o.head_yaw_error for o in outs),
                joint_limit_margin_min_rad=min(o.joint_limit_margin for o in outs),
                d_min_m=min(o.min_self_distance for o in outs),
            )
            return out, worst, phi, evidence
        worst = max(worst, out.head_position_error)
        w, phi = model.integrate(w, phi, out.u, ~out.lifted, GAINS.sampling_time_s)
        t += GAINS.sampling_time_s
    raise AssertionError('the core simulation did not finish')


def test_fig5_shape_change_through_node_and_client(harness, processes, tmp_path):
    ref, ref_worst, ref_phi, ref_evidence = _core_reference()
    assert int(ref.result) == 0, ref.message
    # The node judges what it measured; in exact lockstep that is the core run's own evidence.
    ref_code = judge(ref_evidence, LIMITS).code(ResultCode.SUCCESS)
    # The head dead zone of the experiment profile is for the real body; within it the head
    # error is left alone and its course depends on the exact step times (the node's first step
    # comes one tick after the goal starts).  Node and core are compared without it.
    # Exact lockstep needs the core's synchronous selection (the worker selects from the state
    # predicted one sample ahead, and a loaded machine decides when it is done).
    params = (*NO_DEAD_ZONE, 'selection_worker:=false')
    _start_node(processes, harness.namespace, tmp_path / 'node.log', *params, sim_time=True)
    h = harness.start(controller=False, realtime=False, sim_time=True, clock_topic='clock')
    # the goal is checked against the robot state: the node must have heard it first
    h.standin.lockstep(h.executor, GAINS.sampling_time_s, h.sensors_fresh, 100, statuses=h.statuses)
    assert h.sensors_fresh(), 'the node hears the stand-in in lockstep'
    target = ','.join(str(v) for v in FIG5_TARGET)
    client = processes.start(
        [*CLIENT, '--target', target, '--server-wait', '20', '--ros-args', '-r', f'__ns:={h.namespace}'],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    started, goal_sim_s = time.monotonic(), h.standin.sim_time_ns * 1e-9
    steps = h.standin.lockstep(
        h.executor,
        GAINS.sampling_time_s,
        lambda: client.poll() is not None,
        2000,
        statuses=h.statuses,
        state_lead_s=0.01,
    )
    wall = time.monotonic() - started
    out, err = client.communicate(timeout=10)
    log = (tmp_path / 'node.log').read_text()
    match = re.search(
        r'([A-Z_]+) \((\d+)\): .*\n  final joint error max ([\d.]+) rad, '
        r'head position error max ([\d.]+) mm, head yaw error max ([\d.]+) deg, elapsed ([\d.]+) s\n'
        r'  min self distance ([\d.]+) m, joint limit margin min ([-\d.]+) rad',
        out,
    )
    assert match, (out, err, log[-2000:])
    code = int(match.group(2))
    final, head_mm, yaw_deg, elapsed, d_min, margin = (float(v) for v in match.groups()[2:])
    # exit 0 exactly for an accepted goal
    assert client.returncode == (0 if code == ResultCode.SUCCESS else 1), (out, err, log[-2000:])
    # the code follows from the node's own figures
    figures = GoalEvidence(True, final, head_mm * 1e-3, math.radians(yaw_deg), margin, d_min)
    assert judge(figures, LIMITS).code(ResultCode.SUCCESS) == code, out
    # Ticks after the goal ended (the client still exiting) do not matter.
    stale = [
        (t, late) for t, late in h.standin.stale_ticks if t <= goal_sim_s + elapsed + GAINS.sampling_time_s
    ]
    # An older head pose differs by micrometres (the head is held); an older joint state by up
    # to u_limit * T, which can change the selected mode and the path from there on.
    stale_joints = [t for t, late in stale if 'joint_states' in late or late == 'no status']
    x0, y0, yaw = h.standin.w
    print(
        f'\nFig. 5 via node: {match.group(1)} (core alone: {ref_code.name}), final error {final:.4f} rad, '
        f'head error max {head_mm:.1f} mm / {yaw_deg:.2f} deg '
        f'(core alone {ref_worst * 1e3:.1f} mm), final head ({x0 * 1e3:.2f}, {y0 * 1e3:.2f}) mm, '
        f'elapsed {elapsed:.1f} s sim (core {ref.elapsed_s:.1f} s), {steps} steps in {wall:.1f} s wall, '
        f'ticks on an older state: {stale}'
    )
    assert abs(x0) < 0.01 and abs(y0) < 0.01 and abs(math.remainder(yaw - math.pi, 2 * math.pi)) < 0.05
    if not stale_joints:
        # exact lockstep: the node runs the core's own computation, tick for tick
        assert code == ref_code, (out, ref_evidence)
        assert abs(head_mm - ref_worst * 1e3) <= 0.1 + 0.05 * ref_worst * 1e3
        assert abs(elapsed - ref.elapsed_s) <= GAINS.sampling_time_s + 0.05
        assert np.max(np.abs(h.standin.phi - ref_phi)) < 1e-3
    else:
        # A joint state that reached the node after its tick (a loaded machine) changes the path: a
        # different mode or a relief phase (a few switching periods).  The head must then still
        # stay inside the experiment profile's dead zone, the error the real robot accepts.
        assert head_mm <= GAINS.head_deadband_m * 1e3 and math.radians(yaw_deg) <= GAINS.head_deadband_rad
        assert abs(elapsed - ref.elapsed_s) < 8 * GAINS.switching_period_s
        # The method converges joint by joint (18); earlier joints may drift, so the two runs end
        # at different shapes: the node's final error may exceed the core run's by an SCP's drift.
        ref_final = float(np.max(np.abs(ref_phi - np.asarray(FIG5_TARGET))))
        node_final = float(np.max(np.abs(h.standin.phi - np.asarray(FIG5_TARGET))))
        assert node_final <= ref_final + 0.02, (node_final, ref_final)
    assert abs(h.standin.phi[-1] - FIG5_TARGET[-1]) < GAINS.eps_p_rad
    assert h.standin.max_abs_u <= GAINS.u_limit_rad_s + 1e-12
    assert wall < 60.0, 'lockstep sim time runs faster than real time'
