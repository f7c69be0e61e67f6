"""The acceptance check applied by the simulator, the benchmark, simulate, the demo and the matrix.

Known answers: a run judged on pass lines tighter than what it did breaks exactly the guarantee
whose line moved, with the figures recomputed here from the run's own log.
"""

import dataclasses

import numpy as np
import pytest
from core_reference import FIG5_PHI0, FIG5_TARGET

from snake_shape_ros import params
from snake_shape_ros.apps import benchmark, demo
from snake_shape_ros.apps import simulate as simulate_cli
from snake_shape_ros.core import acceptance, geometry
from snake_shape_ros.core.controller import ShapeController
from snake_shape_ros.core.model import SnakeModel
from snake_shape_ros.core.simulator import simulate
from snake_shape_ros.core.status import ResultCode

ROBOT = params.load_robot()
GAINS = params.load_profile('simulation')


@pytest.fixture(scope='module')
def fig5():
    result = simulate(ShapeController(ROBOT, GAINS), FIG5_PHI0, FIG5_TARGET)
    return result, result.log.arrays()


def test_the_run_is_judged_from_the_plant_state(fig5):
    result, data = fig5
    assert result.success and result.result == ResultCode.SUCCESS and result.broken == ()
    phi, w = data['phi'], data['w']
    # The evidence is the plant's: every logged sample, recomputed here.
    assert result.joint_limit_margin_min_rad == pytest.approx(ROBOT.phi_limit_rad - np.abs(phi).max())
    assert result.final_joint_err_max_rad == pytest.approx(np.abs(phi[-1] - FIG5_TARGET).max())
    head = np.hypot(w[:, 0] - GAINS.head_pose[0], w[:, 1] - GAINS.head_pose[1]).max()
    assert result.head_pos_err_max_m == pytest.approx(head)
    model = SnakeModel.from_params(ROBOT)
    d_min = geometry.min_self_distance(model.link_centres(w, phi)).min()
    assert result.d_min_m == pytest.approx(d_min)


@pytest.mark.parametrize(
    ('change', 'broken', 'code'),
    [
        ('accept_final_rad', 'final_shape', ResultCode.FINAL_SHAPE_MISSED),
        ('accept_head_position_m', 'head', ResultCode.HEAD_NOT_HELD),
        ('accept_head_yaw_rad', 'head', ResultCode.HEAD_NOT_HELD),
    ],
)
def test_a_line_below_the_run_breaks_that_guarantee_alone(fig5, change, broken, code):
    result, _ = fig5
    figure = {
        'accept_final_rad': result.final_joint_err_max_rad,
        'accept_head_position_m': result.head_pos_err_max_m,
        'accept_head_yaw_rad': result.head_yaw_err_max_rad,
    }[change]
    assert figure > 0.0
    # Half the run's own figure: the line is below what the plant did, the controller unchanged
    # (one sweep, so final_tolerance_rad starts no refinement; it stays below the final line, as
    # the profile check asks).
    tighter = {change: 0.5 * figure, 'final_tolerance_rad': min(GAINS.final_tolerance_rad, 0.25 * figure)}
    gains = dataclasses.replace(GAINS, **tighter)
    params.validate(gains)
    again = simulate(ShapeController(ROBOT, gains), FIG5_PHI0, FIG5_TARGET, record=False)
    assert again.controller_result == ResultCode.SUCCESS
    assert again.broken == (broken,) and again.result == code and not again.success
    assert 'not accepted' in again.message
    # At the run's own figure the line holds: no pass line is set at what it measures.
    at_line = dataclasses.replace(GAINS, **dict(tighter, **{change: figure}))
    assert simulate(ShapeController(ROBOT, at_line), FIG5_PHI0, FIG5_TARGET, record=False).success


def test_a_deadlock_keeps_its_code_and_breaks_the_phases():
    # A time limit below the run's length: the phases do not finish.
    result = simulate(ShapeController(ROBOT, GAINS), FIG5_PHI0, FIG5_TARGET, record=False, time_limit_s=5.0)
    assert result.result == ResultCode.TIMEOUT == result.controller_result
    assert 'phases' in result.broken and not result.success


def _trial(k, result, broken, success):
    return {
        'trial': k,
        'success': success,
        'result': result,
        'controller_result': 'DEADLOCK' if result == 'DEADLOCK' else 'SUCCESS',
        'elapsed_s': 30.0 + k,
        'broken': broken,
        'head_pos_err_max_m': 1e-5,
        'head_yaw_err_max_rad': 1e-5,
        'final_joint_err_max_rad': 1e-3,
        'phi_max_rad': 1.5,
        'joint_limit_violations': 0,
        'joint_limit_margin_min_rad': 0.07 - 0.01 * k,
        'd_min_m': 0.2,
        'max_input_step_rad_s': 0.05,
        'max_switch_step_rad_s': 0.01,
        'max_lateral_slip_m_s': 1e-4,
        'phase1_selection_s': [0.02],
        'phase1_selection_cpu_s': [0.01],
        'phase1_selection_work': [400],
        'selection_s_by_phase': {'1': [0.02]},
        'control_step_median_s': 3e-4,
        'control_step_max_s': 1e-3,
        'phase_elapsed_s': [2.0, 4.0],
    }


def test_benchmark_counts_accepted_trials_per_guarantee():
    trials = [
        _trial(0, 'SUCCESS', [], True),
        _trial(1, 'FINAL_SHAPE_MISSED', ['final_shape'], False),
        _trial(2, 'HEAD_NOT_HELD', ['head', 'final_shape'], False),
        _trial(3, 'DEADLOCK', ['final_shape', 'phases'], False),
    ]
    summary = benchmark.summarise(trials, wall_s=1.0, n_modes_phase1=99)
    counts = summary['acceptance']
    assert counts['accepted'] == summary['successes'] == 1
    assert counts['broken'] == {
        'joint_limit': 0,
        'self_distance': 0,
        'head': 1,
        'final_shape': 3,
        'phases': 1,
    }
    assert counts['results'] == {'DEADLOCK': 1, 'FINAL_SHAPE_MISSED': 1, 'HEAD_NOT_HELD': 1, 'SUCCESS': 1}
    assert counts['trials'] == 4 and counts['guarantees']['final_shape'] == {'accepted': 1, 'trials': 4}
    assert counts['guarantees']['joint_limit'] == {'accepted': 4, 'trials': 4}
    # The paper's success: the phases ran out in the three trials whose controller said SUCCESS.
    assert counts['phases_done'] == {'trials': 3, 'elapsed_s': {'min': 30.0, 'median': 31.0, 'max': 32.0}}
    assert summary['failed_trials'] == [1, 2, 3]
    assert summary['joint_limit_margin_min_rad'] == pytest.approx(0.04)


def test_benchmark_trial_record_carries_the_verdict():
    benchmark._worker.update(robot=ROBOT, controller=ShapeController(ROBOT, GAINS))
    record = benchmark.run_trial((0, 0))
    assert record['success'] is (record['result'] == 'SUCCESS')
    assert record['controller_result'] in {c.name for c in ResultCode}
    evidence = acceptance.evidence_from_figures(
        {**record, 'phases_done': record['controller_result'] == 'SUCCESS'}
    )
    verdict = acceptance.judge(evidence, acceptance.AcceptanceLimits.from_params(ROBOT, GAINS))
    assert list(verdict.broken) == record['broken'] and verdict.accepted is record['success']


def test_simulate_exits_1_unless_accepted(capsys):
    fig5 = ['--initial', 'fig5_initial', '--target', 'fig5_target', '--quiet']
    assert simulate_cli.main(fig5) == 0
    # The naive baseline reaches the shape and loses the head: not accepted.
    assert simulate_cli.main([*fig5, '--method', 'naive']) == 1
    out = capsys.readouterr().out
    assert 'HEAD_NOT_HELD' in out and 'head moved' in out


def test_phases_done_reads_the_result_codes():
    assert acceptance.phases_done(ResultCode.SUCCESS)
    for code in acceptance.BROKEN_CODE.values():
        assert acceptance.phases_done(code)
    for code in (ResultCode.DEADLOCK, ResultCode.TIMEOUT, ResultCode.CANCELED, ResultCode.INVALID_GOAL):
        assert not acceptance.phases_done(code)


GOOD_RUN = {
    'node_code': int(ResultCode.SUCCESS),
    'phases_done': True,
    'final_joint_err_max_rad': 0.005,
    'head_pos_err_max_m': 0.004,
    'head_yaw_err_max_rad': 0.01,
    'joint_limit_margin_min_rad': 0.1,
    'd_min_m': 0.25,
}


def test_demo_judges_the_bridge_truth_not_the_node_word():
    limits = acceptance.AcceptanceLimits.from_params(ROBOT, GAINS)
    assert demo.judge_run('proposed', GOOD_RUN, limits)['success']
    # The node said SUCCESS, the ground truth says the head left: HEAD_NOT_HELD.
    moved = dict(GOOD_RUN, head_pos_err_max_m=GAINS.accept_head_position_m * 1.5)
    verdict = demo.judge_run('proposed', moved, limits)
    assert not verdict['success'] and verdict['result'] == 'HEAD_NOT_HELD' and verdict['broken'] == ['head']
    # The naive baseline is not asked to hold the head, but every other guarantee.
    assert demo.judge_run('naive', moved, limits)['success']
    past = dict(moved, joint_limit_margin_min_rad=-0.01)
    assert demo.judge_run('naive', past, limits)['result'] == 'JOINT_LIMIT_PASSED'
    # The node's own failure code stands when its phases did not finish.
    stuck = dict(GOOD_RUN, node_code=int(ResultCode.DEADLOCK), phases_done=False)
    assert demo.judge_run('proposed', stuck, limits)['result'] == 'DEADLOCK'
    # A node that judged HEAD_NOT_HELD on its own sensors while the truth held: accepted.
    node_strict = dict(GOOD_RUN, node_code=int(ResultCode.HEAD_NOT_HELD))
    assert demo.judge_run('proposed', node_strict, limits)['result'] == 'SUCCESS'
