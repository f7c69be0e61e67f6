r"""The main job: a simulated shape change with the pybullet bridge and the controller node.

Usage::

    python -m snake_shape_ros.apps.demo [--initial NAME|a1,...,an] [--target NAME|b1,...,bn]
        [--method proposed|naive|both] [--summary FILE.json] [--plots DIR]

It starts ``sim_bridge`` (pybullet, lockstep) and ``controller`` (sim time) as processes of its
own, sends the paper's Fig. 5 goal through the ``change_shape`` action, shows progress
(phase k/n, mode, head error, elapsed time), and writes plots: Fig. 5-style time responses and
Fig. 7(b)-style top views, plus a head-error comparison when both methods run.  The head error
is measured from the simulator's ground truth.  A ``bag_recorder`` process records every topic of
each run to ``<plots>/<method>.mcap`` (rosbag2 format; ``--no-record`` leaves it out).
``launch`` is not installable here, so the demo starts and always stops the processes itself, on
success, failure or Ctrl-C.

Each run is judged from the bridge's truth (:func:`snake_shape_ros.core.acceptance.judge` with
the profile's pass lines): the head from ``sim/head_pose_truth``, the joints (limits,
self-distance, final shape) from ``sim/joint_states_truth`` (the plant's angles, not the encoder
counts the controller reads), the phases from the node's result code.  ``success`` is the
verdict (for ``naive``, which does not hold the head by design, every guarantee but the head's);
``result`` the code it gives, ``node_result`` the node's own, ``broken`` the guarantees that
broke.

Exit status: 0 when every run was accepted, 1 otherwise (a failed goal, a node that died, a
time limit), 2 for bad angles, 130 on Ctrl-C.
"""

from __future__ import annotations

import json
import math
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np

from snake_shape_ros import params
from snake_shape_ros.apps import cli
from snake_shape_ros.apps.processes import ProcessGroup
from snake_shape_ros.core import acceptance, geometry
from snake_shape_ros.core.model import SnakeModel
from snake_shape_ros.ros.spin_thread import SpinThread, wait_for
from snake_shape_ros.tools import provenance

HEAD_POSE = [0.0, 0.0, math.pi]  # the paper's w_d (Table I)
DEFAULT_DOMAIN_ID = 73
RECORDER_NODE = 'bag_recorder'
RECORDED_FOR_FIGURES = (
    'joint_states',
    'sim/head_pose_truth',
    'yaw_velocity_controller/commands',
    'shape_control/status',
)


def node_environment(domain_id: int) -> dict:
    """Return the environment of the demo's processes: DDS on loopback, a ROS domain of its own."""
    env = dict(os.environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['PYTHONUNBUFFERED'] = '1'
    return env


def _list_arg(values) -> str:
    return '[' + ','.join(f'{float(v):.6f}' for v in values) + ']'


def run_method(
    method: str,
    initial,
    target,
    robot,
    options,
    domain_id: int,
    lockstep: bool = True,
    bridge_params=(),
    controller_params=(),
) -> tuple[dict, object]:
    """Run one shape change in a fresh bridge and controller; returns its summary and RunLog.

    ``lockstep`` False runs the bridge in real time; ``bridge_params`` are more ``name:=value``
    parameters of the bridge (the robustness matrix's conditions), ``controller_params`` of the
    controller.
    """
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from snake_shape_interfaces.action import ChangeShape
    from snake_shape_ros.nodes.demo_monitor_node import DemoMonitor

    env = node_environment(domain_id)
    logs = Path(options.plots) / 'logs'
    logs.mkdir(parents=True, exist_ok=True)
    processes = ProcessGroup()
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    executor = SingleThreadedExecutor(context=context)
    monitor = DemoMonitor(robot, context=context)
    executor.add_node(monitor)
    spinner = SpinThread(executor)
    started = time.monotonic()
    try:
        bridge_args = [
            f'lockstep:={str(lockstep).lower()}',
            f'initial_joint_angles:={_list_arg(initial)}',
            f'initial_head_pose:={_list_arg(HEAD_POSE)}',
            f'realism:={options.realism}',
            *bridge_params,
        ]
        controller_args = [
            'use_sim_time:=true',
            f'method:={method}',
            f'profile:={options.profile}',
            *controller_params,
        ]
        recorder = _recorder_command(method, initial, target, options)
        if recorder is not None:
            processes.start(recorder, log_path=logs / f'{method}_bag_recorder.log', env=env)
        for module, name, ros_params in (
            ('sim_bridge.bridge_node', 'sim_bridge', bridge_args),
            ('snake_shape_ros.nodes.controller_node', 'controller', controller_args),
        ):
            args = [sys.executable, '-m', module, '--ros-args']
            for value in ros_params:
                args += ['-p', value]
            processes.start(args, log_path=logs / f'{method}_{name}.log', env=env)
        if not monitor.client.wait_for_server(timeout_sec=options.startup_timeout):
            raise RuntimeError(
                f'the controller did not offer change_shape within {options.startup_timeout:.0f} s '
                f'(see {logs})'
            )
        deadline = time.monotonic() + options.startup_timeout
        while not monitor.state_ready() or (recorder is not None and not _recording(monitor)):
            if time.monotonic() > deadline:
                raise RuntimeError(
                    f'no fresh ground truth and joint states from sim_bridge, here and at the '
                    f'controller, or no recorder, within {options.startup_timeout:.0f} s (see {logs})'
                )
            time.sleep(0.05)

        goal = ChangeShape.Goal()
        goal.target_joint_angles = [float(v) for v in target]
        goal.time_limit_s = float(options.time_limit)
        monitor.start_recording(target)
        future = spinner.call(
            lambda: monitor.client.send_goal_async(goal, feedback_callback=monitor.on_feedback),
            options.startup_timeout,
        )
        handle = wait_for(future, options.startup_timeout, 'the controller did not answer the goal')
        if not handle.accepted:  # it accepts every goal but while shutting down
            raise RuntimeError('the controller rejected the goal')
        result_future = spinner.call(handle.get_result_async, options.startup_timeout)
        last_print = 0.0
        while not result_future.done() and time.monotonic() - started < options.wall_limit:
            dead = [proc for proc in processes.procs if proc.poll() is not None]
            if dead:
                raise RuntimeError(
                    f'{method}: a node exited with code {dead[0].returncode} '
                    f'({" ".join(dead[0].args[1:3])}); see {logs}'
                )
            if time.monotonic() - last_print > 0.5:
                last_print = time.monotonic()
                _progress(method, monitor, robot)
            time.sleep(0.05)
        monitor.stop_recording()
        print(file=sys.stderr)
        if result_future.done():
            result = result_future.result().result
        else:
            spinner.call(handle.cancel_goal_async, options.startup_timeout)
            result = ChangeShape.Result(
                error_code=ChangeShape.Result.TIMEOUT,
                message=f'demo: no result within {options.wall_limit:.0f} s of wall time',
            )
            with monitor.lock:
                result.elapsed_s = float(monitor.feedback.elapsed_s) if monitor.feedback else 0.0
        limits = acceptance.AcceptanceLimits.from_params(robot, params.load_profile(options.profile))
        summary = summarise(method, result, monitor, robot, target, time.monotonic() - started, limits)
        return summary, monitor.log
    finally:
        processes.stop_all()
        spinner.stop()
        executor.shutdown()
        monitor.destroy_node()
        rclpy.try_shutdown(context=context)


def _recorder_command(method: str, initial, target, options) -> list[str] | None:
    """Return the recorder process of a run: every topic to ``<plots>/<method>.mcap``, sim time."""
    if options.no_record:
        return None
    goal = {
        'method': method,
        'profile': options.profile,
        'initial_joint_angles': json.dumps([float(v) for v in initial]),
        'target_joint_angles': json.dumps([float(v) for v in target]),
    }
    out = Path(options.plots) / f'{method}.mcap'
    recorder = [
        sys.executable,
        '-m',
        'snake_shape_ros.nodes.bag_recorder_node',
        '--out',
        str(out),
        '--use-sim-time',
    ]
    return recorder + ['--metadata', 'snake_shape_ros', json.dumps(goal)]


def _recording(monitor) -> bool:
    """Tell whether the recorder subscribes to the topics the run's figures are drawn from."""
    return all(
        any(info.node_name == RECORDER_NODE for info in monitor.get_subscriptions_info_by_topic(topic))
        for topic in RECORDED_FOR_FIGURES
    )


def _progress(method: str, monitor, robot) -> None:
    with monitor.lock:
        feedback, truth, w_d = monitor.feedback, monitor.truth, monitor.log.w_d
    if feedback is None or truth is None:
        return
    head = 1e3 * math.hypot(truth[0] - w_d[0], truth[1] - w_d[1])
    lifted = ''.join('L' if up else 'G' for up in feedback.lifted)
    print(
        f'\r{method:8s} phase {feedback.phase}/{feedback.num_phases}  mode {feedback.mode:3d} {lifted}  '
        f'head {head:6.2f} mm  yaw {1e3 * abs(geometry.wrap_angle(truth[2] - w_d[2])):6.2f} mrad  '
        f't {feedback.elapsed_s:6.1f} s',
        end='',
        file=sys.stderr,
        flush=True,
    )


def judge_run(method: str, summary: dict, limits: acceptance.AcceptanceLimits) -> dict:
    """Judge a run's summary; return the keys ``success``, ``result``, ``broken``, ``verdict``.

    ``naive`` is judged on every guarantee but the head's (it does not hold the head).
    """
    from snake_shape_ros.core.status import ResultCode

    verdict = acceptance.judge(acceptance.evidence_from_figures(summary), limits)
    broken = [b for b in verdict.broken if not (method == 'naive' and b == 'head')]
    node_code = ResultCode(summary['node_code']) if 'node_code' in summary else ResultCode.SUCCESS
    if not broken:
        code = ResultCode.SUCCESS
    elif acceptance.phases_done(node_code):  # then 'phases' held: the first broken one has a code
        code = acceptance.BROKEN_CODE[broken[0]]
    else:
        code = node_code
    return {'success': not broken, 'result': code.name, 'broken': broken, 'verdict': verdict.message}


def summarise(method: str, result, monitor, robot, target, wall_s: float, limits=None) -> dict:
    """Compute the summary keys, with the head errors from the simulator's ground truth.

    ``limits`` (:class:`~snake_shape_ros.core.acceptance.AcceptanceLimits`) default to the
    ``experiment`` profile's.
    """
    from snake_shape_interfaces.action import ChangeShape

    truth = np.array(monitor.truth_samples) if monitor.truth_samples else np.zeros((0, 3))
    # The plant's true angles; the joint_states the controller read when no truth arrived.
    samples = monitor.phi_true_samples or monitor.phi_samples
    phis = np.array(samples) if samples else np.zeros((0, robot.n_joints))
    w_d = monitor.log.w_d
    model = SnakeModel.from_params(robot)
    pos = np.hypot(truth[:, 0] - w_d[0], truth[:, 1] - w_d[1]) if len(truth) else np.array([np.nan])
    yaw = np.abs(geometry.wrap_angle(truth[:, 2] - w_d[2])) if len(truth) else np.array([np.nan])
    # The self-distance does not depend on the head pose.
    d_min = (
        geometry.min_self_distance(model.link_centres(np.zeros((len(phis), 3)), phis))
        if len(phis)
        else [np.nan]
    )
    codes = {v: k for k, v in vars(ChangeShape.Result).items() if k.isupper() and isinstance(v, int)}
    last = monitor.phi_true if monitor.phi_true_samples else monitor.phi
    final = last if last is not None else np.full(robot.n_joints, np.nan)
    if limits is None:
        limits = acceptance.AcceptanceLimits.from_params(robot, params.load_profile('experiment'))
    summary = {
        'method': method,
        'node_result': codes.get(result.error_code, str(result.error_code)),
        'node_code': int(result.error_code),
        'phases_done': acceptance.phases_done(result.error_code),
        'message': result.message,
        'elapsed_s': float(result.elapsed_s),
        'head_pos_err_max_m': float(np.max(pos)),
        'head_yaw_err_max_rad': float(np.max(yaw)),
        'final_joint_err_max_rad': float(np.max(np.abs(final - np.asarray(target)))),
        'joint_limit_violations': int(np.sum(np.abs(phis).max(axis=-1) > robot.phi_limit_rad))
        if len(phis)
        else 0,
        'joint_limit_margin_min_rad': float(robot.phi_limit_rad - np.abs(phis).max())
        if len(phis)
        else math.nan,
        'd_min_m': float(np.min(d_min)),
        'wheel_slip_peak_m_s': float(monitor.wheel_slip[1]) if monitor.wheel_slip else float('nan'),
        'wheel_slip_m': float(monitor.wheel_slip[2]) if monitor.wheel_slip else float('nan'),
        'wall_s': wall_s,
        **lift_summary(monitor, robot),
    }
    summary.update(judge_run(method, summary, limits))
    return summary


def lift_summary(monitor, robot) -> dict:
    """Mode fidelity (:func:`sim_bridge.fidelity.mode_fidelity`) and the pitch torque peaks of the goal."""
    from sim_bridge.fidelity import mode_fidelity

    periods = monitor.mode_periods
    if periods:
        times, lifted, touching = (np.array(column) for column in zip(*periods, strict=True))
        fidelity = mode_fidelity(times, lifted, touching, robot.lift_time_s())
    else:
        fidelity = mode_fidelity(
            np.zeros(0), np.zeros((0, robot.n_joints)), np.zeros((0, robot.n_joints)), 0.0
        )
    peaks = monitor.pitch_torque_peak
    peaks = np.full(robot.n_joints, np.nan) if peaks is None else peaks
    return {
        'mode_fidelity': fidelity['fraction'],
        'mode_periods_compared': fidelity['compared'],
        'mode_mismatches': fidelity['mismatches'],
        'pitch_torque_peaks_nm': [float(v) for v in peaks],
        'pitch_torque_peak_nm': float(np.max(peaks)) if np.all(np.isfinite(peaks)) else float('nan'),
    }


def build_parser() -> cli.ArgumentParser:
    """Command-line options."""
    parser = cli.ArgumentParser(prog='demo', description=__doc__.split('\n\n')[0])
    cli.add_shape_option(parser, '--initial', 'start shape (default fig5_initial)', default='fig5_initial')
    cli.add_shape_option(parser, '--target', 'target shape (default fig5_target)', default='fig5_target')
    parser.add_argument(
        '--method',
        default='both',
        choices=('proposed', 'naive', 'both'),
        help="the paper's method, the Fig. 7(a) baseline, or both one after the other",
    )
    parser.add_argument(
        '--profile', default='experiment', choices=params.PROFILES, help='controller gain profile'
    )
    parser.add_argument(
        '--realism',
        default='ideal',
        help='realism profile of the simulated hardware (config/realism.yaml): ideal | hardware',
    )
    parser.add_argument('--summary', default='out/demo/summary.json', help='JSON summary')
    parser.add_argument('--plots', default='out/demo', help='folder for the plots and process logs')
    parser.add_argument('--time-limit', type=float, default=300.0, help='goal time limit [s of sim time]')
    parser.add_argument('--wall-limit', type=float, default=170.0, help='wall time limit of one run [s]')
    parser.add_argument('--startup-timeout', type=float, default=30.0, help='wait for the nodes [s]')
    parser.add_argument(
        '--no-record', action='store_true', help='do not record the runs to <plots>/<method>.mcap'
    )
    parser.add_argument(
        '--domain-id', type=int, default=int(os.environ.get('ROS_DOMAIN_ID', DEFAULT_DOMAIN_ID))
    )
    return parser


def main(args=None) -> int:
    """Run the demo; see the module docstring."""
    options = build_parser().parse_args(args)
    robot = params.load_robot()
    from snake_shape_ros.core.controller import check_shape
    from snake_shape_ros.core.status import GoalError

    try:  # refuse bad shapes here, before any process starts
        model = SnakeModel.from_params(robot)
        initial = check_shape(robot, model, options.initial, '--initial').tolist()
        target = check_shape(robot, model, options.target, '--target').tolist()
    except GoalError as exc:
        print(f'demo: bad input: {exc.message}', file=sys.stderr)
        return 2
    methods = ['proposed', 'naive'] if options.method == 'both' else [options.method]
    # SIGTERM ends the demo like Ctrl-C, so the finally blocks stop every process.
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    from snake_shape_ros.apps import plots

    Path(options.plots).mkdir(parents=True, exist_ok=True)
    # Fill the numba cache here, before any node starts: a cold compile (~25 s) inside the
    # controller would hold back its change_shape server; the node's own call then only loads.
    from snake_shape_ros.core.precompile import precompile

    precompile()
    summaries, logs = {}, {}
    try:
        for offset, method in enumerate(methods):
            summary, log = run_method(method, initial, target, robot, options, options.domain_id + offset)
            summaries[method], logs[method] = summary, log
            print(
                f'{method}: {summary["result"]}: {summary["message"]}; elapsed {summary["elapsed_s"]:.1f} s, '
                f'head error max {1e3 * summary["head_pos_err_max_m"]:.1f} mm / '
                f'{summary["head_yaw_err_max_rad"]:.3f} rad, final joint error max '
                f'{summary["final_joint_err_max_rad"]:.3f} rad, d_min {summary["d_min_m"]:.3f} m, '
                f'wall {summary["wall_s"]:.0f} s' + ('' if summary['success'] else f'; {summary["verdict"]}')
            )
            if len(log.t) > 1:
                log.write_csv(Path(options.plots) / f'{method}_log.csv')
                plots.plot_run(
                    log,
                    robot,
                    Path(options.plots) / f'{method}_time_response.png',
                    title=f'{method} (pybullet, ground truth)',
                )
                plots.plot_top_view(log, robot, Path(options.plots) / f'{method}_top_view.png')
    except KeyboardInterrupt:
        print('\ndemo: interrupted; every process was stopped', file=sys.stderr)
        return 130
    except (RuntimeError, TimeoutError) as exc:
        print(f'\ndemo: {exc}', file=sys.stderr)
        return 1
    if len(logs) > 1:
        plots.plot_comparison(logs, robot, Path(options.plots) / 'head_error_comparison.png')
    out = {**summaries[methods[0]], 'runs': summaries} if len(methods) > 1 else dict(summaries[methods[0]])
    out['provenance'] = provenance.collect(__spec__.name, args)
    Path(options.summary).parent.mkdir(parents=True, exist_ok=True)
    Path(options.summary).write_text(json.dumps(out, indent=1), encoding='utf-8')
    print(f'summary: {options.summary}; plots: {options.plots}', file=sys.stderr)
    return 0 if all(s['success'] for s in summaries.values()) else 1


if __name__ == '__main__':
    sys.exit(main())
