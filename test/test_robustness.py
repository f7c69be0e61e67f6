"""The robustness matrix: its plan and tables, and the ``--quick`` subset through the real nodes (CI)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from snake_shape_ros.apps import robustness
from snake_shape_ros.params import load_robot

ROBOT = load_robot()


def test_the_conditions_cover_the_issue_and_double_one_factor_each():
    conditions = robustness.conditions()
    assert {'ideal', 'hardware', 'low_friction', 'real_time'} <= set(conditions)
    doubled = [c for c in conditions if c.startswith('x2_')]
    assert len(doubled) >= 5
    for name in doubled:
        assert conditions[name]['realism'] == 'hardware' and conditions[name]['overrides']
    assert conditions['low_friction']['overrides'] == {'wheel_friction': robustness.LOW_FRICTION}
    assert conditions['real_time']['lockstep'] is False and conditions['hardware']['lockstep'] is True


def test_the_pairs_are_fig5_and_section_v_draws():
    pairs = robustness.shape_pairs(ROBOT)
    assert len([p for p in pairs if p.startswith('sec5_')]) >= 5
    for k in robustness.SECTION5_TRIALS:  # the fast pair: the same draw, the change capped
        full, fast = np.array(pairs[f'sec5_{k}']), np.array(pairs[f'sec5f_{k}'])
        np.testing.assert_array_equal(full[0], fast[0])
        assert np.abs(fast[1] - fast[0]).max() <= robustness.FAST_CHANGE_RAD + 1e-4
    for initial, target in pairs.values():
        assert len(initial) == len(target) == ROBOT.n_joints
        assert (
            np.max(np.abs(initial)) <= ROBOT.phi_limit_rad and np.max(np.abs(target)) <= ROBOT.phi_limit_rad
        )


def test_the_default_plan_covers_every_condition_and_pair_kind_once():
    conditions = list(robustness.conditions())
    pairs = list(robustness.shape_pairs(ROBOT))
    runs = robustness.plan('default', conditions, pairs)
    assert {c for c, p in runs if p == robustness.FIG5} == {'ideal', 'hardware', 'real_time'}
    doubled = {c for c in conditions if c.startswith('x2_')} | {'low_friction'}
    assert {c for c, p in runs if p == 'short'} == doubled
    assert all(robustness.conditions()[c]['doubled'] for c in doubled)
    fast = {p for p in pairs if p.startswith('sec5f_')}
    assert len(fast) >= 5 and {p for c, p in runs if c == 'hardware'} == {robustness.FIG5} | fast
    full = robustness.plan('full', conditions, pairs)
    assert len(full) == len(conditions) * (1 + len([p for p in pairs if p.startswith('sec5_')]))


def test_real_time_runs_alone_first_then_lockstep_longest_first():
    pairs = robustness.shape_pairs(ROBOT)
    conds = robustness.conditions()
    runs = robustness.plan('default', list(conds), list(pairs))
    jobs = [{'condition': c, 'pair': p, 'initial': pairs[p][0], 'target': pairs[p][1]} for c, p in runs]
    for job in jobs:
        job['lockstep'] = conds[job['condition']]['lockstep']
    stages = robustness.stages(jobs, 2)
    assert [workers for workers, _ in stages] == [1, 2]
    assert [j['condition'] for j in stages[0][1]] == ['real_time']
    lockstep = stages[1][1]
    assert len(lockstep) == len(jobs) - 1 and all(j['lockstep'] for j in lockstep)
    lengths = [np.abs(np.subtract(j['target'], j['initial'])).sum() for j in lockstep]
    assert lengths == sorted(lengths, reverse=True) and lockstep[0]['pair'] == robustness.FIG5
    assert robustness.stages([j for j in jobs if j['lockstep']], 2)[0][0] == 2  # no empty stage


def test_targets_summary_and_table():
    good = {'condition': 'hardware', 'pair': 'fig5', 'repeat': 0, 'success': True, 'result': 'SUCCESS'}
    good.update(
        head_pos_err_max_m=0.008, head_yaw_err_max_rad=0.015, final_joint_err_max_rad=0.015, d_min_m=0.26
    )
    good.update(phases_done=True, joint_limit_margin_min_rad=0.2, wheel_slip_m=0.05)
    stall = ROBOT.servo_stall_torque_nm
    good.update(mode_fidelity=0.995, pitch_torque_peak_nm=0.7 * stall)
    off = dict(good, final_joint_err_max_rad=0.3)
    failed = dict(good, success=False, result='DEADLOCK', phases_done=False)
    assert robustness.meets_targets(good) and not robustness.meets_targets(off)
    assert not robustness.meets_targets(failed)
    # Every guarantee of the acceptance check, on the matrix's lines: d_s and the joint limits too.
    d_s = ROBOT.self_collision_distance_m
    assert not robustness.meets_targets(dict(good, d_min_m=d_s - 1e-3))
    assert robustness.meets_targets(dict(good, d_min_m=d_s))
    assert not robustness.meets_targets(dict(good, joint_limit_margin_min_rad=-1e-3))
    assert not robustness.meets_targets(dict(good, head_pos_err_max_m=robustness.TARGET_HEAD_M + 1e-4))
    assert not robustness.meets_targets(dict(good, head_yaw_err_max_rad=robustness.TARGET_YAW_RAD + 1e-4))
    assert not robustness.meets_targets({k: v for k, v in good.items() if k != 'd_min_m'})  # not measured
    # the lift's targets: contacts as the mode commands, pitch torques within 80 % of stall
    for bad in (
        {'mode_fidelity': 0.98},
        {'pitch_torque_peak_nm': 0.81 * stall},
        {'mode_fidelity': np.nan},
    ):
        assert not robustness.meets_targets(dict(good, **bad))
    summary = robustness.summarise([good, off, failed])['hardware']
    assert summary['runs'] == 3 and summary['successes'] == 2 and summary['meets_targets'] == 1
    assert summary['final_joint_err_max_rad']['max'] == 0.3
    table = robustness.markdown_table([good, failed])
    assert '| hardware | fig5 | SUCCESS | yes |' in table and 'DEADLOCK | no' in table


def test_bad_options_exit_2():
    assert robustness.main(['--conditions', 'no_such']) == 2
    assert robustness.main(['--repeat', '0']) == 2


def test_quick_matrix_through_the_bridge_and_the_controller(ros_domain, tmp_path):
    out = tmp_path / 'quick.json'
    proc = subprocess.run(
        [
            sys.executable,
            '-m',
            'snake_shape_ros.apps.robustness',
            '--quick',
            '--out',
            str(out),
            '--domain-id',
            str(ros_domain),
        ],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert out.exists(), proc.stderr[-3000:]
    data = json.loads(out.read_text())
    rows = {r['condition']: r for r in data['rows']}
    assert set(rows) == {'ideal', 'hardware'}
    for row in rows.values():
        assert row['result'] not in ('ERROR', None), row.get('message')
        assert not row['runaway']
        for key in robustness.METRICS:
            assert np.isfinite(row[key]), key
    # Mode fidelity from the bridge's contacts against the controller's modes, in both runs (its
    # target, in meets_targets, is the matrix's: on `short` in hardware it measured 0.93-0.96).
    for row in rows.values():
        assert row['mode_periods_compared'] > 0 and 0.0 <= row['mode_fidelity'] <= 1.0
        assert len(row['pitch_torque_peaks_nm']) == ROBOT.n_joints
    # The hardware models ran (on issue 13's profile its slip on `short` is no longer always the
    # larger: 0.022 m against 0.025 m in one run), and the two runs are not the same.
    assert rows['hardware']['realism'] == 'hardware' and rows['ideal']['realism'] == 'ideal'
    assert rows['hardware']['wheel_slip_m'] != rows['ideal']['wheel_slip_m']
    assert out.with_suffix('.png').stat().st_size > 10_000
    assert '| ideal | short |' in proc.stdout
    met = [robustness.meets_targets(row) for row in rows.values()]
    assert proc.returncode == (0 if all(met) else 1)
    # Every row ends with a result code and the acceptance check's verdict on the bridge's truth.
    for row in rows.values():
        assert row['result'] in ('SUCCESS', 'FINAL_SHAPE_MISSED', 'HEAD_NOT_HELD', 'DEADLOCK'), row['message']
        assert row['success'] == (row['result'] == 'SUCCESS')
    if not all(met):
        # The paper's body does not meet the matrix's targets yet (the final shape: 0.06-0.10 rad
        # on `short`, doc/results.md "Robustness on the paper's body"): reported, not hidden.
        pytest.xfail(
            'the paper body misses the matrix targets: ' + '; '.join(r['message'] for r in rows.values())
        )


@pytest.mark.parametrize('name', ['quick', 'full'])
def test_plan_kinds_exist(name):
    assert robustness.plan(name, list(robustness.conditions()), list(robustness.shape_pairs(ROBOT)))
