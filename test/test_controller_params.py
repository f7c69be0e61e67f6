"""Controller parameters: declared from params.py metadata, defaults from controller.yaml, validated."""

import dataclasses

import numpy as np
import pytest
import yaml
from controller_harness import Harness
from kinematic_standin import FIG5_TARGET
from rcl_interfaces.msg import ParameterType
from rclpy.exceptions import InvalidParameterValueException
from rclpy.parameter import Parameter

from snake_shape_ros import params as P  # noqa: N812
from snake_shape_ros.ros import params as ros_params

YAML = P.controller_parameters()


def test_descriptor_types_and_ranges():
    d = ros_params.make_descriptor('x', 0.5, 'a rate [rad/s]', 0.0, 2.0)
    assert d.type == ParameterType.PARAMETER_DOUBLE
    assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == (0.0, 2.0)
    d = ros_params.make_descriptor('n', 3, 'count', 3, 32)
    assert d.type == ParameterType.PARAMETER_INTEGER and d.integer_range[0].to_value == 32
    d = ros_params.make_descriptor('m', 'all', 'table', choices=('all', 'paper_table_ii'))
    assert d.type == ParameterType.PARAMETER_STRING and 'paper_table_ii' in d.additional_constraints
    d = ros_params.make_descriptor('k', [1.0, 2.0], 'gains', 0.0, 100.0)
    assert d.type == ParameterType.PARAMETER_DOUBLE_ARRAY and not d.floating_point_range
    assert '[0.0, 100.0]' in d.additional_constraints
    assert ros_params.coerce(670, 1.0) == 670.0 and isinstance(ros_params.coerce(670, 1.0), float)


def test_every_profile_field_declared_with_yaml_defaults(harness):
    node = harness.start(standin=False, relaxed=False).node
    for profile in P.PROFILES:
        for f in dataclasses.fields(P.ShapeControlParams):
            name = f'{profile}.{f.name}'
            assert node.has_parameter(name), name
            value = node.get_parameter(name).value
            expected = YAML[profile][f.name]
            assert (list(value) if isinstance(expected, list) else value) == expected, name
            desc = node.describe_parameters([name])[0]
            assert desc.description == f.metadata['description']
    assert node.get_parameter('experiment.sampling_time_s').value == 0.2
    for name in (
        'profile',
        'method',
        'robot_config',
        'head_frame_id',
        'sensor_timeout_s',
        'default_time_limit_s',
    ):
        assert node.has_parameter(name), name
    assert node.get_parameter('sensor_timeout_s').value == YAML['sensor_timeout_s']
    assert node.describe_parameters(['sensor_timeout_s'])[0].floating_point_range[0].to_value == 10.0


@pytest.mark.parametrize(
    ('name', 'value', 'words'),
    [
        ('experiment.a_c', -1.0, ''),
        ('experiment.mode_table', 'bogus', 'not one of'),
        ('experiment.switching_period_s', 3.1, 'whole number'),
        ('experiment.k_gains', [1.0, 2.0], 'k_gains'),
        ('simulation.k_gains', [1.0, 1.0, 1.0, 500.0], 'above'),
        ('sensor_timeout_s', 0.0, ''),
        ('method', 'magic', 'not one of'),
        ('profile', 'fast', 'not one of'),
        ('robot_config', '/tmp/robot.yaml', ''),
    ],
)
def test_bad_values_are_refused(harness, name, value, words):
    node = harness.start(standin=False).node
    before = node.get_parameter(name).value
    result = node.set_parameters([Parameter(name, value=value)])[0]
    assert not result.successful and words in result.reason, result.reason
    after = node.get_parameter(name).value
    assert (list(after) if isinstance(before, list) else after) == (
        list(before) if isinstance(before, list) else before
    )


def test_gains_locked_during_a_goal(harness):
    h = harness.start()
    node = h.node
    assert node.set_parameters([Parameter('experiment.a_c', value=50.0)])[0].successful
    handle = h.send(FIG5_TARGET)
    h.spin(0.5)
    for name, value in (('experiment.a_c', 60.0), ('profile', 'simulation'), ('method', 'naive')):
        result = node.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful and 'goal is running' in result.reason, name
    assert node.set_parameters([Parameter('simulation.a_c', value=600.0)])[0].successful, 'inactive profile'
    h.cancel(handle)
    h.result(handle)
    assert node.set_parameters([Parameter('profile', value='simulation')])[0].successful
    assert node._timer.timer_period_ns == 20_000_000
    assert node.set_parameters([Parameter('idle_hold', value=True)])[0].successful  # count the ticks
    mark = len(h.standin.yaw_log)
    h.spin(1.0)
    rate = len(h.standin.yaw_log) - mark
    # 50 expected; the slack is for a loaded 2-core machine (the 5 Hz profile gives 5)
    assert 20 <= rate <= 60, f'{rate} commands in 1 s after switching to the 0.02 s profile'


def test_params_file_and_bad_overrides(ros_domain, tmp_path):
    data = yaml.safe_load((P.config_dir() / 'controller.yaml').read_text())
    data['controller']['ros__parameters']['profile'] = 'simulation'
    data['controller']['ros__parameters']['simulation']['a_c'] = 500.0
    path = tmp_path / 'controller.yaml'
    path.write_text(yaml.safe_dump(data))
    h = Harness(args=['--ros-args', '--params-file', str(P.config_dir() / 'controller.yaml')], namespace='')
    try:
        node = h.start(standin=False).node
        assert node.get_parameter('profile').value == YAML['profile'] and node._period_s == 0.2
    finally:
        h.close()
    # the file's key `controller` matches the node /controller (no namespace), as in ROS
    h = Harness(args=['--ros-args', '--params-file', str(path)], namespace='')
    try:
        node = h.start(standin=False).node
        assert node.get_parameter('profile').value == 'simulation'
        assert node.get_parameter('simulation.a_c').value == 500.0
        assert node._period_s == 0.02
    finally:
        h.close()
    h = Harness()
    try:
        with pytest.raises((P.ParameterError, InvalidParameterValueException)):
            h.start({'experiment.a_c': -5.0}, standin=False)
        with pytest.raises(P.ParameterError):
            h.start({'experiment.switching_period_s': 3.1}, standin=False)
    finally:
        h.node = None
        h.close()


def test_period_statistics_known_answer():
    from snake_shape_ros.tools.measure_jitter import period_statistics

    stats = period_statistics([0.0, 0.2, 0.4, 0.7, 0.8], nominal_s=0.2)
    assert stats['intervals'] == 4 and stats['mean_s'] == pytest.approx(0.2)
    assert stats['max_s'] == pytest.approx(0.3) and stats['min_s'] == pytest.approx(0.1)
    assert stats['max_deviation_s'] == pytest.approx(0.1) and stats['late_over_10pct'] == pytest.approx(0.5)
    assert stats['std_s'] == pytest.approx(np.std([0.2, 0.2, 0.3, 0.1]))
