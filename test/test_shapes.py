"""Named shapes: config/shapes.yaml, its formulas, the checks on load and the commands that take names."""

import math
import textwrap

import numpy as np
import pytest
from core_reference import FIG5_PHI0, FIG5_TARGET, centres, min_distance

from snake_shape_ros import params, shapes
from snake_shape_ros.apps import cli
from snake_shape_ros.core import stability
from snake_shape_ros.core.model import SnakeModel

ROBOT = params.load_robot()
SHAPES = shapes.load_shapes()
# What issue 14 asks for: the Fig. 5 shapes, straight, arcs, an S, a U, gait start poses.
REQUIRED = ('fig5_initial', 'fig5_target', 'straight', 'arc_90_right', 's_curve', 'u_turn')
REQUIRED += ('lateral_undulation',)


def test_the_package_ships_the_asked_shapes_in_file_order():
    assert set(REQUIRED) <= set(SHAPES)
    assert list(SHAPES)[:3] == ['fig5_initial', 'fig5_target', 'straight']


@pytest.mark.parametrize('name', list(SHAPES))
def test_every_shape_is_within_the_limits_and_free_of_self_collision(name):
    """Checked again with the independent loops of core_reference, and the reported figures too."""
    shape = SHAPES[name]
    phi = np.array(shape.angles)
    assert phi.shape == (ROBOT.n_joints,)
    assert np.abs(phi).max() <= ROBOT.phi_limit_rad
    d_min = min_distance(centres([0.0, 0.0, 0.0], phi, ROBOT.half_link_length_m))
    assert d_min >= ROBOT.self_collision_distance_m
    assert shape.d_min_m == pytest.approx(d_min, abs=1e-9)
    assert shape.phi_max_rad == pytest.approx(np.abs(phi).max())
    assert shape.description and shape.source and '\n' not in shape.description + shape.source


def test_fig5_shapes_are_the_papers():
    np.testing.assert_array_equal(SHAPES['fig5_initial'].angles, FIG5_PHI0)
    np.testing.assert_array_equal(SHAPES['fig5_target'].angles, FIG5_TARGET)


def test_bends_known_answers():
    """An arc: every joint the same, the tail turned by the whole bend; a U: the tail antiparallel."""
    np.testing.assert_allclose(SHAPES['arc_90_right'].angles, [math.pi / 16] * 8)
    np.testing.assert_allclose(SHAPES['arc_90_left'].angles, [-math.pi / 16] * 8)
    np.testing.assert_allclose(SHAPES['s_curve'].angles, [math.pi / 4] * 4 + [-math.pi / 4] * 4)
    u_turn = np.array(SHAPES['u_turn'].angles)
    assert np.all(u_turn[[0, 1, 6, 7]] == 0.0) and u_turn.sum() == pytest.approx(math.pi)
    two_bends = shapes.bends_angles(4, [[1, 2, 90], [4, 4, -30]])
    np.testing.assert_allclose(two_bends, [0.25 * math.pi] * 2 + [0, -math.pi / 6])


def test_positive_angles_lay_the_body_along_a_right_hand_curve():
    """Head at the origin facing +x: the body trails to -x and, for positive angles, to -y (the right)."""
    body = centres([0.0, 0.0, 0.0], SHAPES['arc_90_right'].angles, ROBOT.half_link_length_m)
    assert body[-1, 0] < 0.0 and body[-1, 1] < 0.0


def test_serpenoid_sampling_equals_the_closed_form():
    """phi_i = -2 alpha_w sin(pi K / (n + 1)) sin(2 pi K i / (n + 1) + psi) + c / (n + 1)."""
    n, alpha, waves, psi, c = 8, 45.0, 1.0, 20.0, 90.0
    i = np.arange(1, n + 1)
    closed = -2.0 * math.radians(alpha) * math.sin(math.pi * waves / (n + 1)) * np.sin(
        2.0 * math.pi * waves * i / (n + 1) + math.radians(psi)
    ) + math.radians(c) / (n + 1)
    np.testing.assert_allclose(shapes.serpenoid_angles(n, alpha, waves, psi, c), closed, atol=1e-12)
    # One whole wave without a turn: the tail heads where the head does.
    assert sum(SHAPES['lateral_undulation'].angles) == pytest.approx(0.0, abs=1e-12)
    assert sum(SHAPES['lateral_undulation_turning'].angles) == pytest.approx(math.radians(90.0) * 8 / 9)


def test_head_raise_prep_keeps_the_claimed_stability_margin():
    """With wheel pairs 1-2 lifted (the neck raised) the centre of gravity stays >= 90 mm inside (22)."""
    model = SnakeModel.from_params(ROBOT)
    phi = np.array(SHAPES['head_raise_prep'].angles)
    lifted = [True, True] + [False] * 6
    grounded = np.logical_not(lifted)
    w = np.zeros(3)
    points = stability.contact_points(model, w, phi, grounded, ROBOT.track_m)
    margin = stability.support_margin(points, stability.centre_of_gravity(model, w, phi))
    assert margin >= 0.09
    assert '96 mm' in SHAPES['head_raise_prep'].description and round(1e3 * margin) == 96
    assert phi[0] == phi[1] == 0.0


def _load(tmp_path, body: str):
    path = tmp_path / 'shapes.yaml'
    path.write_text(textwrap.dedent(body), encoding='utf-8')
    return shapes.load_shapes(path, ROBOT)


GOOD = '    description: one line\n    source: here\n'


@pytest.mark.parametrize(
    ('entry', 'words'),
    [
        (GOOD + '    angles: [0, 0, 0, 0, 0, 0, 0, 1.7]\n', 'phi_8 = 1.700 rad is outside'),
        (GOOD + '    angles: [0, 0]\n', '2 joint angles for 8 joints'),
        (GOOD + '    bends: [[1, 8, 340]]\n', 'self-collision'),
        (GOOD + '    angles: [0, 0, 0, 0, 0, 0, 0, 0]\n    bends: [[1, 8, 90]]\n', 'exactly one of'),
        (GOOD, 'exactly one of'),
        (GOOD + '    bends: [[0, 8, 90]]\n', 'need 1 <= first <= last <= 8'),
        (GOOD + '    bends: [[1, 5, 90], [4, 8, 90]]\n', 'overlaps'),
        (GOOD + '    bends: [[1, 8, ninety]]\n', 'turn_deg is not a number'),
        (GOOD + '    serpenoid: {winding_angle_deg: 45}\n', 'serpenoid: a mapping'),
        (GOOD + '    angles: [a, 0, 0, 0, 0, 0, 0, 0]\n', 'angles: a list of numbers'),
        (GOOD + '    angles: [0, 0, 0, 0, 0, 0, 0, 0]\n    colour: red\n', 'unknown field(s) colour'),
        ('    source: here\n    angles: [0, 0, 0, 0, 0, 0, 0, 0]\n', 'description must be one line'),
    ],
)
def test_a_bad_shape_is_refused_with_file_shape_and_reason(tmp_path, entry, words):
    with pytest.raises(params.ParameterError) as caught:
        _load(tmp_path, 'shapes:\n  bad_one:\n' + entry)
    text = str(caught.value)
    assert 'shapes.yaml' in text and "'bad_one'" in text and words in text, text


@pytest.mark.parametrize(
    ('body', 'words'), [('other: 1\n', 'no "shapes" mapping'), ('[1, 2\n', 'not valid YAML')]
)
def test_a_bad_file_is_refused(tmp_path, body, words):
    with pytest.raises(params.ParameterError, match=words):
        _load(tmp_path, body)


def test_shape_argument_takes_names_and_angles():
    assert cli.shape_argument('u_turn') == list(SHAPES['u_turn'].angles)
    assert cli.shape_argument('-0.5,0.25') == [-0.5, 0.25]
    with pytest.raises(Exception, match="unknown shape 'nope'; the shapes are: fig5_initial, "):
        cli.shape_argument('nope')
    with pytest.raises(Exception, match="'nan' is not finite"):
        cli.shape_argument('nan')


def test_a_bad_package_file_is_a_one_line_command_error(monkeypatch, capsys):
    from snake_shape_ros.apps import simulate

    def broken():
        raise params.ParameterError("config/shapes.yaml: shape 'x': self-collision")

    monkeypatch.setattr(shapes, 'package_shapes', broken)
    with pytest.raises(SystemExit) as caught:
        simulate.build_parser().parse_args(['--initial', 'straight', '--target', 'u_turn'])
    assert caught.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "shape 'x': self-collision" in err[0]


def test_simulate_and_demo_take_names():
    from snake_shape_ros.apps import demo, simulate

    options = simulate.build_parser().parse_args(['--initial', 'fig5_initial', '--target', 's_curve'])
    assert options.initial == list(FIG5_PHI0) and options.target == list(SHAPES['s_curve'].angles)
    options = demo.build_parser().parse_args([])
    assert options.initial == list(FIG5_PHI0) and options.target == list(FIG5_TARGET)
    options = demo.build_parser().parse_args(['--target', 'lateral_undulation'])
    assert options.target == list(SHAPES['lateral_undulation'].angles)


def test_change_shape_list_prints_every_shape_without_a_server(capsys):
    from snake_shape_ros.apps import change_shape_client

    assert change_shape_client.run(['--list']) == change_shape_client.EXIT_OK
    out = capsys.readouterr().out
    for shape in SHAPES.values():
        assert f'{shape.name}: {shape.description}' in out
        assert shapes.format_angles(shape.angles) in out


def test_change_shape_goal_carries_the_angles_of_a_name():
    from snake_shape_ros.apps import change_shape_client

    args = change_shape_client.build_parser().parse_args(['--target', 'c_shape', '--head', '-0.1,0.2,3.1'])
    goal = change_shape_client.make_goal(args)
    np.testing.assert_allclose(goal.target_joint_angles, SHAPES['c_shape'].angles)
    assert (goal.head_x, goal.head_y, goal.head_yaw, goal.use_head_pose) == (-0.1, 0.2, 3.1, True)


def test_straight_and_arcs_are_flagged_singular():
    """Every wheel axis parallel (straight) or through the arc's centre: A of (1) loses rank."""
    singular = {name for name, shape in SHAPES.items() if shape.singular}
    assert singular == {'straight', 'arc_90_right', 'arc_90_left', 'c_shape', 'coil_270'}


def test_plot_shapes_draws_shapes(tmp_path):
    from snake_shape_ros.apps import plots

    some = {name: SHAPES[name] for name in ('fig5_initial', 'u_turn', 'lateral_undulation')}
    path = plots.plot_shapes(some, ROBOT, tmp_path / 'shapes.png')
    data = path.read_bytes()
    assert data[:8] == b'\x89PNG\r\n\x1a\n' and len(data) > 20_000


def test_a_transition_into_a_named_shape_succeeds_with_the_head_held():
    """One run of tools/shape_transitions: the proposed method reaches the gait start pose."""
    from snake_shape_ros.tools import shape_transitions

    run = shape_transitions.run_one(('simulation', 'fig5_initial', 'lateral_undulation_turning'))
    assert run['success'] and run['result'] == 'SUCCESS'
    assert run['head_pos_err_max_m'] < 1e-3 and run['final_joint_err_max_rad'] < 0.01
    assert run['d_min_m'] >= ROBOT.self_collision_distance_m
