"""Build the snake's URDF from :class:`~snake_shape_ros.params.RobotParams` (no second geometry copy).

Bodies (model convention of :mod:`snake_shape_ros.core`)
--------------------------------------------------------
- ``link_1`` .. ``link_{n+1}``: boxes ``2 l`` long, ``link_1`` is the head (no wheel).
  ``link_1``'s frame is at its centre; ``link_{i+1}``'s frame is at yaw joint i, its front
  end, so its centre is at ``(-l, 0, 0)`` in its own frame.  The box's inertial origin is
  shifted back a little so that box, carrier and wheels together have their centre of mass
  at the link centre (the core's point-mass model).
- yaw joint i (revolute about +z): ``link_i`` -> ``link_{i+1}``, limit ``phi_limit_rad``.
  A revolute joint in pybullet's reduced-coordinate multibody is exactly rigid in pitch and
  roll, so a link with its wheels up is carried by its neighbours.
- pitch joint i (revolute about the link's lateral +y axis) under the centre of
  ``link_{i+1}``: it carries ``carrier_i``, an arm of length ``arm_length_m`` that points
  down and back at ``arm_angle_rad`` from the vertical when grounded.  The wheel axle is at
  the arm's end, straight below the link centre at ``pitch_grounded_rad``.  A positive pitch
  swings the arm towards the horizontal and raises the axle by
  ``a (cos(beta) - cos(beta + pitch))`` (17 mm for the default robot at 0.35 rad).
- ``wheel_i_left`` / ``wheel_i_right``: passive continuous joints about the axle, ``track_m``
  apart.  Their collision shape is a sphere of the wheel radius (one clean contact point);
  their visual is a cylinder.

Only the wheels reach the ground: the body boxes ride ``ride_height_m - body_height_m / 2``
above it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from snake_shape_ros.params import RobotParams


@dataclass(frozen=True)
class SimGeometry:
    """Simulator-only design values of the bodies; the robot's geometry is in robot.yaml.

    Attributes
    ----------
    body_height_m, body_width_m : float
        Size of each link box [m].
    body_length_ratio : float
        Box length as a fraction of the link length ``2 l`` (a gap at the joints) [-].
    arm_length_m : float
        Wheel-carrier arm from the pitch pivot to the axle [m].
    arm_angle_rad : float
        Arm angle from the vertical with the wheels down [rad].
    arm_thickness_m : float
        Width and depth of the arm box [m].
    wheel_width_m : float
        Visual wheel width [m].
    carrier_mass_ratio, wheel_mass_ratio : float
        Masses of the carrier and of each wheel as fractions of ``link_mass_kg``; the body box
        takes the rest, so every link weighs ``link_mass_kg`` [-].  Heavy wheel assemblies
        condition Bullet's contact solver: with 0.1 / 0.05 a curled robot resting on three
        wheel pairs crept 0.3 mm/s, with 0.2 / 0.15 0.02 mm/s.
    compliant_units : bool
        Give every yaw joint unit a passive pitch hinge (``hinge_joint_name``) right behind the
        yaw axis, which the plant holds with a torsional spring: a lifted link then tilts and
        hangs on its neighbours (the ``hardware`` realism profile).  False: rigid in pitch.
    unit_mass_kg : float
        Mass of the small body between the yaw joint and the hinge [m], taken from the box.
    """

    body_height_m: float = 0.04
    body_width_m: float = 0.06
    body_length_ratio: float = 0.92
    arm_length_m: float = 0.06
    arm_angle_rad: float = math.pi / 4
    arm_thickness_m: float = 0.012
    wheel_width_m: float = 0.015
    carrier_mass_ratio: float = 0.2
    wheel_mass_ratio: float = 0.15
    compliant_units: bool = False
    unit_mass_kg: float = 0.02

    def pivot_drop_m(self) -> float:
        """Depth of the pitch pivot below the link centre: the box's bottom face [m]."""
        return 0.5 * self.body_height_m

    def ride_height_m(self, robot: RobotParams) -> float:
        """Height of the link centres above the ground with the wheels down [m]."""
        return robot.wheel_radius_m + self.pivot_drop_m() + self.arm_length_m * math.cos(self.arm_angle_rad)

    def lift_height_m(self, robot: RobotParams) -> float:
        """How far the axle rises between the grounded and the lifted pitch angle [m]."""
        beta, a = self.arm_angle_rad, self.arm_length_m
        return a * (math.cos(beta + robot.pitch_grounded_rad) - math.cos(beta + robot.pitch_lifted_rad))


def link_name(k: int) -> str:
    """Name of link ``k`` (1 = head .. n + 1 = tail)."""
    return f'link_{k}'


def carrier_name(i: int) -> str:
    """Name of the wheel carrier of wheel pair ``i`` (on link i + 1)."""
    return f'carrier_{i}'


def unit_name(i: int) -> str:
    """Name of the body between yaw joint ``i`` and its pitch hinge (compliant units only)."""
    return f'unit_{i}'


def hinge_joint_name(i: int) -> str:
    """Name of the passive pitch hinge of yaw joint unit ``i`` (compliant units only)."""
    return f'unit_{i}_pitch_hinge'


def wheel_joint_name(i: int, side: str) -> str:
    """Name of the passive joint of wheel ``side`` ('left' or 'right') of pair ``i``."""
    return f'wheel_{i}_{side}_joint'


def wheel_link_name(i: int, side: str) -> str:
    """Name of wheel ``side`` ('left' or 'right') of pair ``i``."""
    return f'wheel_{i}_{side}'


def _xyz(v) -> str:
    return ' '.join(f'{x:.9g}' for x in v)


def _box_inertia(m, sx, sy, sz) -> tuple[float, float, float]:
    return (m * (sy**2 + sz**2) / 12.0, m * (sx**2 + sz**2) / 12.0, m * (sx**2 + sy**2) / 12.0)


def _inertial(m, xyz, diag) -> str:
    ixx, iyy, izz = diag
    return (
        f'<inertial><origin xyz="{_xyz(xyz)}" rpy="0 0 0"/><mass value="{m:.9g}"/>'
        f'<inertia ixx="{ixx:.9g}" ixy="0" ixz="0" iyy="{iyy:.9g}" iyz="0" izz="{izz:.9g}"/></inertial>'
    )


def _box(xyz, rpy, size, colour) -> str:
    geom = f'<geometry><box size="{_xyz(size)}"/></geometry>'
    origin = f'<origin xyz="{_xyz(xyz)}" rpy="{_xyz(rpy)}"/>'
    return f'<visual>{origin}{geom}<material name="{colour}"/></visual><collision>{origin}{geom}</collision>'


def build_urdf(robot: RobotParams, geometry: SimGeometry | None = None) -> str:
    """Return the URDF text of the snake described by ``robot``.

    Parameters
    ----------
    robot : RobotParams
        Geometry, masses, limits and joint names (robot.yaml).
    geometry : SimGeometry, optional
        Simulator-only body design; the defaults fit the paper's robot.

    Returns
    -------
    str
        A URDF document; joint names are ``robot.yaw_joint_names``, ``robot.pitch_joint_names``
        and :func:`wheel_joint_name`.
    """
    g = geometry or SimGeometry()
    n, l_half, mass = robot.n_joints, robot.half_link_length_m, robot.link_mass_kg
    r = robot.wheel_radius_m
    box = (g.body_length_ratio * 2.0 * l_half, g.body_width_m, g.body_height_m)
    m_carrier = g.carrier_mass_ratio * mass
    m_wheel = g.wheel_mass_ratio * mass
    m_unit = g.unit_mass_kg if g.compliant_units else 0.0
    m_body = mass - m_carrier - 2.0 * m_wheel - m_unit
    s_beta, c_beta = math.sin(g.arm_angle_rad), math.cos(g.arm_angle_rad)
    a = g.arm_length_m
    # The carrier's centre is a s_beta / 2 ahead of the link centre: shift the box's mass back
    # so that the whole link's centre of mass is at the link centre, as the core assumes.
    # A compliant unit's mass sits on the yaw axis, l ahead of the centre: balance it too.
    body_shift = -(m_carrier * 0.5 * a * s_beta + m_unit * l_half) / m_body
    parts = [
        f'<?xml version="1.0"?><robot name="snake_{n}">',
        '<material name="body"><color rgba="0.2 0.4 0.8 1"/></material>',
        '<material name="head"><color rgba="0.9 0.5 0.1 1"/></material>',
        '<material name="arm"><color rgba="0.5 0.5 0.5 1"/></material>',
        '<material name="wheel"><color rgba="0.1 0.1 0.1 1"/></material>',
    ]
    # Head: frame at its centre, all of the link's mass in the box.
    parts.append(
        f'<link name="{link_name(1)}">{_inertial(mass, (0, 0, 0), _box_inertia(mass, *box))}'
        f'{_box((0, 0, 0), (0, 0, 0), box, "head")}</link>'
    )
    for i in range(1, n + 1):
        parent_origin = (-l_half, 0.0, 0.0) if i == 1 else (-2.0 * l_half, 0.0, 0.0)
        centre = (-l_half, 0.0, 0.0)
        yaw_child = unit_name(i) if g.compliant_units else link_name(i + 1)
        parts.append(
            f'<joint name="{robot.yaw_joint_names[i - 1]}" type="revolute">'
            f'<parent link="{link_name(i)}"/><child link="{yaw_child}"/>'
            f'<origin xyz="{_xyz(parent_origin)}" rpy="0 0 0"/><axis xyz="0 0 1"/>'
            f'<limit lower="{-robot.phi_limit_rad:.9g}" upper="{robot.phi_limit_rad:.9g}" '
            f'effort="{robot.servo_stall_torque_nm:.9g}" velocity="{robot.servo_max_speed_rad_s:.9g}"/>'
            '</joint>'
        )
        if g.compliant_units:
            # The unit's small mass sits on the yaw axis; the hinge is coaxial with it in
            # position, about the lateral axis, so the planar geometry is unchanged.
            inertia = (1e-5, 1e-5, 1e-5)
            parts.append(f'<link name="{unit_name(i)}">{_inertial(m_unit, (0, 0, 0), inertia)}</link>')
            parts.append(
                f'<joint name="{hinge_joint_name(i)}" type="revolute">'
                f'<parent link="{unit_name(i)}"/><child link="{link_name(i + 1)}"/>'
                '<origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>'
                '<limit lower="-0.3" upper="0.3" effort="100" velocity="10"/></joint>'
            )
        body_com = (centre[0] + body_shift, 0.0, 0.0)
        parts.append(
            f'<link name="{link_name(i + 1)}">{_inertial(m_body, body_com, _box_inertia(m_body, *box))}'
            f'{_box(centre, (0, 0, 0), box, "body")}</link>'
        )
        pivot = (-l_half + a * s_beta, 0.0, -g.pivot_drop_m())
        parts.append(
            f'<joint name="{robot.pitch_joint_names[i - 1]}" type="revolute">'
            f'<parent link="{link_name(i + 1)}"/><child link="{carrier_name(i)}"/>'
            f'<origin xyz="{_xyz(pivot)}" rpy="0 0 0"/><axis xyz="0 1 0"/>'
            f'<limit lower="{-robot.pitch_limit_rad:.9g}" upper="{robot.pitch_limit_rad:.9g}" '
            f'effort="{robot.servo_stall_torque_nm:.9g}" velocity="{robot.servo_max_speed_rad_s:.9g}"/>'
            '</joint>'
        )
        arm_mid = (-0.5 * a * s_beta, 0.0, -0.5 * a * c_beta)
        arm_size = (g.arm_thickness_m, robot.track_m - g.wheel_width_m, a)
        arm_inertia = _box_inertia(m_carrier, *arm_size)
        parts.append(
            f'<link name="{carrier_name(i)}">{_inertial(m_carrier, arm_mid, arm_inertia)}'
            f'{_box(arm_mid, (0, g.arm_angle_rad, 0), arm_size, "arm")}</link>'
        )
        wheel_inertia = (
            m_wheel * (3 * r**2 + g.wheel_width_m**2) / 12.0,
            0.5 * m_wheel * r**2,
            m_wheel * (3 * r**2 + g.wheel_width_m**2) / 12.0,
        )
        for side, sign in (('left', 1.0), ('right', -1.0)):
            axle = (-a * s_beta, sign * 0.5 * robot.track_m, -a * c_beta)
            parts.append(
                f'<joint name="{wheel_joint_name(i, side)}" type="continuous">'
                f'<parent link="{carrier_name(i)}"/><child link="{wheel_link_name(i, side)}"/>'
                f'<origin xyz="{_xyz(axle)}" rpy="0 0 0"/><axis xyz="0 1 0"/></joint>'
            )
            parts.append(
                f'<link name="{wheel_link_name(i, side)}">{_inertial(m_wheel, (0, 0, 0), wheel_inertia)}'
                f'<visual><origin xyz="0 0 0" rpy="{math.pi / 2:.9g} 0 0"/>'
                f'<geometry><cylinder radius="{r:.9g}" length="{g.wheel_width_m:.9g}"/></geometry>'
                '<material name="wheel"/></visual>'
                f'<collision><origin xyz="0 0 0" rpy="0 0 0"/>'
                f'<geometry><sphere radius="{r:.9g}"/></geometry></collision></link>'
            )
    parts.append('</robot>')
    return '\n'.join(parts)
