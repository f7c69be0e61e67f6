"""The head against the final shape on the paper's body: lift clearance and head dead zone, measured.

Usage::

    python -m snake_shape_ros.tools.head_tradeoff [--pair fig5] [--clearances 0.005,0.0075,0.01]
        [--dead-zones 0:0,0.0025:0.005,0.005:0.01,1:1] [--seeds 0,1,2] [--jobs 2] [--out FILE.json]

On the pybullet plant (``hardware`` realism) the wheels slip at every mode switch, and the head
feedback that pulls the head back moves the joints that earlier phases finished: with the wheels
down, a head that moves changes the front joints.  So holding the head and reaching the final
shape pull against each other.  This runs the core controller on the plant
(:func:`snake_shape_ros.tools.plant_run.run`, the ``experiment`` profile) for every lift
clearance (``lift_clearance_m``: every switch slides a curved body more the higher it lifts,
and fewer postures pass the sag check the lower it lifts), head dead zone
(``head_deadband_m:head_deadband_rad``; ``1:1`` turns the head feedback off) and mocap noise
seed, and writes the head's largest error and the final joint error of each run (ground truth).
A tool for choosing the profile's point, not the matrix: the node runs its selection one sample
ahead in a worker, this one in the step.
"""

from __future__ import annotations

import concurrent.futures
import json
import os
import signal
import sys
from pathlib import Path

from snake_shape_ros.apps import cli
from snake_shape_ros.tools import provenance

# Targets of the paper's-body runs [m], [rad], [rad]: the head and the final shape.
HEAD_TARGET_M, YAW_TARGET_RAD, FINAL_TARGET_RAD = 0.01, 0.02, 0.02


def run_one(job: dict) -> dict:
    """One plant run of ``job`` (pair, clearance, dead zone, seed); its row."""
    from snake_shape_ros.tools import plant_run

    gains = f'head_deadband_m={job["dead_zone_m"]},head_deadband_rad={job["dead_zone_rad"]}'
    out = plant_run.run(
        pair=job['pair'],
        gains_text=gains,
        seed=job['seed'],
        robot_fields={'lift_clearance_m': job['clearance_m']},
    )
    row = dict(job)
    for key in (
        'result',
        'elapsed_s',
        'head_pos_err_max_m',
        'head_yaw_err_max_rad',
        'final_joint_err_max_rad',
        'joint_limit_margin_min_rad',
    ):
        row[key] = out[key]
    row['meets_targets'] = bool(
        out['result'] == 'SUCCESS'
        and out['head_pos_err_max_m'] <= HEAD_TARGET_M
        and out['head_yaw_err_max_rad'] <= YAW_TARGET_RAD
        and out['final_joint_err_max_rad'] <= FINAL_TARGET_RAD
        and out['joint_limit_margin_min_rad'] > 0.0
    )
    return row


def _floats(text: str) -> list[float]:
    return [float(v) for v in text.split(',') if v.strip()]


def build_parser() -> cli.ArgumentParser:
    """Return the command-line parser."""
    parser = cli.ArgumentParser(prog='head_tradeoff', description=__doc__.split('\n', 1)[0])
    parser.add_argument('--pair', default='fig5', help='shape pair of the robustness matrix')
    parser.add_argument('--clearances', default='0.005,0.0075,0.01', help='lift clearances [m]')
    parser.add_argument(
        '--dead-zones',
        default='0:0,0.0025:0.005,0.005:0.01,1:1',
        help='head dead zones, metres:radians, comma-separated (1:1: no head feedback)',
    )
    parser.add_argument('--seeds', default='0,1,2', help='mocap noise seeds')
    parser.add_argument('--jobs', type=int, default=2, help='worker processes')
    parser.add_argument('--out', default='head_tradeoff.json')
    return parser


def main(args=None) -> int:
    """Run the grid, print a line per run, write the JSON; exit 0 (2 on bad arguments)."""
    options = build_parser().parse_args(args)
    block = provenance.collect(__spec__.name, args)
    try:
        zones = [tuple(float(v) for v in item.split(':')) for item in options.dead_zones.split(',')]
        if any(len(z) != 2 for z in zones):
            raise ValueError('a dead zone is metres:radians')
        jobs = [
            {
                'pair': options.pair,
                'clearance_m': c,
                'dead_zone_m': z[0],
                'dead_zone_rad': z[1],
                'seed': int(s),
            }
            for c in _floats(options.clearances)
            for z in zones
            for s in _floats(options.seeds)
        ]
    except ValueError as exc:
        print(f'head_tradeoff: {exc}', file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    rows = []
    with concurrent.futures.ProcessPoolExecutor(max_workers=max(1, options.jobs)) as pool:
        futures = [pool.submit(run_one, job) for job in jobs]
        for done, future in enumerate(concurrent.futures.as_completed(futures), 1):
            r = future.result()
            rows.append(r)
            print(
                f'[{done}/{len(jobs)}] clearance {1e3 * r["clearance_m"]:.1f} mm, dead zone '
                f'{1e3 * r["dead_zone_m"]:g} mm / {r["dead_zone_rad"]:g} rad, seed {r["seed"]}: '
                f'{r["result"]}, head {1e3 * r["head_pos_err_max_m"]:.1f} mm / '
                f'{r["head_yaw_err_max_rad"]:.3f} rad, final {r["final_joint_err_max_rad"]:.3f} rad',
                flush=True,
            )
    rows.sort(key=lambda r: (r['clearance_m'], r['dead_zone_m'], r['dead_zone_rad'], r['seed']))
    block['load_average'] = list(os.getloadavg())  # at the end: what the runs shared the machine with
    data = {
        'command': block['command'],
        'pair': options.pair,
        'realism': 'hardware',
        'profile': 'experiment',
        'targets': {'head_m': HEAD_TARGET_M, 'yaw_rad': YAW_TARGET_RAD, 'final_joint_rad': FINAL_TARGET_RAD},
        'rows': rows,
        'provenance': block,
    }
    Path(options.out).write_text(json.dumps(data, indent=1) + '\n')
    print(f'head_tradeoff: {len(rows)} runs; {options.out}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
