"""Build the snake's URDF from :class:`~snake_shape_ros.params.RobotParams` (no second geometry copy).

Bodies (model convention of :mod:`snake_shape_ros.core`)
--------------------------------------------------------
Both bodies put every link's centre of mass at its centre (the core's point-mass model).

- ``link_1`` .. ``link_{n+1}``: ``link_1`` is the head (no wheel), a box ``2 l`` long with its
  frame at its centre; ``link_{i+1}``'s frame is at yaw joint i, its front end, so its centre
  is at ``(-l, 0, 0)`` in its own frame.
- yaw joint i (revolute about +z) into ``link_{i+1}``, limit ``phi_limit_rad``.  A revolute
  joint in pybullet's reduced-coordinate multibody is exactly rigid in pitch and roll.
- ``wheel_i_left`` / ``wheel_i_right``: passive continuous joints about the axle, ``track_m``
  apart.  Their collision shape is a sphere of the wheel radius (one clean contact point);
  their visual is a cylinder.

The carrier-arm body (``SimGeometry.body = 'carrier_arm'``)
------------------------------------------------------------
- pitch joint i (revolute about the link's lateral +y axis) under the centre of
  ``link_{i+1}``: it carries ``carrier_i``, an arm of length ``arm_length_m`` that points
  down and back at ``arm_angle_rad`` from the vertical when grounded.  The wheel axle is at
  the arm's end, straight below the link centre at ``pitch_grounded_rad``.  A positive pitch
  swings the arm towards the horizontal and raises the axle by
  ``a (cos(beta) - cos(beta + pitch))`` (17 mm for the default robot at 0.35 rad).
  ``link_{i+1}`` is one box ``2 l`` long, its inertial origin shifted back a little so that box,
  carrier and wheels together have their centre of mass at the link centre.
- Only the wheels reach the ground: the body boxes ride ``ride_height_m - body_height_m / 2``
  above it.

The paper's body (``SimGeometry.body = 'paper'``, the default)
----------------------------------------------------------------
"A link comprises a pitch rotational joint and a pair of wheels ... The passive wheel is
coaxially placed at the pitch joint" (paper, Sec. II).  Link ``k + 1`` (k = 1..n) is two boxes,
``link_{k+1}`` (its front half, frame at yaw joint k) and ``link_{k+1}_rear`` (frame at the link
centre), joined by pitch joint k about wheel pair k's axle at the link centre.  Yaw joint k joins
the rear half of link k (the head for k = 1) to the front half of link k + 1, so the body between
two neighbouring axles is one piece, rigid in pitch: the yaw joint units do not give.  The head
has no wheels.

Sign: pitch joint k turns about the lateral axis ``+y`` of link k + 1, so a positive angle turns
the part behind axle k up relative to the part ahead (the body bends concave up there, a
valley); a negative angle bends it into a tent.  For a straight body, lifting pair k by ``h``
with pairs k - 1 and k + 1 down takes about ``(+b, -2b, +b)`` at pitch joints k - 1, k, k + 1,
``b = asin(h / (2 l))``; the posture of every mode comes from the core's posture function.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from snake_shape_ros.params import RobotParams

BODIES = ('paper', 'carrier_arm')


@dataclass(frozen=True)
class SimGeometry:
    """Simulator-only design values of the bodies; the robot's geometry is in robot.yaml.

    Attributes
    ----------
    body_height_m, body_width_m : float
        Size of each link box [m]; the paper's body takes its height from robot.yaml
        (:meth:`box_height_m`).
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
    body : str
        ``'paper'``: the pitch joint at the wheel axle (see the module docstring);
        ``'carrier_arm'``: an arm lifts the axle under a rigid link.
    pitch_rotor_inertia_kg_m2 : float
        The pitch servo's rotor inertia seen at its output, added about the lateral axis to
        each half of a link of the paper's body by the plant (URDF inertias must satisfy the
        triangle inequality, which a rotor's axial inertia on a small body breaks) [kg m^2].
        Estimate: a coreless rotor of about 1 g cm^2 through the MX-106's 225 : 1 gearbox,
        1e-7 x 225^2 = 0.005.  It makes the servo's explicit P-loop torque stable at 240 Hz
        (without it a half link of 0.3 g m^2 on 36.8 N m/rad oscillates at 360 rad/s and the
        body folds up).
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
    body: str = 'paper'
    pitch_rotor_inertia_kg_m2: float = 0.005

    def __post_init__(self):
        if self.body not in BODIES:
            raise ValueError(f'body {self.body!r}: expected one of {", ".join(BODIES)}')

    @property
    def axle_pitch(self) -> bool:
        """True for the paper's body, whose pitch joints are at the wheel axles."""
        return self.body == 'paper'

    def box_height_m(self, robot: RobotParams) -> float:
        """Height of the link boxes [m].

        On the paper's body the underside is at robot.yaml ``body_ground_clearance_m`` with every
        wheel down: ``2 (r_w - clearance)``.
        """
        if self.axle_pitch:
            return 2.0 * (robot.wheel_radius_m - robot.body_ground_clearance_m)
        return self.body_height_m

    def pivot_drop_m(self) -> float:
        """Depth of the pitch pivot below the link centre: the box's bottom face [m] (0 at the axle)."""
        return 0.0 if self.axle_pitch else 0.5 * self.body_height_m

    def ride_height_m(self, robot: RobotParams) -> float:
        """Height of the link centres above the ground with the wheels down [m]."""
        if self.axle_pitch:
            return robot.wheel_radius_m
        return robot.wheel_radius_m + self.pivot_drop_m() + self.arm_length_m * math.cos(self.arm_angle_rad)

    def lift_height_m(self, robot: RobotParams) -> float:
        """How far the carrier arm raises the axle between the grounded and the lifted pitch angle [m].

        Raises
        ------
        ValueError
            On the paper's body, where a lift is a posture of the whole body, not one angle.
        """
        if self.axle_pitch:
            raise ValueError("the paper's body lifts by a posture of every pitch joint, not by one arm")
        beta, a = self.arm_angle_rad, self.arm_length_m
        return a * (math.cos(beta + robot.pitch_grounded_rad) - math.cos(beta + robot.pitch_lifted_rad))


def link_name(k: int) -> str:
    """Name of link ``k`` (1 = head .. n + 1 = tail)."""
    return f'link_{k}'


def carrier_name(i: int) -> str:
    """Name of the wheel carrier of wheel pair ``i`` (on link i + 1)."""
    return f'carrier_{i}'


def rear_name(k: int) -> str:
    """Name of the rear half of link ``k`` (the paper's body only)."""
    return f'link_{k}_rear'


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


def _wheel_mass(robot: RobotParams, g: SimGeometry) -> float:
    """Mass of one wheel [kg]; on the paper's body within its link's mass at the axle."""
    m = g.wheel_mass_ratio * robot.link_mass_kg
    if g.axle_pitch:
        m = min(m, 0.5 * robot.link_mass_axle_fraction * robot.link_mass_kg)
    return m


def _wheel_parts(robot: RobotParams, g: SimGeometry, i: int, parent: str, axle) -> list[str]:
    """Return the two wheels of pair ``i`` on ``parent``, their axle centre at ``axle`` in its frame."""
    r, m_wheel = robot.wheel_radius_m, _wheel_mass(robot, g)
    inertia = (
        m_wheel * (3 * r**2 + g.wheel_width_m**2) / 12.0,
        0.5 * m_wheel * r**2,
        m_wheel * (3 * r**2 + g.wheel_width_m**2) / 12.0,
    )
    parts = []
    for side, sign in (('left', 1.0), ('right', -1.0)):
        origin = (axle[0], axle[1] + sign * 0.5 * robot.track_m, axle[2])
        parts.append(
            f'<joint name="{wheel_joint_name(i, side)}" type="continuous">'
            f'<parent link="{parent}"/><child link="{wheel_link_name(i, side)}"/>'
            f'<origin xyz="{_xyz(origin)}" rpy="0 0 0"/><axis xyz="0 1 0"/></joint>'
        )
        parts.append(
            f'<link name="{wheel_link_name(i, side)}">{_inertial(m_wheel, (0, 0, 0), inertia)}'
            f'<visual><origin xyz="0 0 0" rpy="{math.pi / 2:.9g} 0 0"/>'
            f'<geometry><cylinder radius="{r:.9g}" length="{g.wheel_width_m:.9g}"/></geometry>'
            '<material name="wheel"/></visual>'
            f'<collision><origin xyz="0 0 0" rpy="0 0 0"/>'
            f'<geometry><sphere radius="{r:.9g}"/></geometry></collision></link>'
        )
    return parts


def _joint(kind: str, name: str, parent: str, child: str, origin, axis, lower, upper, robot) -> str:
    return (
        f'<joint name="{name}" type="{kind}">'
        f'<parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{_xyz(origin)}" rpy="0 0 0"/><axis xyz="{_xyz(axis)}"/>'
        f'<limit lower="{lower:.9g}" upper="{upper:.9g}" '
        f'effort="{robot.servo_stall_torque_nm:.9g}" velocity="{robot.servo_max_speed_rad_s:.9g}"/>'
        '</joint>'
    )


def _pitch_joint(robot: RobotParams, i: int, child: str, origin, axis) -> str:
    """Pitch joint ``i`` from link i + 1 to ``child``, within +-pitch_limit_rad."""
    lim = robot.pitch_limit_rad
    return _joint(
        'revolute', robot.pitch_joint_names[i - 1], link_name(i + 1), child, origin, axis, -lim, lim, robot
    )


def _carrier_link(robot: RobotParams, g: SimGeometry, i: int, box) -> list[str]:
    """Link i + 1 as a rigid box with the carrier arm of pair ``i`` under its centre."""
    l_half, mass = robot.half_link_length_m, robot.link_mass_kg
    m_carrier = g.carrier_mass_ratio * mass
    m_body = mass - m_carrier - 2.0 * g.wheel_mass_ratio * mass
    s_beta, c_beta = math.sin(g.arm_angle_rad), math.cos(g.arm_angle_rad)
    a = g.arm_length_m
    # The carrier's centre is a s_beta / 2 ahead of the link centre: shift the box's mass back
    # so that the whole link's centre of mass is at the link centre, as the core assumes.
    body_shift = -m_carrier * 0.5 * a * s_beta / m_body
    centre = (-l_half, 0.0, 0.0)
    body_com = (centre[0] + body_shift, 0.0, 0.0)
    parts = [
        f'<link name="{link_name(i + 1)}">{_inertial(m_body, body_com, _box_inertia(m_body, *box))}'
        f'{_box(centre, (0, 0, 0), box, "body")}</link>'
    ]
    pivot = (-l_half + a * s_beta, 0.0, -g.pivot_drop_m())
    parts.append(_pitch_joint(robot, i, carrier_name(i), pivot, (0, 1, 0)))
    arm_mid = (-0.5 * a * s_beta, 0.0, -0.5 * a * c_beta)
    arm_size = (g.arm_thickness_m, robot.track_m - g.wheel_width_m, a)
    arm_inertia = _box_inertia(m_carrier, *arm_size)
    parts.append(
        f'<link name="{carrier_name(i)}">{_inertial(m_carrier, arm_mid, arm_inertia)}'
        f'{_box(arm_mid, (0, g.arm_angle_rad, 0), arm_size, "arm")}</link>'
    )
    parts += _wheel_parts(robot, g, i, carrier_name(i), (-a * s_beta, 0.0, -a * c_beta))
    return parts


def _axle_link(robot: RobotParams, g: SimGeometry, i: int) -> list[str]:
    """Link i + 1 as the paper builds it: two halves joined by pitch joint i at the wheel axle."""
    l_half, mass = robot.half_link_length_m, robot.link_mass_kg
    # robot.yaml's mass model (snake_shape_ros.core.posture): link_mass_axle_fraction f of the
    # mass at the axle, the rest as a point in the middle of each half.  The wheels carry part
    # of the axle's share; the halves carry the rest of it with their centres of mass moved
    # towards the axle so that each half's moment about it is that of (1 - f) m / 2 at l / 2.
    f = robot.link_mass_axle_fraction
    m_half = 0.5 * (mass - 2.0 * _wheel_mass(robot, g))
    com = -(0.5 * (1.0 - f) * mass * 0.5 * l_half) / m_half
    half_box = (g.body_length_ratio * l_half, g.body_width_m, g.box_height_m(robot))
    half_centre = (-0.5 * l_half, 0.0, 0.0)
    inertia = _box_inertia(m_half, *half_box)
    front = _inertial(m_half, (-l_half - com, 0.0, 0.0), inertia)
    rear = _inertial(m_half, (com, 0.0, 0.0), inertia)
    front_box = _box((-0.5 * l_half, 0.0, 0.0), (0, 0, 0), half_box, 'body')
    rear_box = _box(half_centre, (0, 0, 0), half_box, 'body')
    parts = [f'<link name="{link_name(i + 1)}">{front}{front_box}</link>']
    # Axis +y: a positive pitch turns the rear half up (module docstring).
    parts.append(_pitch_joint(robot, i, rear_name(i + 1), (-l_half, 0.0, 0.0), (0, 1, 0)))
    parts.append(f'<link name="{rear_name(i + 1)}">{rear}{rear_box}</link>')
    parts += _wheel_parts(robot, g, i, link_name(i + 1), (-l_half, 0.0, 0.0))
    return parts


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
    box = (g.body_length_ratio * 2.0 * l_half, g.body_width_m, g.box_height_m(robot))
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
        # Yaw joint i sits l behind the centre of link i (the head's frame, or the pitch axis
        # of a link of the paper's body, where its rear half's frame is).
        if i == 1 or g.axle_pitch:
            parent, origin = (link_name(1) if i == 1 else rear_name(i)), (-l_half, 0.0, 0.0)
        else:
            parent, origin = link_name(i), (-2.0 * l_half, 0.0, 0.0)
        phi = robot.phi_limit_rad
        parts.append(
            _joint(
                'revolute',
                robot.yaw_joint_names[i - 1],
                parent,
                link_name(i + 1),
                origin,
                (0, 0, 1),
                -phi,
                phi,
                robot,
            )
        )
        parts += _axle_link(robot, g, i) if g.axle_pitch else _carrier_link(robot, g, i, box)
    parts.append('</robot>')
    return '\n'.join(parts)
