"""Conversions between ROS messages and the core's plain numbers (SI units, numpy arrays).

Every function refuses what must not reach a controller: a non-finite number, a zero
quaternion, a joint-state message without a configured joint.  Shared by the controller,
the simulation bridge, the Dynamixel driver and the tests.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from geometry_msgs.msg import PoseStamped, Quaternion
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

# Latched status: the newest message only, kept for subscribers that join later.
LATCHED_QOS = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)


class BadMessageError(ValueError):
    """A message that cannot be used: non-finite values, missing joints, a bad quaternion."""


def yaw_from_quaternion(q) -> float:
    """Return the planar yaw [rad] (rotation about z) of a quaternion, in (-pi, pi].

    Parameters
    ----------
    q : geometry_msgs.msg.Quaternion
        Any unit or non-unit quaternion; the yaw of its normalised form is returned.

    Raises
    ------
    BadMessageError
        When a component is not finite or the quaternion has zero length.
    """
    values = (q.x, q.y, q.z, q.w)
    if not all(math.isfinite(v) for v in values):
        raise BadMessageError('orientation has a non-finite component')
    norm = math.sqrt(sum(v * v for v in values))
    if norm < 1e-9:
        raise BadMessageError('orientation quaternion has zero length')
    x, y, z, w = (v / norm for v in values)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quaternion_from_yaw(yaw: float) -> Quaternion:
    """Return the quaternion of a rotation by ``yaw`` [rad] about z."""
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0))


def planar_pose(msg: PoseStamped) -> np.ndarray:
    """Return w = [x0, y0, theta0] [m, m, rad] of a PoseStamped (z and tilt ignored).

    Raises
    ------
    BadMessageError
        When the position or the orientation is not finite, or the quaternion is zero.
    """
    p = msg.pose.position
    if not all(math.isfinite(v) for v in (p.x, p.y, p.z)):
        raise BadMessageError('position has a non-finite component')
    return np.array([p.x, p.y, yaw_from_quaternion(msg.pose.orientation)])


def pose_stamped(stamp, frame_id: str, w: Sequence[float]) -> PoseStamped:
    """Build a PoseStamped at height 0 from w = [x0, y0, theta0] [m, m, rad]."""
    msg = PoseStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.pose.position.x = float(w[0])
    msg.pose.position.y = float(w[1])
    msg.pose.orientation = quaternion_from_yaw(float(w[2]))
    return msg


def joint_positions(msg: JointState, names: Sequence[str]) -> np.ndarray:
    """Return the positions [rad] of joints ``names`` (in that order) from a JointState.

    The message may list the joints in any order and carry other joints too.

    Raises
    ------
    BadMessageError
        When a joint of ``names`` is missing, the position array is shorter than the name
        array, a name appears twice, or a wanted position is not finite.
    """
    if len(msg.position) != len(msg.name):
        raise BadMessageError(f'{len(msg.name)} names but {len(msg.position)} positions')
    index = {}
    for i, name in enumerate(msg.name):
        if name in index:
            raise BadMessageError(f'joint {name} appears twice')
        index[name] = i
    missing = [name for name in names if name not in index]
    if missing:
        raise BadMessageError('missing joint(s) ' + ', '.join(missing))
    values = np.array([msg.position[index[name]] for name in names], dtype=float)
    bad = [name for name, v in zip(names, values, strict=True) if not math.isfinite(v)]
    if bad:
        raise BadMessageError('non-finite position of ' + ', '.join(bad))
    return values


def joint_state(stamp, names: Sequence[str], positions, velocities=None) -> JointState:
    """Build a JointState with names, positions [rad] and optional velocities [rad/s]."""
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = list(names)
    msg.position = [float(v) for v in positions]
    if velocities is not None:
        msg.velocity = [float(v) for v in velocities]
    return msg


def float64_array(values, label: str = '') -> Float64MultiArray:
    """Build a one-dimensional Float64MultiArray (the ros2_control forward-command format).

    Raises
    ------
    BadMessageError
        When a value is not finite: such a command must never be published.
    """
    data = [float(v) for v in values]
    if not all(math.isfinite(v) for v in data):
        raise BadMessageError('refusing to publish a non-finite command')
    msg = Float64MultiArray()
    if label:
        msg.layout.dim = [MultiArrayDimension(label=label, size=len(data), stride=len(data))]
    msg.data = data
    return msg


def float64_values(msg: Float64MultiArray, size: int) -> np.ndarray:
    """Return the data of a Float64MultiArray as an array of ``size`` finite values.

    Raises
    ------
    BadMessageError
        On a wrong length or a non-finite value.
    """
    values = np.asarray(msg.data, dtype=float)
    if values.shape != (size,):
        raise BadMessageError(f'{values.size} values, expected {size}')
    if not np.all(np.isfinite(values)):
        raise BadMessageError('non-finite value')
    return values
