"""The robustness matrix: shape changes through the pybullet bridge and the controller node, per condition.

Usage::

    python -m snake_shape_ros.apps.robustness [--quick | --full] [--jobs 2] [--out FILE.json]
        [--conditions a,b] [--pairs a,b] [--repeat N] [--domain-id K]

Each run is one ``demo`` run (:func:`snake_shape_ros.apps.demo.run_method`: ``sim_bridge`` and
``controller`` as processes of their own, the goal through ``change_shape``, head errors from the
simulator's ground truth), in a worker process with a ROS domain of its own (``K + slot``).

Conditions (realism profiles of ``config/realism.yaml``):

- ``ideal``: every model off (the demo's default);
- ``hardware``: the MX-106 servos on a 1 Mbit/s bus, optical mocap, a real floor;
- ``x2_<factor>``: ``hardware`` with one group of ``factors`` doubled (quantization, velocity
  loop, latency, lift speed, mocap, rolling resistance);
- ``low_friction``: ``hardware`` on a floor with friction 0.5;
- ``real_time``: ``hardware`` with the bridge paced by the wall clock instead of lockstep.

Every condition runs the paper's body (pitch joints at the wheel axles; ``config/realism.yaml``).

Pairs: ``fig5`` (the paper's Fig. 5 goal); ``sec5_k``, trial k of the Section V benchmark
(:func:`snake_shape_ros.apps.benchmark.draw_shapes`, seed 0: uniform in +-phi_limit, no self-collision);
``sec5f_k``, the same draw with each joint's change capped at 0.3 rad (fast); ``short``, a small
change (the ``--quick`` CI subset and the doubled conditions).

The default plan (15 runs, about 1100 s of sim time): ``ideal``, ``hardware`` and ``real_time``
on ``fig5``; every ``x2_*`` and ``low_friction`` on ``short``; ``hardware`` on every ``sec5f_k``.
Scheduling: the real-time runs go first, one at a time with nothing else of the matrix beside
them (their physics must keep up with the wall clock); then the lockstep runs, whose results
do not depend on the machine's speed, ``--jobs`` at a time, longest first.
``--full`` runs every condition on ``fig5`` and every ``sec5_k`` (72 runs, hours).  ``--quick``:
``ideal`` and ``hardware`` on ``short`` (the CI subset).  ``--pairs`` / ``--conditions`` run the
product of the ones named.

Each row is judged twice from the bridge's truth with :func:`snake_shape_ros.core.acceptance.judge`:
``success`` on the profile's pass lines (the demo's verdict: ``accept_head_position_m``,
``accept_head_yaw_rad``, ``accept_final_rad``), ``targets met`` on the matrix's own (head within
1 cm and 0.02 rad, final joint error <= 0.02 rad, and the lift's targets below); both ask the
phases done, no joint past its limit and d_min >= d_s.

Writes the JSON table (one row per run; the summary per condition with the spread over pairs
and repeats) and a plot beside it, and prints a Markdown table.  Progress: one line per run.
Exit status: 0 when every ``ideal`` and ``hardware`` run (lockstep and real time) met the
targets (head within 1 cm and 0.02 rad, final joint error <= 0.02 rad; the wheels on the floor
as the mode commands in >= 99 % of the control periods outside a lift's transition, every pitch
torque peak <= 80 % of the stall torque), 1 otherwise; every
doubled condition only has to end with a clear result code.  2 for bad options.
"""

from __future__ import annotations

import concurrent.futures
import io
import json
import multiprocessing
import os
import platform
import signal
import sys
import time
from pathlib import Path

import numpy as np

from snake_shape_ros import params
from snake_shape_ros.apps import cli
from snake_shape_ros.core import acceptance
from snake_shape_ros.tools import provenance

FIG5 = 'fig5'
SHORT_PAIR = ([0.4, -0.4, 0.4, -0.4, 0.4, -0.4, 0.4, -0.4], [0.3, -0.3, 0.3, -0.3, 0.3, -0.3, 0.3, -0.3])
SECTION5_TRIALS = (0, 1, 2, 3, 4)
# The default plan's Section V pairs (``sec5f_k``): trial k's draw with each joint's change
# capped at this [rad], so that a run takes 51-117 s of sim time instead of 87-225 s.
FAST_CHANGE_RAD = 0.3
LOW_FRICTION = 0.5
# The issue's targets for the ideal and hardware conditions.
TARGET_HEAD_M = 0.01
TARGET_YAW_RAD = 0.02
TARGET_FINAL_RAD = 0.02
# The lift's targets: share of the control periods outside a lift's transition whose wheels on
# the floor match the mode (sim_bridge.fidelity), and the pitch torque peak per stall torque.
TARGET_MODE_FIDELITY = 0.99
TARGET_PITCH_TORQUE_FRACTION = 0.8
# A head that left by more than this is a runaway, whatever the result code says [m].
RUNAWAY_HEAD_M = 0.2
# Result of a run that the matrix stopped at --wall-limit (a slow machine, not the controller).
WALL_LIMIT = 'WALL_LIMIT'
METRICS = (
    'head_pos_err_max_m',
    'head_yaw_err_max_rad',
    'final_joint_err_max_rad',
    'd_min_m',
    'wheel_slip_m',
    'mode_fidelity',
    'pitch_torque_peak_nm',
)


def shape_pairs(robot) -> dict:
    """Every named pair: ``{name: (initial, target)}``."""
    from snake_shape_ros.apps.benchmark import draw_shapes
    from snake_shape_ros.shapes import get_shape

    fig5 = (list(get_shape('fig5_initial').angles), list(get_shape('fig5_target').angles))
    pairs = {FIG5: fig5, 'short': SHORT_PAIR}
    for k in SECTION5_TRIALS:
        initial, target = draw_shapes(0, k, robot)
        pairs[f'sec5_{k}'] = (np.round(initial, 4).tolist(), np.round(target, 4).tolist())
    for k in SECTION5_TRIALS:
        initial, target = draw_shapes(0, k, robot)
        near = initial + np.clip(target - initial, -FAST_CHANGE_RAD, FAST_CHANGE_RAD)
        pairs[f'sec5f_{k}'] = (np.round(initial, 4).tolist(), np.round(near, 4).tolist())
    return pairs


def conditions(realism_path=None) -> dict:
    """Every named condition: ``{name: {'realism', 'overrides', 'lockstep', 'doubled'}}``."""
    from sim_bridge.realism import load_realism, read_realism_file, scaled_overrides

    hardware = load_realism('hardware', realism_path)
    out = {
        'ideal': {'realism': 'ideal', 'overrides': {}, 'lockstep': True, 'doubled': False},
        'hardware': {'realism': 'hardware', 'overrides': {}, 'lockstep': True, 'doubled': False},
    }
    for factor, fields in read_realism_file(realism_path)['factors'].items():
        out[f'x2_{factor}'] = {
            'realism': 'hardware',
            'overrides': scaled_overrides(hardware, fields),
            'lockstep': True,
            'doubled': True,
        }
    out['low_friction'] = {
        'realism': 'hardware',
        'overrides': {'wheel_friction': LOW_FRICTION},
        'lockstep': True,
        'doubled': True,
    }
    out['real_time'] = {'realism': 'hardware', 'overrides': {}, 'lockstep': False, 'doubled': False}
    return out


def conditions_doubled(name: str) -> bool:
    """Return True for the conditions beyond the profile (they only have to end with a clear code)."""
    return name.startswith('x2_') or name == 'low_friction'


def plan(kind: str, condition_names, pair_names) -> list[tuple[str, str]]:
    """Return the (condition, pair) runs of ``kind`` ('default', 'full', 'quick').

    The default plan is cut to fit in 15 min (measured on the results page): Fig. 5 under
    the conditions with targets, the ``short`` pair under every doubled condition, and the fast
    Section V pairs under ``hardware``.
    """
    if kind == 'quick':
        return [(c, 'short') for c in ('ideal', 'hardware')]
    if kind == 'full':
        sec5 = [p for p in pair_names if p.startswith('sec5_')]
        return [(c, p) for c in condition_names for p in [FIG5, *sec5]]
    targeted = [c for c in ('ideal', 'hardware', 'real_time') if c in condition_names]
    doubled = [c for c in condition_names if conditions_doubled(c)]
    runs = [(c, FIG5) for c in targeted]
    runs += [(c, 'short') for c in doubled]
    runs += [('hardware', p) for p in pair_names if p.startswith('sec5f_')]
    return runs


# ---------------------------------------------------------------------------------- worker
_slot = {}


def _init_worker(counter, base_domain: int) -> None:
    # SIGTERM from the matrix (or anyone) ends the run like Ctrl-C: its finally blocks stop the nodes.
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    with counter.get_lock():
        _slot['domain'] = base_domain + counter.value
        counter.value += 1


def run_one(job: dict) -> dict:
    """Run one (condition, pair) in this worker; returns its row.

    Raises only ``KeyboardInterrupt`` (Ctrl-C, or SIGTERM from the matrix), after the run's nodes
    have stopped.  A pool worker goes on to the next job that was already queued to it, so once
    interrupted this worker starts no further run.
    """
    from sim_bridge.realism import format_overrides
    from snake_shape_ros.apps import demo

    if _slot.get('interrupted'):
        raise KeyboardInterrupt

    robot = params.load_robot()
    logs = Path(job['logs'])
    logs.mkdir(parents=True, exist_ok=True)
    options = demo.build_parser().parse_args(
        [
            '--method',
            'proposed',
            '--realism',
            job['realism'],
            '--plots',
            str(logs),
            '--time-limit',
            str(job['time_limit']),
            '--wall-limit',
            str(job['wall_limit']),
            '--no-record',  # the matrix keeps its rows and node logs; a bag per run costs CPU
        ]
    )
    bridge_params = []
    if job['overrides']:
        bridge_params.append(f'realism_overrides:={format_overrides(job["overrides"])}')
    row = {k: job[k] for k in ('condition', 'pair', 'repeat', 'realism', 'overrides', 'lockstep')}
    row['load_average_start'] = os.getloadavg()[0]
    started = time.monotonic()
    stderr = sys.stderr
    sys.stderr = io.StringIO()  # the demo's progress line: not from workers
    try:
        summary, _ = demo.run_method(
            'proposed',
            job['initial'],
            job['target'],
            robot,
            options,
            _slot.get('domain', job['domain']),
            lockstep=job['lockstep'],
            bridge_params=bridge_params,
            controller_params=job.get('controller_params', ()),
        )
        row.update(summary)
    except KeyboardInterrupt:
        _slot['interrupted'] = True
        raise
    except Exception as exc:  # a node that died, a start-up timeout: a row that says so
        row.update(success=False, result='ERROR', message=f'{type(exc).__name__}: {exc}')
    finally:
        sys.stderr = stderr
    row['wall_s'] = time.monotonic() - started
    row['load_average_end'] = os.getloadavg()[0]
    if str(row.get('message', '')).startswith('demo: no result within'):
        row['result'] = WALL_LIMIT  # the matrix stopped it, not the controller
    row['runaway'] = bool(row.get('head_pos_err_max_m', 0.0) > RUNAWAY_HEAD_M)
    return row


def stages(jobs: list[dict], workers: int) -> list[tuple[int, list[dict]]]:
    """Return the runs as (workers, jobs) stages: real time alone first, then lockstep, longest first.

    A real-time run's physics has to keep up with the wall clock, so nothing else of the matrix
    runs beside it; lockstep physics does not depend on the machine's speed, so those run
    ``workers`` at a time, the longest first (the sum of the joint changes stands for the
    length) so that the last to finish is a short one.
    """

    def length(job):
        return float(np.abs(np.subtract(job['target'], job['initial'])).sum())

    real_time = [j for j in jobs if not j['lockstep']]
    lockstep = sorted((j for j in jobs if j['lockstep']), key=length, reverse=True)
    return [(n, part) for n, part in ((1, real_time), (workers, lockstep)) if part]


def target_limits(robot=None) -> acceptance.AcceptanceLimits:
    """Return the matrix's pass lines: head 1 cm and 0.02 rad, final joint error 0.02 rad, d_s."""
    robot = robot if robot is not None else params.load_robot()
    return acceptance.AcceptanceLimits(
        final_error_rad=TARGET_FINAL_RAD,
        head_position_tolerance_m=TARGET_HEAD_M,
        head_yaw_tolerance_rad=TARGET_YAW_RAD,
        self_collision_distance_m=robot.self_collision_distance_m,
    )


def meets_targets(row: dict, robot=None) -> bool:
    """Judge a row against the matrix's targets (:func:`target_limits`, :func:`meets_lift_targets`).

    Every guarantee of :func:`~snake_shape_ros.core.acceptance.judge`, from the bridge's truth:
    the phases done, no joint past its limit, d_min >= d_s, and the head and the final shape
    within the targets; and the lift's targets.
    """
    evidence = acceptance.evidence_from_figures(row)
    return acceptance.judge(evidence, target_limits(robot)).accepted and meets_lift_targets(row)


def meets_lift_targets(row: dict) -> bool:
    """Mode fidelity >= 99 % and every pitch torque peak <= 80 % of the stall torque.

    A row without the figures (a run that ended before a control period) does not meet them.
    """
    stall = params.load_robot().servo_stall_torque_nm
    fidelity = row.get('mode_fidelity', np.nan)
    torque = row.get('pitch_torque_peak_nm', np.nan)
    return bool(fidelity >= TARGET_MODE_FIDELITY and torque <= TARGET_PITCH_TORQUE_FRACTION * stall)


def summarise(rows: list[dict]) -> dict:
    """Per condition: runs, accepted runs, runs meeting the targets, min/median/max of each metric.

    ``successes`` counts the runs accepted on the profile's pass lines (the demo's verdict),
    ``meets_targets`` those within the matrix's wider targets (:func:`meets_targets`).
    """
    out = {}
    for name in dict.fromkeys(r['condition'] for r in rows):
        mine = [r for r in rows if r['condition'] == name]
        entry = {
            'runs': len(mine),
            'successes': sum(bool(r.get('success')) for r in mine),
            'meets_targets': sum(meets_targets(r) for r in mine),
            'results': sorted({r.get('result', '?') for r in mine}),
            'runaways': sum(bool(r.get('runaway')) for r in mine),
        }
        for metric in METRICS:
            values = [r[metric] for r in mine if np.isfinite(r.get(metric, np.nan))]
            if values:
                entry[metric] = {'min': min(values), 'median': float(np.median(values)), 'max': max(values)}
        out[name] = entry
    return out


def markdown_table(rows: list[dict]) -> str:
    """One line per run: condition, pair, result, the metrics."""
    lines = [
        '| condition | pair | result | targets met | elapsed [s] | head [mm] | yaw [rad] '
        '| final joint error [rad] | d_min [m] | wheel slip [m] | mode fidelity | pitch torque peak [N m] |',
        '|---|---|---|---|---|---|---|---|---|---|---|---|',
    ]
    for r in rows:

        def num(key, scale=1.0, fmt='.3f', r=r):
            value = r.get(key, np.nan)
            return format(value * scale, fmt) if np.isfinite(value) else '–'

        pair = r['pair'] + (f' #{r["repeat"]}' if r.get('repeat') else '')
        lines.append(
            f'| {r["condition"]} | {pair} | {r.get("result", "?")} | {"yes" if meets_targets(r) else "no"} '
            f'| {num("elapsed_s", fmt=".0f")} | {num("head_pos_err_max_m", 1e3, ".1f")} '
            f'| {num("head_yaw_err_max_rad")} | {num("final_joint_err_max_rad")} | {num("d_min_m")} '
            f'| {num("wheel_slip_m")} | {num("mode_fidelity", fmt=".4f")} '
            f'| {num("pitch_torque_peak_nm", fmt=".2f")} |'
        )
    return '\n'.join(lines)


def plot(rows: list[dict], path: Path) -> None:
    """Condition x pair grids of success and of each metric."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    conds = list(dict.fromkeys(r['condition'] for r in rows))
    pairs = list(dict.fromkeys(r['pair'] for r in rows))
    panels = [
        ('accepted (1) / targets met only (0.5) / neither (0)', None),
        ('head error max [mm]', ('head_pos_err_max_m', 1e3)),
        ('final joint error max [rad]', ('final_joint_err_max_rad', 1.0)),
        ('d_min [m]', ('d_min_m', 1.0)),
        ('wheel slip [m]', ('wheel_slip_m', 1.0)),
    ]
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 0.45 * len(conds) + 2.0))
    for ax, (title, metric) in zip(axes, panels, strict=True):
        grid = np.full((len(conds), len(pairs)), np.nan)
        for r in rows:
            i, j = conds.index(r['condition']), pairs.index(r['pair'])
            if metric is None:
                value = 1.0 if r.get('success') else (0.5 if meets_targets(r) else 0.0)
                grid[i, j] = value if np.isnan(grid[i, j]) else min(grid[i, j], value)
            else:
                value = r.get(metric[0], np.nan) * metric[1]
                grid[i, j] = value if np.isnan(grid[i, j]) else max(grid[i, j], value)
        cmap = 'RdYlGn' if metric is None else 'viridis'
        ax.imshow(grid, aspect='auto', cmap=cmap, vmin=0.0 if metric is None else None)
        for (i, j), value in np.ndenumerate(grid):
            if np.isfinite(value):
                ax.text(j, i, f'{value:.3g}', ha='center', va='center', fontsize=7, color='k')
        ax.set_xticks(range(len(pairs)), pairs, rotation=45, ha='right', fontsize=8)
        ax.set_yticks(range(len(conds)), conds if ax is axes[0] else [''] * len(conds), fontsize=8)
        ax.set_title(title, fontsize=9)
    fig.suptitle('Robustness matrix: pybullet bridge + controller node (worst over repeats)')
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80)
    plt.close(fig)


def _print_row(row: dict, done: int, total: int, since_s: float) -> None:
    """Print the progress line of a finished run."""
    print(
        f'[{done}/{total} {since_s:5.0f} s] {row["condition"]:22s} '
        f'{row["pair"]:7s} {row.get("result", "?"):15s} head '
        f'{1e3 * row.get("head_pos_err_max_m", np.nan):6.1f} mm '
        f'{row.get("head_yaw_err_max_rad", np.nan):.3f} rad  final '
        f'{row.get("final_joint_err_max_rad", np.nan):.3f} rad  slip '
        f'{row.get("wheel_slip_m", np.nan):.3f} m  modes {row.get("mode_fidelity", np.nan):.3f}  pitch '
        f'{row.get("pitch_torque_peak_nm", np.nan):.2f} N m  wall {row["wall_s"]:4.0f} s',
        file=sys.stderr,
        flush=True,
    )


def build_parser() -> cli.ArgumentParser:
    """Command-line options."""
    parser = cli.ArgumentParser(prog='robustness', description=__doc__.split('\n\n')[0])
    group = parser.add_mutually_exclusive_group()
    group.add_argument(
        '--quick', action='store_true', help='the CI subset: ideal and hardware on a short pair'
    )
    group.add_argument('--full', action='store_true', help='every condition on every pair')
    parser.add_argument('--conditions', default='', help='only these conditions (comma-separated)')
    parser.add_argument('--pairs', default='', help='only these pairs (comma-separated)')
    parser.add_argument('--repeat', type=int, default=1, help='run each (condition, pair) this many times')
    parser.add_argument('--jobs', type=int, default=2, help='runs at the same time')
    parser.add_argument(
        '--out', default='out/robustness/robustness.json', help='JSON table; the plot goes beside'
    )
    parser.add_argument('--logs', default='out/robustness/logs', help="folder for every run's node logs")
    parser.add_argument('--time-limit', type=float, default=400.0, help='goal time limit [s of sim time]')
    parser.add_argument('--wall-limit', type=float, default=1800.0, help='wall time limit of one run [s]')
    parser.add_argument(
        '--realism-config', default='', help='realism profiles file (default: the package one)'
    )
    parser.add_argument(
        '--controller-params',
        default='',
        help='more parameters of every run\'s controller node, "name:=value,..." '
        '(e.g. selection_worker:=false)',
    )
    parser.add_argument(
        '--domain-id',
        type=int,
        default=int(os.environ.get('ROS_DOMAIN_ID', 30)),
        help='ROS domain of the first worker; worker k uses this + k',
    )
    return parser


def main(args=None) -> int:
    """Run the matrix; see the module docstring."""
    options = build_parser().parse_args(args)
    robot = params.load_robot()
    all_conditions = conditions(options.realism_config or None)
    all_pairs = shape_pairs(robot)
    kind = 'quick' if options.quick else 'full' if options.full else 'default'
    runs = plan(kind, list(all_conditions), list(all_pairs))
    wanted_c = [c for c in options.conditions.split(',') if c]
    wanted_p = [p for p in options.pairs.split(',') if p]
    for name, known in ((wanted_c, all_conditions), (wanted_p, all_pairs)):
        unknown = sorted(set(name) - set(known))
        if unknown:
            print(f'robustness: unknown {", ".join(unknown)} (have {", ".join(known)})', file=sys.stderr)
            return 2
    if wanted_c or wanted_p:
        cs = wanted_c or list(dict.fromkeys(c for c, _ in runs))
        ps = wanted_p or list(dict.fromkeys(p for _, p in runs))
        runs = [(c, p) for c in cs for p in ps]
    if options.repeat < 1 or options.jobs < 1:
        print('robustness: --repeat and --jobs must be >= 1', file=sys.stderr)
        return 2
    out = Path(options.out)
    logs = Path(options.logs)
    jobs = []
    for c, p in runs:
        for rep in range(options.repeat):
            cond = all_conditions[c]
            jobs.append(
                {
                    'condition': c,
                    'pair': p,
                    'repeat': rep if options.repeat > 1 else 0,
                    'initial': list(all_pairs[p][0]),
                    'target': list(all_pairs[p][1]),
                    'realism': cond['realism'],
                    'overrides': cond['overrides'],
                    'lockstep': cond['lockstep'],
                    'logs': str(logs / f'{c}_{p}_{rep}'),
                    'time_limit': options.time_limit,
                    'wall_limit': options.wall_limit,
                    'domain': options.domain_id,
                    'controller_params': [v for v in options.controller_params.split(',') if v],
                }
            )
    from snake_shape_ros.core.precompile import precompile

    precompile()  # once, before the workers and their controllers start
    print(f'robustness: {len(jobs)} runs ({kind}), {options.jobs} at a time, logs in {logs}', file=sys.stderr)
    started = time.monotonic()
    rows = []
    context = multiprocessing.get_context('spawn')
    # SIGTERM ends the matrix like Ctrl-C; the workers are told too (below), since a terminal's
    # Ctrl-C reaches the whole process group but a SIGTERM only this process.
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    counter = context.Value('i', 0)
    try:
        for workers, part in stages(jobs, options.jobs):
            with concurrent.futures.ProcessPoolExecutor(
                max_workers=workers,
                mp_context=context,
                initializer=_init_worker,
                initargs=(counter, options.domain_id),
            ) as pool:
                futures = {pool.submit(run_one, job): job for job in part}
                try:
                    for future in concurrent.futures.as_completed(futures):
                        row = future.result()
                        rows.append(row)
                        _print_row(row, len(rows), len(jobs), time.monotonic() - started)
                except KeyboardInterrupt:
                    for future in futures:
                        future.cancel()
                    for worker in multiprocessing.active_children():
                        worker.terminate()  # SIGTERM: each run stops its nodes, then the worker ends
                    raise
    except KeyboardInterrupt:
        print('\nrobustness: interrupted; the runs stopped their processes', file=sys.stderr)
        return 130
    order = {(j['condition'], j['pair'], j['repeat']): k for k, j in enumerate(jobs)}
    rows.sort(key=lambda r: order[(r['condition'], r['pair'], r['repeat'])])
    wall = time.monotonic() - started
    data = {
        'command': 'python -m snake_shape_ros.apps.robustness '
        + ' '.join(args if args is not None else sys.argv[1:]),
        'plan': kind,
        'wall_s': wall,
        'jobs': options.jobs,
        'machine': {
            'cpus': os.cpu_count(),
            'load_average': os.getloadavg(),
            'python': platform.python_version(),
        },
        'targets': {
            'head_m': TARGET_HEAD_M,
            'yaw_rad': TARGET_YAW_RAD,
            'final_joint_rad': TARGET_FINAL_RAD,
            'mode_fidelity': TARGET_MODE_FIDELITY,
            'pitch_torque_fraction_of_stall': TARGET_PITCH_TORQUE_FRACTION,
        },
        'conditions': {c: all_conditions[c] for c in dict.fromkeys(r['condition'] for r in rows)},
        'pairs': {
            p: {'initial': all_pairs[p][0], 'target': all_pairs[p][1]}
            for p in dict.fromkeys(r['pair'] for r in rows)
        },
        'summary': summarise(rows),
        'rows': rows,
        'provenance': provenance.collect(__spec__.name, args),
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(data, indent=1, default=float), encoding='utf-8')
    plot(rows, out.with_suffix('.png'))
    print(markdown_table(rows))
    print(
        f'robustness: {len(rows)} runs in {wall / 60:.1f} min; {out} and {out.with_suffix(".png")}',
        file=sys.stderr,
    )
    required = [r for r in rows if not all_conditions[r['condition']]['doubled']]
    unclear = [r for r in rows if r.get('result') in (None, 'ERROR') or r.get('runaway')]
    return 0 if all(meets_targets(r) for r in required) and not unclear else 1


if __name__ == '__main__':
    sys.exit(main())
