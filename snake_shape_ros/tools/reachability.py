"""Tell whether the rear joints can still reach a benchmark trial's target without a self-collision.

Usage::

    python -m snake_shape_ros.tools.reachability --joints 16 --trial 0 --phases 14 13 12 \
        --grid 121 45 27 --path 0 0 0.18 --out doc/results/reachability_n16_trial0.json

From phase i on, the method keeps joints 1 .. i-1 on their targets (the head is held and their
wheels are grounded), so what is left is a path of joints i .. n, in the slice of the
configuration space with the joints ahead on their targets, from the state at the start of
phase i to the target.  The trial is run on the kinematic simulator up to the start of each
phase of ``--phases`` (the first step of that phase, not a relief phase) and its joint angles
are kept.  The slice is gridded (``--grid`` points per joint over the joint range, one value
per phase) and the smallest self-distance of the pairs that those joints move (``i >= n'``) is
computed in every cell; the cells with ``d >= threshold`` are labelled into connected
components (neighbours along every diagonal, the generous choice).  The state and the target
belong to the components of the free corners of the grid box around each (a target with a pair
near 0.18 m can have its nearest grid point just below it).  When the state and the target lie
in different components at a threshold, every path between them passes a pair closer than that
threshold (up to the grid's resolution, given as the step [rad]).  ``d_at_*_cell_m`` is the
largest d over those corners.  ``--path`` asks, per phase, for a shortest grid path between
them through the cells with ``d`` at least that threshold (:func:`grid_path`): its waypoints,
its ``d`` and how near the rear joints' limits it goes.
"""

from __future__ import annotations

import itertools
import json
import sys
from pathlib import Path

import numpy as np
from scipy import ndimage

from snake_shape_ros import params
from snake_shape_ros.apps import cli
from snake_shape_ros.apps.benchmark import draw_shapes
from snake_shape_ros.core import geometry
from snake_shape_ros.core.controller import ShapeController
from snake_shape_ros.core.precompile import load_kernels
from snake_shape_ros.core.simulator import simulate


class _ReachedError(Exception):
    """Every requested phase has started: stop the run."""


def phase_start_states(robot, gains, seed: int, trial: int, phases) -> dict:
    """Joint angles at the first control step of each main phase in ``phases`` [rad]."""
    controller = ShapeController(robot, gains)
    wanted = set(int(p) for p in phases)
    states = {}
    step = controller.step

    def recording_step(t, w, phi):
        out = step(t, w, phi)
        if out.phase in wanted and out.phase not in states and not out.relief:
            states[out.phase] = np.array(phi, dtype=float)
            if len(states) == len(wanted):
                raise _ReachedError
        return out

    controller.step = recording_step
    phi0, target = draw_shapes(seed, trial, robot)
    try:
        simulate(controller, phi0, target, record=False)
    except _ReachedError:
        pass
    return states


def slice_distances(model, target, first: int, grid: int, limit: float) -> np.ndarray:
    """Smallest self-distance [m] of the pairs ``i >= first`` over the grid of joints ``first .. n``."""
    n = target.size
    free = np.arange(first - 1, n)
    axes = np.linspace(-limit, limit, grid)
    pair_i, pair_j = geometry.collision_pairs(n, first_rear=first)
    cells = grid**free.size
    out = np.empty(cells)
    chunk = 20000
    for start in range(0, cells, chunk):
        index = np.arange(start, min(cells, start + chunk))
        phi = np.tile(target, (index.size, 1))
        phi[:, free] = axes[np.stack(np.unravel_index(index, (grid,) * free.size), axis=1)]
        centres = model.link_centres(np.zeros((index.size, 3)), phi)
        gaps = centres[:, pair_i] - centres[:, pair_j]
        out[index] = np.hypot(gaps[..., 0], gaps[..., 1]).min(axis=1)
    return out.reshape((grid,) * free.size)


def grid_path(free, distances, starts, goals) -> list[tuple] | None:
    """Return a shortest path of grid cells from ``starts`` to ``goals`` through ``free`` cells, or None.

    Breadth first from the goal cells (neighbours along every diagonal, as the labelling), then
    back from the first start cell reached, each step to the neighbour one step nearer the goal
    with the largest self-distance.

    Parameters
    ----------
    free : numpy.ndarray of bool, shape (grid,) * k
        Cells that may be crossed.
    distances : numpy.ndarray, shape (grid,) * k
        Smallest self-distance of every cell [m] (ties between equally short steps).
    starts, goals : list of tuple
        Cells (the free corners around the state and the target).
    """
    structure = ndimage.generate_binary_structure(free.ndim, free.ndim)
    steps = np.full(free.shape, -1, dtype=np.int32)
    front = np.zeros(free.shape, dtype=bool)
    for cell in goals:
        if free[cell]:
            front[cell] = True
    steps[front] = 0
    starts = [cell for cell in starts if free[cell]]
    count = 0
    while front.any() and not any(steps[cell] >= 0 for cell in starts):
        count += 1
        front = ndimage.binary_dilation(front, structure=structure) & free & (steps < 0)
        steps[front] = count
    reached = [cell for cell in starts if steps[cell] >= 0]
    if not reached:
        return None
    cell = min(reached, key=lambda c: steps[c])
    offsets = [o for o in itertools.product((-1, 0, 1), repeat=free.ndim) if any(o)]
    path = [cell]
    while steps[cell] > 0:
        nearer = []
        for offset in offsets:
            other = tuple(int(c) for c in np.add(cell, offset))
            if all(0 <= c < free.shape[0] for c in other) and steps[other] == steps[cell] - 1:
                nearer.append(other)
        cell = max(nearer, key=lambda c: distances[c])
        path.append(cell)
    return path


def analyse(model, robot, target, state, phase: int, grid: int, thresholds, path_threshold=None) -> dict:
    """Label the connected components of the slice of ``phase`` at each threshold (module docstring).

    With ``path_threshold`` [m], also a shortest grid path from the state to the target through
    the cells with ``d >= path_threshold`` (:func:`grid_path`), when there is one.
    """
    limit = robot.phi_limit_rad
    distances = slice_distances(model, target, phase, grid, limit)
    free = slice(phase - 1, None)

    def corners(phi):
        """Return the 2^k grid points of the box around ``phi``'s free joints (one when it is on the grid)."""
        index = (phi[free] + limit) / (2.0 * limit) * (grid - 1)
        ends = [sorted({int(np.floor(x)), int(np.ceil(x))}) for x in np.clip(index, 0, grid - 1)]
        return [tuple(c) for c in itertools.product(*ends)]

    start, goal = corners(state), corners(target)
    structure = ndimage.generate_binary_structure(distances.ndim, distances.ndim)
    rows = []
    for threshold in thresholds:
        labels, count = ndimage.label(distances >= threshold, structure=structure)
        start_labels = {int(labels[c]) for c in start} - {0}
        goal_labels = {int(labels[c]) for c in goal} - {0}
        rows.append(
            {
                'threshold_m': float(threshold),
                'free_share': float((distances >= threshold).mean()),
                'components': int(count),
                'connected': bool(start_labels & goal_labels),
                'target_component_share': float(np.isin(labels, list(goal_labels)).mean()),
            }
        )
    result = {
        'phase': phase,
        'free_joints': list(range(phase, target.size + 1)),
        'grid': grid,
        'grid_step_rad': 2.0 * limit / (grid - 1),
        'state': state.tolist(),
        'joints_ahead_error_max_rad': float(
            np.abs(state[: phase - 1] - target[: phase - 1]).max(initial=0.0)
        ),
        'd_at_state_cell_m': float(max(distances[c] for c in start)),
        'd_at_target_cell_m': float(max(distances[c] for c in goal)),
        'thresholds': rows,
    }
    if path_threshold is not None:
        path = grid_path(distances >= path_threshold, distances, start, goal)
        axes = np.linspace(-limit, limit, grid)
        result['path'] = None
        if path is not None:
            angles = axes[np.array(path)]
            result['path'] = {
                'threshold_m': float(path_threshold),
                'steps': len(path) - 1,
                'waypoints_rad': np.round(angles, 4).tolist(),
                'd_m': [round(float(distances[c]), 4) for c in path],
                # The joints behind the SCP: how near their limits the path has to go.
                'rear_abs_max_rad': np.round(np.abs(angles[:, 1:]).max(axis=1), 4).tolist(),
            }
    return result


def build_parser() -> cli.ArgumentParser:
    """Command-line options."""
    parser = cli.ArgumentParser(prog='reachability', description=__doc__.split('\n\n')[0])
    parser.add_argument('--joints', type=int, default=16)
    parser.add_argument('--trial', type=int, default=0)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--profile', default='simulation', choices=params.PROFILES)
    parser.add_argument('--phases', type=int, nargs='+', default=[14, 13])
    parser.add_argument('--grid', type=int, nargs='+', default=[121, 45], help='points per joint, per phase')
    parser.add_argument('--thresholds', type=float, nargs='+', default=[0.18, 0.16, 0.14, 0.12, 0.10, 0.08])
    parser.add_argument(
        '--path',
        type=float,
        nargs='+',
        default=None,
        help='per phase: also a shortest grid path through d >= this [m] (0 = none)',
    )
    parser.add_argument('--out', default='reachability.json')
    return parser


def main(args=None) -> int:
    """Run, write the JSON, print it."""
    options = build_parser().parse_args(args)
    if len(options.grid) != len(options.phases):
        print('reachability: give one --grid per --phases entry', file=sys.stderr)
        return 2
    paths = options.path or [0.0] * len(options.phases)
    if len(paths) != len(options.phases):
        print('reachability: give one --path per --phases entry', file=sys.stderr)
        return 2
    load_kernels()
    robot = params.robot_with_joints(params.load_robot(), options.joints)
    gains = params.load_profile(options.profile)
    controller = ShapeController(robot, gains)
    _, target = draw_shapes(options.seed, options.trial, robot)
    centres = controller.model.link_centres(np.zeros(3), target)
    pair_i, pair_j = geometry.collision_pairs(options.joints, first_rear=3)
    gaps = np.hypot(*(centres[pair_i] - centres[pair_j]).T)
    closest = int(np.argmin(gaps))
    states = phase_start_states(robot, gains, options.seed, options.trial, options.phases)
    result = {
        'n': options.joints,
        'seed': options.seed,
        'trial': options.trial,
        'profile': options.profile,
        'target': target.tolist(),
        'target_closest_pair': [int(pair_i[closest]), int(pair_j[closest]), float(gaps[closest])],
        'phases': [],
    }
    for phase, grid, path in zip(options.phases, options.grid, paths, strict=True):
        if phase not in states:
            print(f'reachability: the run never started phase {phase}', file=sys.stderr)
            continue
        print(f'phase {phase}: {grid}^{options.joints - phase + 1} cells', file=sys.stderr, flush=True)
        result['phases'].append(
            analyse(
                controller.model,
                robot,
                target,
                states[phase],
                phase,
                grid,
                options.thresholds,
                path_threshold=path if path > 0.0 else None,
            )
        )
    out = Path(options.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1) + '\n', encoding='utf-8')
    print(json.dumps(result, indent=1))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
