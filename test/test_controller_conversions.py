"""Message conversions of the controller (known answers, no ROS graph)."""

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Quaternion

from snake_shape_ros.ros.conversions import (
    BadMessageError,
    float64_array,
    float64_values,
    joint_positions,
    joint_state,
    planar_pose,
    pose_stamped,
    quaternion_from_yaw,
    yaw_from_quaternion,
)
from snake_shape_ros.ros.markers import shape_markers


@pytest.mark.parametrize('yaw', [0.0, 0.3, -1.2, math.pi - 1e-9, -math.pi / 2])
def test_yaw_round_trip(yaw):
    assert yaw_from_quaternion(quaternion_from_yaw(yaw)) == pytest.approx(yaw, abs=1e-9)


def test_yaw_of_a_non_unit_and_a_tilted_quaternion():
    q = quaternion_from_yaw(0.7)
    scaled = Quaternion(x=0.0, y=0.0, z=3 * q.z, w=3 * q.w)
    assert yaw_from_quaternion(scaled) == pytest.approx(0.7)
    # q = q_yaw(90 deg) * q_roll(0.1 rad): the heading stays exactly 90 deg
    a, c, d = math.sqrt(0.5), math.sin(0.05), math.cos(0.05)
    tilted = Quaternion(x=a * c, y=a * c, z=a * d, w=a * d)
    assert yaw_from_quaternion(tilted) == pytest.approx(math.pi / 2, abs=1e-9)
    with pytest.raises(BadMessageError, match='zero length'):
        yaw_from_quaternion(Quaternion(x=0.0, y=0.0, z=0.0, w=0.0))
    with pytest.raises(BadMessageError, match='non-finite'):
        yaw_from_quaternion(Quaternion(x=0.0, y=0.0, z=math.nan, w=1.0))


def test_planar_pose_round_trip_and_nan():
    msg = pose_stamped(Time(sec=1), 'world', [0.5, -0.25, 2.0])
    assert np.allclose(planar_pose(msg), [0.5, -0.25, 2.0])
    msg.pose.position.y = math.inf
    with pytest.raises(BadMessageError, match='position'):
        planar_pose(msg)


def test_joint_positions_any_order_extra_missing_nan():
    msg = joint_state(Time(), ['b', 'extra', 'a'], [2.0, 9.0, 1.0])
    assert joint_positions(msg, ['a', 'b']).tolist() == [1.0, 2.0]
    with pytest.raises(BadMessageError, match=r'missing joint\(s\) c'):
        joint_positions(msg, ['a', 'c'])
    msg.position[2] = math.nan
    with pytest.raises(BadMessageError, match='non-finite position of a'):
        joint_positions(msg, ['a', 'b'])
    short = joint_state(Time(), ['a', 'b'], [1.0])
    with pytest.raises(BadMessageError, match='2 names but 1 positions'):
        joint_positions(short, ['a'])
    twice = joint_state(Time(), ['a', 'a'], [1.0, 2.0])
    with pytest.raises(BadMessageError, match='twice'):
        joint_positions(twice, ['a'])


def test_float64_array_refuses_nan():
    msg = float64_array([0.1, -0.2], 'yaw')
    assert list(msg.data) == [0.1, -0.2] and msg.layout.dim[0].size == 2
    assert float64_values(msg, 2).tolist() == [0.1, -0.2]
    with pytest.raises(BadMessageError):
        float64_array([0.0, math.nan])
    with pytest.raises(BadMessageError, match='expected 3'):
        float64_values(msg, 3)


def test_shape_markers_layout():
    centres = np.array([[0.0, 0.0], [0.1, 0.0], [0.2, 0.0]])
    msg = shape_markers(Time(), 'world', centres, [True, False], [[0, 0], [1, 0], [0, 1]], [0.1, 0.0])
    body, wheels, polygon, cog = msg.markers
    assert [m.id for m in msg.markers] == [0, 1, 2, 3]
    assert len(body.points) == 3 and len(wheels.points) == 2
    assert wheels.colors[0].r > wheels.colors[0].g and wheels.colors[1].g > wheels.colors[1].r
    assert len(polygon.points) == 4 and polygon.points[-1] == polygon.points[0]
    assert cog.pose.position.x == pytest.approx(0.1)
