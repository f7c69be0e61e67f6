"""Time the exhaustive and the fast mode selection in phase 1 for several n (the results page's table).

Usage::

    python -m snake_shape_ros.tools.selection_scaling --states 8 --out doc/results/selection_scaling.json

For each n, a robot is derived from ``config/robot.yaml`` (:func:`params.robot_with_joints`)
and both selectors choose the phase-1 mode at the start shapes of the first ``--states``
benchmark trials (seed 0, head at the profile's pose), in this process on one core.  The JSON
holds per n: the candidates, the median and max wall and CPU time of each selector [s], and
how often the fast choice agreed with the exhaustive one (same mode, or within 1 % of its
cost).  A CSV beside it holds the table; the table is printed as Markdown.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

from snake_shape_ros import params
from snake_shape_ros.apps import cli
from snake_shape_ros.apps.benchmark import AGREEMENT_TOLERANCE, draw_shapes
from snake_shape_ros.core.cam import CamCurve
from snake_shape_ros.core.controller import ShapeController
from snake_shape_ros.core.selection import FastModeSelector, ModeSelector
from snake_shape_ros.tools import provenance


def measure(n_joints: int, states: int, profile: str = 'simulation') -> dict:
    """Both selectors at ``states`` phase-1 start shapes of an ``n_joints`` robot."""
    robot = params.robot_with_joints(params.load_robot(), n_joints)
    gains = dataclasses.replace(params.load_profile(profile), selection='fast')
    controller = ShapeController(robot, gains)
    law, candidates = controller.inputs[1], controller.candidates[1]
    exhaustive = ModeSelector(controller.model, gains, robot)
    fast = controller.selector
    assert isinstance(fast, FastModeSelector)
    w = np.array(gains.head_pose, dtype=float)
    times = {'exhaustive': ([], []), 'fast': ([], [])}
    agree = 0
    for k in range(states):
        phi0, target = draw_shapes(0, k, robot)
        cam = CamCurve.plan(phi0[0], target[0], gains.cam_min_duration_s, gains.cam_peak_rate_rad_s)
        chosen = {}
        for name, selector in (('exhaustive', exhaustive), ('fast', fast)):
            chosen[name] = selector.select(law, candidates, w, phi0, w, cam)
            times[name][0].append(chosen[name].wall_time_s)
            times[name][1].append(chosen[name].cpu_time_s)
        best = chosen['exhaustive']
        cost = best.cost[chosen['fast'].index]
        exact = best.cost[best.index]
        agree += bool(chosen['fast'].index == best.index or cost <= exact + AGREEMENT_TOLERANCE * abs(exact))
        print(f'n = {n_joints}: state {k + 1}/{states}', file=sys.stderr, flush=True)
    row = {'n': n_joints, 'modes': int(len(candidates)), 'states': states, 'fast_agrees': agree}
    for name, (wall, cpu) in times.items():
        row[f'{name}_wall_median_s'] = float(np.median(wall))
        row[f'{name}_wall_max_s'] = float(np.max(wall))
        row[f'{name}_cpu_median_s'] = float(np.median(cpu))
        row[f'{name}_cpu_max_s'] = float(np.max(cpu))
    return row


def markdown(rows: list[dict]) -> str:
    """Return the table: n, modes, median wall (CPU) [ms] of both selectors."""
    lines = [
        '| n | modes in phase 1 | exhaustive: median wall (CPU) | fast: median wall (CPU) '
        '| fast: max wall | fast = exhaustive |',
        '|---|---|---|---|---|---|',
    ]
    for r in rows:
        lines.append(
            f'| {r["n"]} | {r["modes"]:,} | {1e3 * r["exhaustive_wall_median_s"]:.1f} ms '
            f'({1e3 * r["exhaustive_cpu_median_s"]:.1f} ms) | {1e3 * r["fast_wall_median_s"]:.1f} ms '
            f'({1e3 * r["fast_cpu_median_s"]:.1f} ms) | {1e3 * r["fast_wall_max_s"]:.1f} ms | '
            f'{r["fast_agrees"]}/{r["states"]} |'
        )
    return '\n'.join(lines)


def build_parser() -> cli.ArgumentParser:
    """Command-line options."""
    parser = cli.ArgumentParser(prog='selection_scaling', description=__doc__.split('\n\n')[0])
    parser.add_argument('--joints', type=int, nargs='+', default=[8, 10, 12, 16])
    parser.add_argument('--states', type=int, default=8, help='phase-1 start shapes per n')
    parser.add_argument('--profile', default='simulation', choices=params.PROFILES)
    parser.add_argument('--out', default='selection_scaling.json')
    return parser


def main(args=None) -> int:
    """Measure, write the JSON and CSV, print the table."""
    options = build_parser().parse_args(args)
    from snake_shape_ros.core.precompile import load_kernels

    load_kernels()
    rows = [measure(n, options.states, options.profile) for n in options.joints]
    out = Path(options.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    data = {'profile': options.profile, 'rows': rows, 'provenance': provenance.collect(__spec__.name, args)}
    out.write_text(json.dumps(data, indent=1) + '\n', encoding='utf-8')
    with open(out.with_suffix('.csv'), 'w', newline='', encoding='utf-8') as stream:
        writer = csv.DictWriter(stream, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    print(markdown(rows))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
