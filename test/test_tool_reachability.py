"""The reachability tool: slice distances against the geometry, and components on a small grid."""

import numpy as np
from core_reference import FIG5_TARGET

from snake_shape_ros import params
from snake_shape_ros.core import geometry
from snake_shape_ros.core.model import SnakeModel
from snake_shape_ros.tools.reachability import analyse, grid_path, slice_distances

ROBOT = params.load_robot()
MODEL = SnakeModel.from_params(ROBOT)
N = ROBOT.n_joints


def test_slice_distances_are_the_pairs_the_rear_joints_move():
    first, grid = N - 1, 9
    distances = slice_distances(MODEL, FIG5_TARGET, first, grid, ROBOT.phi_limit_rad)
    assert distances.shape == (grid, grid)
    axes = np.linspace(-ROBOT.phi_limit_rad, ROBOT.phi_limit_rad, grid)
    pair_i, pair_j = geometry.collision_pairs(N, first_rear=first)
    for a, b in [(0, 0), (3, 7), (8, 2)]:
        phi = FIG5_TARGET.copy()
        phi[first - 1], phi[first] = axes[a], axes[b]
        centres = MODEL.link_centres(np.zeros(3), phi)
        expected = np.hypot(*(centres[pair_i] - centres[pair_j]).T).min()
        assert distances[a, b] == expected


def test_a_state_in_the_target_cell_is_connected_and_thresholds_shrink_the_free_space():
    result = analyse(MODEL, ROBOT, FIG5_TARGET, FIG5_TARGET.copy(), N - 2, 15, [0.18, 0.3, 10.0])
    rows = result['thresholds']
    assert result['free_joints'] == [N - 2, N - 1, N]
    assert rows[0]['connected'] and rows[0]['free_share'] >= rows[1]['free_share']
    assert rows[2]['free_share'] == 0.0 and not rows[2]['connected']


def test_grid_path_steps_through_free_cells_from_start_to_goal():
    # A 2-D maze: a wall across the middle with one gap; the path must pass the gap.
    free = np.ones((7, 7), bool)
    free[3, :] = False
    free[3, 5] = True
    distances = np.where(free, 1.0, 0.0)
    path = grid_path(free, distances, [(0, 0)], [(6, 0)])
    assert path[0] == (0, 0) and path[-1] == (6, 0)
    assert (3, 5) in path
    assert all(free[c] for c in path)
    assert all(
        max(abs(a - b) for a, b in zip(p, q, strict=True)) == 1
        for p, q in zip(path[:-1], path[1:], strict=True)
    )
    # Shortest with diagonal steps: 5 to reach the gap's column, then back to column 0 by row 6.
    assert len(path) - 1 == 10
    free[3, 5] = False
    assert grid_path(free, distances, [(0, 0)], [(6, 0)]) is None


def test_analyse_reports_a_path_of_no_step_on_the_target():
    result = analyse(MODEL, ROBOT, FIG5_TARGET, FIG5_TARGET.copy(), N - 2, 15, [0.18], path_threshold=0.18)
    assert result['path']['steps'] == 0
    assert result['path']['d_m'][0] >= 0.18
