"""The core controller on the pybullet plant in one process, no ROS: where a final joint error comes from.

Usage::

    python -m snake_shape_ros.tools.plant_run [--realism hardware] [--overrides field=value,...]
        [--gains field=value,...] [--pair fig5] [--seed 0] [--stop-phase K] [--robot FILE]
        [--selection-worker] [--out FILE.json]

A diagnostic, not the matrix: :class:`~snake_shape_ros.core.controller.ShapeController` steps
every sampling period on :class:`~sim_bridge.plant.PybulletPlant` (the realism profile's servo,
bus and floor models), with the head pose from the profile's mocap emulator and the joint
angles from its joint-state channel, as the nodes would see them; the mode selection runs inside
the step (the node runs it one sample ahead in a worker; ``--selection-worker`` does so too), so
a run is repeatable but not the node's run.  ``--gains`` replaces fields of the controller profile (e.g.
``head_deadband_rad=1.0`` turns the head yaw feedback off), ``--overrides`` fields of the
realism profile.

It prints, per phase, what the joints that earlier phases finished did: their measured change,
the part the controller commanded (the sum of ``u dt``, the head feedback at work) and the
head's yaw change (ground truth); the rest of a finished joint's change is slip.  It also
prints how far the head moved in one sampling period (ground truth), grouped by the longest run
of adjacent lifted wheel pairs of the mode in force (``max_lifted_run`` of the profile).
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from snake_shape_ros import params
from snake_shape_ros.apps import cli
from snake_shape_ros.core import geometry, modes

HEAD_POSE = (0.0, 0.0, math.pi)


def _replace_gains(gains, text: str):
    """Return ``gains`` with the ``field=value,...`` of ``text`` replaced (typed as the field)."""
    changes = {}
    for item in filter(None, (part.strip() for part in text.split(','))):
        name, _, value = item.partition('=')
        if not hasattr(gains, name):
            raise ValueError(f'no controller field {name!r}')
        kind = type(getattr(gains, name))
        changes[name] = value.lower() in ('1', 'true') if kind is bool else kind(value)
    return dataclasses.replace(gains, **changes)


def run(
    pair: str = 'fig5',
    realism: str = 'hardware',
    overrides: str = '',
    gains_text: str = '',
    seed: int = 0,
    stop_phase: int = 0,
    profile: str = 'experiment',
    robot_file: str | None = None,
    robot_fields: dict | None = None,
    selection_worker: bool = False,
) -> dict:
    """Run one shape change; return the summary and the per-phase table (see the module docstring).

    ``robot_fields`` replaces fields of the robot file's parameters (e.g. ``lift_clearance_m``).
    ``selection_worker``: select in a worker thread one sample ahead, from the predicted state,
    as the controller node does.
    """
    from sim_bridge.mocap import MocapEmulator, MocapSettings
    from sim_bridge.plant import PybulletPlant, yaw_from_quaternion
    from sim_bridge.realism import load_realism
    from sim_bridge.servo_model import JointStateChannel
    from snake_shape_ros.apps.robustness import shape_pairs
    from snake_shape_ros.core.controller import ShapeController
    from snake_shape_ros.core.posture import PostureModel

    robot = params.load_robot(robot_file)
    if robot_fields:
        robot = dataclasses.replace(robot, **robot_fields)
    settings = load_realism(realism, None, overrides)
    gains = _replace_gains(params.load_profile(profile), gains_text)
    initial, target = (np.asarray(v, dtype=float) for v in shape_pairs(robot)[pair])
    plant = PybulletPlant(robot, realism=settings, initial_head_pose=HEAD_POSE, initial_joint_angles=initial)
    mocap = MocapEmulator(
        MocapSettings(
            rate_hz=settings.mocap_rate_hz or 120.0,
            position_noise_m=settings.mocap_position_noise_m,
            yaw_noise_rad=settings.mocap_yaw_noise_rad,
            latency_s=settings.mocap_latency_s,
            latency_jitter_s=settings.mocap_latency_jitter_s,
            dropout_probability=settings.mocap_dropout_probability,
            seed=seed,
        )
    )
    channel = JointStateChannel(settings, 100.0)
    w, phi = np.array(HEAD_POSE), initial.copy()
    limit_margin = math.inf  # the smallest phi_limit - |phi_i| of the truth, every physics step

    def advance(steps: int):
        nonlocal w, phi, limit_margin
        for _ in range(steps):
            plant.step_once()
            margin = robot.phi_limit_rad - np.abs(plant.read_state().yaw_position).max()
            limit_margin = min(limit_margin, float(margin))
            for frame in mocap.due(plant.time_ns, plant.head_pose_3d):
                w = np.array([frame.position[0], frame.position[1], yaw_from_quaternion(frame.quaternion)])
            for state in channel.due(plant.time_ns, plant.read_state):
                phi = state.yaw_position

    controller = None
    try:
        advance(round(0.2 * plant.physics.rate_hz))  # the first mocap frames and joint states
        controller = ShapeController(robot, gains)
        if selection_worker:
            controller.selection_worker = ThreadPoolExecutor(max_workers=1)
        postures = PostureModel(robot)
        controller.start(plant.time_s, w, phi, target, w_desired=np.array(HEAD_POSE))
        steps = round(gains.sampling_time_s * plant.physics.rate_hz)
        rows = []
        while True:
            out = controller.step(plant.time_s, w, phi)
            # The mode's posture, as the controller node sends it (an infeasible one never: the
            # last stays).
            posture = postures.posture(out.lifted, phi)
            if posture.feasible:
                plant.command_pitch_positions(posture.pitch_rad, plant.time_s)
            plant.command_yaw_velocities(out.u, plant.time_s)
            rows.append(
                (out.main_phase, plant.head_pose(), plant.read_state().yaw_position, out.u.copy(), out)
            )
            if out.finished or (stop_phase and out.main_phase >= stop_phase):
                break
            advance(steps)
        final_phi = plant.read_state().yaw_position
    finally:
        plant.close()
        if controller is not None and controller.selection_worker is not None:
            controller.selection_worker.shutdown(wait=True)
    truth = np.array([r[1] for r in rows])
    yaw = np.unwrap(truth[:, 2])
    true_phi = np.array([r[2] for r in rows])
    u = np.array([r[3] for r in rows])
    phases = np.array([r[0] for r in rows])
    dt = gains.sampling_time_s
    table = []
    for phase in range(2, robot.n_joints + 1):
        k = np.flatnonzero(phases == phase)
        if not k.size:
            continue
        end = min(k[-1] + 1, len(rows) - 1)
        table.append(
            {
                'phase': phase,
                'duration_s': float(len(k) * dt),
                'finished_change_mrad': np.round(
                    1e3 * (true_phi[end, : phase - 1] - true_phi[k[0], : phase - 1]), 1
                ).tolist(),
                'finished_commanded_mrad': np.round(1e3 * dt * u[k, : phase - 1].sum(axis=0), 1).tolist(),
                'head_yaw_change_mrad': round(float(1e3 * (yaw[end] - yaw[k[0]])), 1),
            }
        )
    # The head's yaw over the samples in which no finished joint was commanded (slip only):
    # the samples that begin with a new lift pattern, and the others.
    lifted = np.array([r[4].lifted for r in rows])
    changed = np.r_[False, np.any(lifted[1:] != lifted[:-1], axis=1)][:-1]
    still = np.array(
        [phases[k] >= 2 and np.abs(u[k, : phases[k] - 1]).max() < 1e-9 for k in range(len(rows) - 1)]
    )
    turn = np.diff(yaw)
    head_steps = head_steps_by_lifted_run(truth[:, :2], lifted)
    last = rows[-1][4]
    guard = [i for i, r in enumerate(rows) if r[4].shape_guard]
    return {
        'pair': pair,
        'realism': realism,
        'overrides': overrides,
        'gains': gains_text,
        'seed': seed,
        'selection_worker': selection_worker,
        'reposed_selections': int(last.reposed_selections),
        'posture_reselections': int(last.posture_reselections),
        'result': last.result.name if last.result is not None else 'STOPPED',
        'elapsed_s': float(last.elapsed_s),
        'head_pos_err_max_m': float(np.hypot(truth[:, 0] - HEAD_POSE[0], truth[:, 1] - HEAD_POSE[1]).max()),
        'head_yaw_err_max_rad': float(np.abs(geometry.wrap_angle(truth[:, 2] - HEAD_POSE[2])).max()),
        'final_joint_err_rad': (final_phi - target).tolist(),
        'final_joint_err_max_rad': float(np.abs(final_phi - target).max()),
        'joint_limit_margin_min_rad': limit_margin,
        'shape_guard_on_s': float(guard[0] * dt) if guard else None,
        'phases': table,
        'slip_yaw_at_lift_changes_mrad': float(1e3 * turn[still & changed].sum()) if len(turn) else 0.0,
        'slip_yaw_elsewhere_mrad': float(1e3 * turn[still & ~changed].sum()) if len(turn) else 0.0,
        'head_step_by_lifted_run': head_steps,
    }


def head_steps_by_lifted_run(head_xy, lifted) -> dict:
    """Group the head's motion per sampling period by the longest lifted run of the mode in force.

    Parameters
    ----------
    head_xy : numpy.ndarray, shape (T, 2)
        Head position at the samples [m].
    lifted : numpy.ndarray of bool, shape (T, n)
        The lift pattern applied from each sample to the next.

    Returns
    -------
    dict
        ``{run length (str): {'samples', 'max_mm', 'median_mm'}}``, the step from sample k to
        k + 1 counted under the pattern of sample k.
    """
    steps = 1e3 * np.hypot(*np.diff(head_xy, axis=0).T)
    runs = np.array([modes.longest_lifted_run(row) for row in lifted[:-1]], dtype=int)
    return {
        str(run): {
            'samples': int((runs == run).sum()),
            'max_mm': round(float(steps[runs == run].max()), 2),
            'median_mm': round(float(np.median(steps[runs == run])), 3),
        }
        for run in sorted(set(runs.tolist()))
    }


def build_parser() -> cli.ArgumentParser:
    """Command-line options."""
    parser = cli.ArgumentParser(prog='plant_run', description=__doc__.split('\n\n')[0])
    parser.add_argument(
        '--pair', default='fig5', help='a pair of the robustness matrix (fig5, short, sec5f_k, ...)'
    )
    parser.add_argument('--realism', default='hardware', help='realism profile (config/realism.yaml)')
    parser.add_argument('--overrides', default='', help='realism fields, "field=value,..."')
    parser.add_argument('--gains', default='', help='controller profile fields, "field=value,..."')
    parser.add_argument('--profile', default='experiment', choices=params.PROFILES)
    parser.add_argument('--seed', type=int, default=0, help='mocap noise seed')
    parser.add_argument('--robot', default=None, help='robot file (default: config/robot.yaml)')
    parser.add_argument(
        '--stop-phase', type=int, default=0, help='stop when this main phase starts (0: the end)'
    )
    parser.add_argument(
        '--selection-worker',
        action='store_true',
        help='select one sample ahead in a worker thread, as the controller node does',
    )
    parser.add_argument('--out', default='', help='JSON file of the summary and the per-phase table')
    return parser


def main(args=None) -> int:
    """Run once; print the summary and the per-phase table."""
    options = build_parser().parse_args(args)
    try:
        summary = run(
            options.pair,
            options.realism,
            options.overrides,
            options.gains,
            options.seed,
            options.stop_phase,
            options.profile,
            options.robot,
            selection_worker=options.selection_worker,
        )
    except (ValueError, KeyError) as exc:
        print(f'plant_run: {exc}', file=sys.stderr)
        return 2
    s = summary
    print(
        f'{s["result"]} after {s["elapsed_s"]:.1f} s: head {1e3 * s["head_pos_err_max_m"]:.1f} mm / '
        f'{s["head_yaw_err_max_rad"]:.3f} rad, final joint error {s["final_joint_err_max_rad"]:.4f} rad '
        f'{np.round(1e3 * np.array(s["final_joint_err_rad"]), 1).tolist()} mrad, shape guard on at '
        f'{s["shape_guard_on_s"]} s'
    )
    print(
        f'head yaw, no finished joint commanded: {s["slip_yaw_at_lift_changes_mrad"]:.1f} mrad in the '
        f'samples that begin with a new lift pattern, {s["slip_yaw_elsewhere_mrad"]:.1f} mrad in the others'
    )
    print(
        'head step per sample by the longest lifted run of the mode: '
        + ', '.join(
            f'{run}: {v["samples"]} samples, max {v["max_mm"]:.2f} mm'
            for run, v in s['head_step_by_lifted_run'].items()
        )
    )
    print('phase | s | finished joints: change [mrad] | of it commanded [mrad] | head yaw change [mrad]')
    for row in summary['phases']:
        print(
            f'{row["phase"]} | {row["duration_s"]:.1f} | {row["finished_change_mrad"]} | '
            f'{row["finished_commanded_mrad"]} | {row["head_yaw_change_mrad"]}'
        )
    if options.out:
        Path(options.out).parent.mkdir(parents=True, exist_ok=True)
        Path(options.out).write_text(json.dumps(summary, indent=1), encoding='utf-8')
    return 0


if __name__ == '__main__':
    sys.exit(main())
