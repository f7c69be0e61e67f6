"""The one-process diagnostic run (tools/plant_run): the per-phase table of the finished joints."""

import json

import numpy as np

from snake_shape_ros.tools import plant_run


def test_a_short_run_tabulates_the_finished_joints(tmp_path):
    out = tmp_path / 'run.json'
    assert plant_run.main(['--pair', 'short', '--stop-phase', '3', '--out', str(out)]) == 0
    summary = json.loads(out.read_text())
    assert summary['result'] == 'STOPPED' and summary['realism'] == 'hardware'
    rows = {row['phase']: row for row in summary['phases']}
    period = plant_run.params.load_profile('experiment').switching_period_s  # a phase lasts one at least
    assert len(rows[2]['finished_change_mrad']) == 1 and rows[2]['duration_s'] >= period - 1e-9
    # Phase 1 finished joint 1: in phase 2 it stays within a few counts of where it was.
    assert abs(rows[2]['finished_change_mrad'][0]) < 5.0
    assert summary['head_pos_err_max_m'] < 0.01 and np.isfinite(summary['final_joint_err_max_rad'])


def test_gains_are_typed_and_unknown_fields_refused(capsys):
    gains = plant_run._replace_gains(
        plant_run.params.load_profile('experiment'), 'head_deadband_rad=1.0,max_sweeps=2'
    )
    assert gains.head_deadband_rad == 1.0 and gains.max_sweeps == 2 and isinstance(gains.max_sweeps, int)
    assert plant_run.main(['--gains', 'no_such_gain=1']) == 2
    assert 'no_such_gain' in capsys.readouterr().err


def test_head_steps_are_grouped_by_the_longest_lifted_run():
    # Four samples: the head moves 1 mm under a 1-run mode, 3 mm and 4 mm (3-4-5 triangle:
    # 5 mm) under a 2-run mode; the last sample's pattern applies to no step.
    head = np.array([[0.0, 0.0], [0.001, 0.0], [0.001, 0.003], [0.004, 0.007]])
    lifted = np.array([[True, False, False], [True, True, False], [False, True, True], [True, True, True]])
    steps = plant_run.head_steps_by_lifted_run(head, lifted)
    assert steps == {
        '1': {'samples': 1, 'max_mm': 1.0, 'median_mm': 1.0},
        '2': {'samples': 2, 'max_mm': 5.0, 'median_mm': 4.0},
    }


def test_head_tradeoff_runs_each_setting_on_the_plant_and_judges_it(tmp_path):
    from snake_shape_ros.tools import head_tradeoff

    out = tmp_path / 'tradeoff.json'
    args = ['--pair', 'short', '--clearances', '0.0075', '--dead-zones', '1:1', '--seeds', '0', '--jobs', '1']
    assert head_tradeoff.main([*args, '--out', str(out)]) == 0
    data = json.loads(out.read_text())
    (row,) = data['rows']
    assert (row['clearance_m'], row['dead_zone_m'], row['dead_zone_rad']) == (0.0075, 1.0, 1.0)
    # The same run through plant_run directly: the grid only passes the settings on.
    direct = plant_run.run(
        pair='short',
        gains_text='head_deadband_m=1.0,head_deadband_rad=1.0',
        robot_fields={'lift_clearance_m': 0.0075},
    )
    assert row['final_joint_err_max_rad'] == direct['final_joint_err_max_rad']
    targets = data['targets']
    assert row['meets_targets'] == (
        row['result'] == 'SUCCESS'
        and row['head_pos_err_max_m'] <= targets['head_m']
        and row['head_yaw_err_max_rad'] <= targets['yaw_rad']
        and row['final_joint_err_max_rad'] <= targets['final_joint_rad']
        and row['joint_limit_margin_min_rad'] > 0.0
    )
    assert data['provenance']['recorded'] and data['command'].startswith(
        'python -m snake_shape_ros.tools.head_tradeoff'
    )


def test_head_tradeoff_refuses_a_dead_zone_without_its_angle(capsys):
    from snake_shape_ros.tools import head_tradeoff

    assert head_tradeoff.main(['--dead-zones', '0.005']) == 2
    assert 'metres:radians' in capsys.readouterr().err
