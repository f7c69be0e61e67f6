"""Parameter profiles: the paper's Table I and Section VI values, and validation."""

import dataclasses
import math

import pytest
import yaml

from snake_shape_ros import params
from snake_shape_ros.params import ParameterError, RobotParams, ShapeControlParams, from_mapping


def test_robot_table_i():
    robot = params.load_robot()
    assert robot.n_joints == 8
    assert robot.half_link_length_m == pytest.approx(0.091)
    assert robot.phi_limit_rad == pytest.approx(math.pi / 2)
    assert robot.self_collision_distance_m == pytest.approx(0.18)
    assert len(robot.yaw_joint_names) == len(robot.pitch_joint_names) == 8
    assert robot.pitch_commands([True, False] * 4) == [robot.pitch_lifted_rad, robot.pitch_grounded_rad] * 4


def test_paper_profile_table_i():
    g = params.load_profile('paper')
    assert g.sampling_time_s == pytest.approx(0.02)
    assert g.switching_period_s == pytest.approx(3.0)
    assert g.c_phi_rad == pytest.approx(math.pi / 4)
    assert g.d0_m == pytest.approx(0.27)
    assert g.a_l == pytest.approx(2.1)
    assert g.a_c == pytest.approx(670.0)
    assert g.a_s == pytest.approx(2e-3)
    assert g.a_scp == pytest.approx(1e-4)
    assert g.k0_rad == pytest.approx(math.pi / 4)
    assert g.k_eta == pytest.approx(2.0)
    assert g.k_gains == pytest.approx([1.0, 1.0, 0.5, 2.0])
    assert g.u_limit_rad_s == pytest.approx(math.pi / 4)
    assert g.head_pose == pytest.approx([0.0, 0.0, math.pi])


def test_paper_profile_has_none_of_the_additions():
    g = params.load_profile('paper')
    assert not g.hold_compensation
    assert g.head_deadband_m == 0.0 and g.head_deadband_rad == 0.0
    assert g.null_space_rate_limit_rad_s == 0.0
    assert g.input_step_limit_rad_s2 == 0.0
    assert g.max_reliefs_per_phase == 0
    assert g.max_sweeps == 1
    assert not g.cam_waits_for_input_limit
    assert not g.shift_on_cam_tail
    # (17): no desired velocity of the SCP; (27): k_t scales the feedback gain only (the cam runs
    # on time); (19): V_c over j >= 1; (22): the COG merely inside the support polygon.
    assert not g.scp_feedforward and not g.cam_waits_for_k_t
    assert not g.collision_cost_head
    assert g.stability_margin_m == 0.0
    assert g.collision_brake_m == 0.0
    assert not g.transition_support
    assert not g.goal_preview and g.a_g == 0.0


# The simulation profile departs from the paper profile only in these keys (each marked in the YAML).
SIMULATION_CHANGES = {
    'switching_period_s',
    'a_scp',
    'k_gains',
    'null_space_rate_limit_rad_s',
    'input_step_limit_rad_s2',
    'hold_compensation',
    'max_reliefs_per_phase',
    'cam_min_duration_s',  # 1 s / 0.6 rad/s (issue 13); the paper names no cam
    'cam_peak_rate_rad_s',
    'cam_waits_for_input_limit',
    'shift_on_cam_tail',
    'selection',  # fast (issue 12); the paper compares every candidate
    'selection_budget',  # 12000: the fast choice within 1 % of the exhaustive one in 95 % at n = 16
    'selection_mean_gain',  # the ranking's k_eta as the full prediction's (unused by exhaustive)
    'collision_brake_m',  # the self-collision brake (issue 12), off in the paper profile
    'goal_preview',  # the goal preview with its a_g fallback (issue 12), off in the paper profile
    'scp_feedforward',  # the cam's rate in (10); the paper's (17) has none
    'cam_waits_for_k_t',  # the cam advances at k_t / T; the paper's runs on time
    'collision_cost_head',  # V_c also over the head centre, j = 0; the paper's (19) from j = 1
    'stability_margin_m',  # 5 mm inside the support polygon; the paper's (22) asks inside
    'shift_on_convergence',  # (18) at every sample, the switching clock restarts at a shift
    'defer_timeout_s',  # a phase stalled this long is left for a later sweep
    'max_deferrals',
    'limit_guard_rad_s2',  # a common scale of u keeps every joint short of its limit
}


def test_simulation_profile_is_paper_plus_named_changes():
    sim, paper = params.load_profile('simulation'), params.load_profile('paper')
    differ = {f.name for f in dataclasses.fields(sim) if getattr(sim, f.name) != getattr(paper, f.name)}
    assert differ == SIMULATION_CHANGES


def test_experiment_profile_section_vi():
    g = params.load_profile('experiment')
    assert g.sampling_time_s == pytest.approx(0.2)
    assert g.a_c == pytest.approx(67.0)
    assert g.k_gains == pytest.approx([1.0, 1.0, 0.5, 0.5])
    assert g.k_eta == pytest.approx(1.0)
    # The rest as Table I, but Delta T 2 s and u_limit 0.5 rad/s (issue 13: Fig. 5 through
    # pybullet in 54 s; the robot's cam and rates are faster, its input steps bounded).
    paper = params.load_profile('paper')
    for name in ('c_phi_rad', 'd0_m', 'a_l', 'a_s', 'k0_rad'):
        assert getattr(g, name) == pytest.approx(getattr(paper, name)), name
    assert g.switching_period_s == pytest.approx(2.0)
    assert g.u_limit_rad_s == pytest.approx(0.5)
    assert g.input_step_limit_rad_s2 > 0.0
    assert g.transition_support


def test_unknown_profile():
    with pytest.raises(ParameterError, match='unknown profile'):
        params.load_profile('bogus')


@pytest.mark.parametrize(
    ('key', 'value', 'words'),
    [
        ('a_c', -1.0, 'a_c'),
        ('u_limit_rad_s', 0.0, 'u_limit_rad_s'),
        ('k_gains', [1.0, 1.0, 0.5, -2.0], 'k_gains'),
        ('sampling_time_s', float('nan'), 'sampling_time_s'),
        ('mode_table', 'some', 'mode_table'),
        ('min_grounded_wheels', 2, 'min_grounded_wheels'),
        ('max_lifted_run', -1, 'max_lifted_run'),
    ],
)
def test_out_of_range_values(key, value, words):
    with pytest.raises(ParameterError, match=words):
        from_mapping(ShapeControlParams, {key: value}, 'test')


def test_unknown_key():
    with pytest.raises(ParameterError, match='unknown parameter.*a_x'):
        from_mapping(ShapeControlParams, {'a_x': 1.0}, 'test')


def test_wrong_types():
    with pytest.raises(ParameterError, match='a_c'):
        from_mapping(ShapeControlParams, {'a_c': 'lots'}, 'test')
    with pytest.raises(ParameterError, match='min_grounded_wheels'):
        from_mapping(ShapeControlParams, {'min_grounded_wheels': 3.5}, 'test')


def test_cross_field_checks():
    with pytest.raises(ParameterError, match='k_gains'):
        from_mapping(ShapeControlParams, {'k_gains': [1.0, 1.0, 0.5]}, 'test')
    with pytest.raises(ParameterError, match='whole number'):
        from_mapping(ShapeControlParams, {'sampling_time_s': 0.07}, 'test')
    with pytest.raises(ParameterError, match='exceed'):
        from_mapping(ShapeControlParams, {'sampling_time_s': 0.5, 'switching_period_s': 0.2}, 'test')
    # The refinement's target may not sit at (or above) the final line it is judged on.
    for tolerance in (0.02, 0.03):
        with pytest.raises(ParameterError, match='final_tolerance_rad .* below .* accept_final_rad'):
            from_mapping(ShapeControlParams, {'final_tolerance_rad': tolerance, 'accept_final_rad': 0.02}, '')
    assert from_mapping(ShapeControlParams, {'final_tolerance_rad': 0.019, 'accept_final_rad': 0.02}, 't')


def test_every_profile_aims_below_its_final_line():
    for name in params.PROFILES:
        g = params.load_profile(name)
        assert g.final_tolerance_rad <= 0.5 * g.accept_final_rad
        assert g.head_deadband_m <= 0.5 * g.accept_head_position_m
        assert g.head_deadband_rad <= 0.5 * g.accept_head_yaw_rad


def test_good_mapping_builds():
    g = from_mapping(ShapeControlParams, {'a_c': 100, 'k_gains': [1, 1, 1, 1]}, 'test')
    assert g.a_c == 100.0
    assert isinstance(g.a_c, float)
    assert g.k_gains == [1.0, 1.0, 1.0, 1.0]


def test_robot_names_must_match_the_count(tmp_path):
    robot = dataclasses.asdict(params.load_robot())
    robot['yaw_joint_names'] = robot['yaw_joint_names'][:7]
    path = tmp_path / 'robot.yaml'
    path.write_text(yaml.safe_dump({'robot': robot}))
    with pytest.raises(ParameterError, match='yaw_joint_names'):
        params.load_robot(path)
    with pytest.raises(ParameterError, match='unknown'):
        from_mapping(RobotParams, {**dataclasses.asdict(params.load_robot()), 'colour': 'red'}, 'test')


def test_spec_metadata_for_ros_parameters():
    meta = {f.name: f.metadata for f in dataclasses.fields(ShapeControlParams)}
    assert meta['a_c']['low'] == 0.0
    assert meta['mode_table']['choices'] == ('all', 'paper_table_ii')
    assert all(m['description'] for m in meta.values())


@pytest.mark.parametrize('data', [{'a_c': True}, {'k_gains': [True, 1.0, 0.5, 2.0]}])
def test_boolean_for_a_number_is_refused(data):
    with pytest.raises(ParameterError):
        from_mapping(ShapeControlParams, data, 'test')


def test_overrides_are_typed_and_validated():
    g = params.load_profile('paper')
    changed = params.with_overrides(
        g, ['scp_feedforward=true', 'stability_margin_m=0.005', 'k_gains=[1, 1, 1, 1]']
    )
    assert changed.scp_feedforward is True and changed.stability_margin_m == 0.005
    assert changed.k_gains == [1.0, 1.0, 1.0, 1.0] and g.k_gains == [1.0, 1.0, 0.5, 2.0]
    assert params.with_overrides(g, []) == g
    for bad, words in [
        ('scp_feedforward=1', 'wrong type'),
        ('stability_margin_m=-1', 'below'),
        ('no_such=1', 'unknown'),
        ('scp_feedforward', 'NAME=VALUE'),
    ]:
        with pytest.raises(ParameterError, match=words):
            params.with_overrides(g, [bad])
