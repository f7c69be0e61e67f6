"""The Section V benchmark's trial draws and summary (the long run itself is `make benchmark`)."""

import numpy as np
import pytest

from snake_shape_ros import params
from snake_shape_ros.apps import benchmark
from snake_shape_ros.core import geometry
from snake_shape_ros.core.model import SnakeModel

ROBOT = params.load_robot()
KEYS = {
    'trials',
    'successes',
    'deadlocks',
    'joint_limit_violations',
    'd_min_m',
    'phi_max_rad',
    'elapsed_s',
    'max_input_step_rad_s',
    'wall_s',
    'mode_selection_s',
    'control_step_s',
    'selection_by_phase_s',
    'mode_selection_cpu_s',
}


def test_draws_are_reproducible_uniform_and_collision_free():
    model = SnakeModel.from_params(ROBOT)
    draws = [benchmark.draw_shapes(0, k, ROBOT) for k in range(60)]
    again = benchmark.draw_shapes(0, 7, ROBOT)
    assert np.array_equal(draws[7][0], again[0]) and np.array_equal(draws[7][1], again[1])
    assert not np.array_equal(draws[7][0], benchmark.draw_shapes(1, 7, ROBOT)[0])
    every = np.array([shape for pair in draws for shape in pair])
    assert np.abs(every).max() <= ROBOT.phi_limit_rad
    assert every.min() < -1.0 and every.max() > 1.0
    d_min = geometry.min_self_distance(model.link_centres(np.zeros((len(every), 3)), every))
    assert d_min.min() >= ROBOT.self_collision_distance_m


def test_summary_has_the_issue_keys():
    trial = {
        'trial': 0,
        'success': True,
        'result': 'SUCCESS',
        'elapsed_s': 30.0,
        'head_pos_err_max_m': 1e-5,
        'head_yaw_err_max_rad': 1e-5,
        'final_joint_err_max_rad': 1e-4,
        'phi_max_rad': 1.5,
        'joint_limit_violations': 0,
        'd_min_m': 0.2,
        'max_input_step_rad_s': 0.05,
        'max_switch_step_rad_s': 0.01,
        'max_lateral_slip_m_s': 1e-4,
        'phase1_selection_s': [0.02, 0.03],
        'phase1_selection_cpu_s': [0.01, 0.02],
        'phase1_selection_work': [400, 600],
        'selection_s_by_phase': {'1': [0.02, 0.03], '2': [0.004]},
        'control_step_median_s': 3e-4,
        'control_step_max_s': 1e-3,
        'relief_phases': 0,
        'phase_elapsed_s': [2.0, 4.0, 24.0],
    }
    failed = {
        **trial,
        'trial': 1,
        'success': False,
        'result': 'DEADLOCK',
        'd_min_m': 0.19,
        'relief_phases': 3,
        'phase_elapsed_s': [60.0, 0.0, 0.0],
    }
    summary = benchmark.summarise([trial, failed], wall_s=5.0, n_modes_phase1=99)
    assert KEYS <= set(summary)
    assert summary['successes'] == 1 and summary['deadlocks'] == 1 and summary['failed_trials'] == [1]
    assert summary['d_min_m'] == 0.19
    assert summary['elapsed_s'] == {'min': 30.0, 'median': 30.0, 'max': 30.0}
    # Per phase over the successful trials only; relief phases counted over every trial.
    assert summary['phase_elapsed_s'] == [
        {'phase': 1, 'min': 2.0, 'median': 2.0, 'max': 2.0},
        {'phase': 2, 'min': 4.0, 'median': 4.0, 'max': 4.0},
        {'phase': 3, 'min': 24.0, 'median': 24.0, 'max': 24.0},
    ]
    assert summary['relief_phases']['trials'] == 1
    assert summary['mode_selection_s'] == {
        'median': 0.025,
        'p99': pytest.approx(0.03),
        'p999': pytest.approx(0.03),
        'max': 0.03,
        'over_2x_median': 0,
        'count': 4,
        'modes': 99,
    }
    assert summary['mode_selection_cpu_s']['median'] == pytest.approx(0.015)
    assert summary['mode_selection_work']['median'] == 500 and summary['mode_selection_work']['max'] == 600
    # 0.01 s / 400 and 0.02 s / 600, each trial's pair.
    assert summary['mode_selection_cpu_per_work_s']['max'] == pytest.approx(0.02 / 600)
    assert summary['selection_by_phase_s']['2'] == {
        'median': 0.004,
        'p99': 0.004,
        'p999': 0.004,
        'max': 0.004,
        'over_2x_median': 0,
        'count': 2,
    }
    assert 'selection_agreement' not in summary  # only with --compare
    assert 'preview' not in summary  # the trials carry no preview runs
    # With the goal preview each trial lists its runs; the summary names those with a fallback.
    runs = [{'a_g': 0.0, 'result': 'DEADLOCK'}, {'a_g': 3.0, 'result': 'SUCCESS'}]
    previewed = [
        {**trial, 'preview': runs[1:]},
        {**failed, 'success': True, 'result': 'SUCCESS', 'preview': runs},
    ]
    summary = benchmark.summarise(previewed, wall_s=5.0, n_modes_phase1=99)
    assert summary['preview'] == {'trials': 2, 'fallback_trials': [{'trial': 1, 'attempts': runs}]}


def test_preview_option_overrides_the_profile(tmp_path):
    # One n = 8 trial with the preview off: the plain run, no 'preview' in the trial or summary.
    import json

    out = tmp_path / 'b.json'
    assert (
        benchmark.main(
            ['--only', '3', '--preview', 'off', '--out', str(out), '--plot', str(tmp_path / 'b.png')]
        )
        == 0
    )
    result = json.loads(out.read_text())
    assert result['goal_preview'] is False and 'preview' not in result
    assert 'preview' not in result['per_trial'][0]
    assert benchmark.main(['--only', '3', '--out', str(out), '--plot', str(tmp_path / 'b.png')]) == 0
    again = json.loads(out.read_text())
    assert again['goal_preview'] is True and len(again['per_trial'][0]['preview']) == 1
    # The preview's one run is the plain run.
    assert again['per_trial'][0]['elapsed_s'] == result['per_trial'][0]['elapsed_s']


def test_selection_figures_count_the_values_over_twice_the_median():
    # Median 1.0 of ten values; 2.5 and 3.0 are over 2x, 2.0 is not (strictly over).
    figures = benchmark.selection_figures([1.0] * 7 + [2.0, 2.5, 3.0])
    assert figures['median'] == 1.0 and figures['max'] == 3.0 and figures['count'] == 10
    assert figures['over_2x_median'] == 2
    assert figures['p99'] <= figures['p999'] <= figures['max']
    assert benchmark.selection_figures([])['over_2x_median'] == 0


def test_the_worker_warm_up_changes_no_trial(monkeypatch):
    # The untimed warm-up a worker runs first leaves the controller as it found it: the trial
    # after it is the same to the last digit as on a fresh controller (timing keys aside).
    from snake_shape_ros.core.controller import ShapeController

    timing = {'phase1_selection_s', 'phase1_selection_cpu_s', 'selection_s_by_phase'}
    timing |= {'control_step_median_s', 'control_step_max_s', 'preview'}

    def trial(warm: bool) -> dict:
        controller = ShapeController(ROBOT, params.load_profile('simulation'))
        monkeypatch.setattr(benchmark, '_worker', {'robot': ROBOT, 'controller': controller})
        if warm:
            benchmark._warm_worker()
        record = benchmark.run_trial((0, 3))
        return {key: value for key, value in record.items() if key not in timing}

    fresh, warmed = trial(False), trial(True)
    assert fresh['result'] == 'SUCCESS'
    assert warmed == fresh
