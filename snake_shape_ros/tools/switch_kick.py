"""How far one mode switch moves the body at rest: the pitch joints alone, on the pybullet plant.

Usage::

    python -m snake_shape_ros.tools.switch_kick [--realism hardware] [--clearances 0.005,0.01,0.02]
        [--spread-weights 0,1] [--switches 6] [--out FILE.json]

The yaw joints hold a fixed curled shape with zero velocity, and the pitch joints go back and
forth between the postures (:mod:`snake_shape_ros.core.posture`) of two modes, one second each.
The default is the switch that moved the head most in a run of the Fig. 5 goal through pybullet
(phase 5, ``GGGLLLGL`` to ``GGGGLLGL``, at that run's shape).  The kinematic model says the head
does not move; on the paper's body the grounded axles roll with each posture and their wheels'
hubs move sideways.  For every lift clearance and weight of the posture's spread rows
(``POSTURE_WEIGHTS[1]``) it prints and writes the head's displacement and turn per switch
(ground truth) and which pairs touch the floor after it; a setting where a posture is not
feasible is recorded with its reason and not run (the controller would never command it).
A diagnostic for choosing
``lift_clearance_m``, not a test.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np

from snake_shape_ros import params
from snake_shape_ros.apps import cli
from snake_shape_ros.core import posture as posture_module
from snake_shape_ros.tools import provenance

SHAPE = (0.285, 0.17, -0.847, 1.36, -0.984, -0.725, -0.981, 0.07)
MODES = ('GGGLLLGL', 'GGGGLLGL')
HEAD_POSE = (0.0, 0.0, math.pi)


def postures_at(clearance: float, spread_weight: float, patterns) -> list:
    """Postures of ``patterns`` at :data:`SHAPE` with this clearance and spread weight."""
    robot = dataclasses.replace(params.load_robot(), lift_clearance_m=clearance)
    weights = posture_module.POSTURE_WEIGHTS
    saved = weights.copy()
    weights[1] = spread_weight  # read when a shape's frame is built
    try:
        model = posture_module.PostureModel(robot)
        return [model.posture(p, np.array(SHAPE)) for p in patterns]
    finally:
        weights[:] = saved


def _pattern(text: str) -> np.ndarray:
    return np.array([c == 'L' for c in text], dtype=bool)


def measure(realism: str, clearance: float, spread_weight: float, switches: int, pair) -> dict:
    """One plant run: the head's motion per switch between the modes ``pair`` at :data:`SHAPE`."""
    from sim_bridge.plant import PybulletPlant
    from sim_bridge.realism import load_realism

    robot = dataclasses.replace(params.load_robot(), lift_clearance_m=clearance)
    shape = np.array(SHAPE)
    postures = postures_at(clearance, spread_weight, [_pattern(m) for m in pair])
    row = {
        'modes': list(pair),
        'clearance_m': clearance,
        'spread_weight': spread_weight,
        'feasible': [p.feasible for p in postures],
        'reasons': [p.reason for p in postures],
        'pitch_move_rad': float(np.abs(postures[0].pitch_rad - postures[1].pitch_rad).max()),
        'switches': [],
    }
    if not all(p.feasible for p in postures):
        return row
    plant = PybulletPlant(
        robot, realism=load_realism(realism), initial_head_pose=HEAD_POSE, initial_joint_angles=shape
    )
    rate = plant.physics.rate_hz

    def hold(seconds: float) -> None:
        for _ in range(round(seconds * rate)):
            plant.step_once()

    try:
        plant.command_yaw_velocities(np.zeros(robot.n_joints), plant.time_s)
        plant.command_pitch_positions(postures[0].pitch_rad, plant.time_s)
        hold(2.0)
        for k in range(switches):
            before = plant.head_pose()
            plant.command_pitch_positions(postures[(k + 1) % 2].pitch_rad, plant.time_s)
            hold(1.0)
            after = plant.head_pose()
            row['switches'].append(
                {
                    'to': pair[(k + 1) % 2],
                    'head_m': float(math.hypot(*(after[:2] - before[:2]))),
                    'head_yaw_rad': float(after[2] - before[2]),
                    'on_floor': ''.join('G' if c else 'L' for c in plant.contacts()),
                }
            )
    finally:
        plant.close()
    return row


def build_parser() -> cli.ArgumentParser:
    """Return the command-line parser."""
    parser = cli.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('--realism', default='hardware')
    parser.add_argument('--clearances', default='0.005,0.01,0.02', help='lift clearances [m]')
    parser.add_argument('--spread-weights', default='0,1', help="weights of the posture's spread rows")
    parser.add_argument('--switches', type=int, default=6)
    parser.add_argument(
        '--modes', default=','.join(MODES), help='the two lift patterns, L lifted, G grounded'
    )
    parser.add_argument('--out', default='switch_kick.json')
    return parser


def main(args=None) -> int:
    """Measure every (clearance, weight), print a line each, write the JSON; exit 0."""
    options = build_parser().parse_args(args)
    block = provenance.collect(__spec__.name, args)
    clearances = [float(v) for v in options.clearances.split(',')]
    weights = [float(v) for v in options.spread_weights.split(',')]
    pair = tuple(options.modes.split(','))
    print(f'switching {pair[0]} <-> {pair[1]} at {SHAPE}', flush=True)
    rows = []
    for clearance in clearances:
        for weight in weights:
            row = measure(options.realism, clearance, weight, options.switches, pair)
            rows.append(row)
            if not row['switches']:
                reasons = row['reasons']
                print(f'clearance {1e3 * clearance:4.1f} mm  spread weight {weight:4.1f}  not run: {reasons}')
                continue
            heads = [1e3 * s['head_m'] for s in row['switches']]
            print(
                f'clearance {1e3 * clearance:4.1f} mm  spread weight {weight:4.1f}  '
                f'feasible {row["feasible"]}  pitch move {row["pitch_move_rad"]:.3f} rad  '
                f'head per switch {min(heads):.1f}-{max(heads):.1f} mm',
                flush=True,
            )
    document = {
        'command': block['command'],
        'provenance': block,
        'realism': options.realism,
        'shape': list(SHAPE),
        'modes': list(pair),
        'rows': rows,
    }
    out = Path(options.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(document, indent=1) + '\n', encoding='utf-8')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
