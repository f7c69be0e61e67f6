"""The pybullet snake as a :class:`~snake_shape_ros.robot_interface.RobotInterface` back end.

- yaw joints: velocity servos limited to ``servo_stall_torque_nm`` (and the URDF joint limit).
  Like the servo's PI velocity loop, the motor tracks the integral of the commanded rate
  (position target plus rate feed-forward): a plain pybullet velocity motor lets a loaded
  chain creep at about 3e-4 rad/s under a zero command, which would move the head;
- pitch joints: position servos at the wheel axles that bend the paper's body (the default), or
  that swing the wheel carriers of the carrier-arm body; each follows the driver's trapezoidal
  profile and holds with the position loop's stiffness up to the stall torque;
- wheels: passive (only a small bearing friction) and with high lateral friction, so the
  nonholonomic wheel constraint comes from the contacts, not from code.

A :class:`~sim_bridge.realism.RealismSettings` profile adds the hardware's imperfections, each
from a model of its own: :class:`~sim_bridge.servo_model.YawServoModel` (goal velocity unit,
command latency, velocity-loop lag, torque-speed limit) and
:class:`~sim_bridge.servo_model.PitchServoModel` between the commands and the motors; floor
friction and rolling resistance in :class:`PhysicsSettings`.  The ``ideal`` profile (the
default) leaves every one of them out; the body (its field ``body``) and the pitch servos'
profile and stiffness are the robot's in every profile.

No ROS here: the node in :mod:`sim_bridge.bridge_node` and the tests drive this class.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tempfile
from dataclasses import dataclass

import numpy as np
import pybullet

from sim_bridge.body_builder import (
    SimGeometry,
    build_urdf,
    carrier_name,
    link_name,
    rear_name,
    wheel_joint_name,
    wheel_link_name,
)
from sim_bridge.realism import BODY_OF_MECHANISM, RealismSettings
from sim_bridge.servo_model import PitchServoModel, YawServoModel
from snake_shape_ros.params import RobotParams
from snake_shape_ros.robot_interface import JointStateSI, RobotInterface

# A wheel closer to the ground than this counts as touching it [m]; resting contacts
# penetrate by well under a millimetre, a lifted wheel clears by about 17 mm.
CONTACT_TOLERANCE_M = 1e-3


@dataclass(frozen=True)
class PhysicsSettings:
    """Contact and solver settings of the pybullet world.

    Attributes
    ----------
    rate_hz : int
        Physics steps per second [1/s].
    wheel_friction, ground_friction : float
        Lateral friction coefficients; Bullet multiplies them at a contact [-].
    wheel_spinning_friction : float
        Torsional friction at a wheel contact [m].
    wheel_bearing_torque_nm : float
        Coulomb friction of each wheel's bearing [N m]: without it a straight body, whose
        axles are all parallel, coasts on for ever after the smallest push.
    solver_iterations : int
        Constraint solver iterations per step.
    settle_s : float
        Time the robot is let settle on its wheels before time zero [s].
    yaw_position_gain : float
        pybullet position gain of the yaw servos' integrated-rate target [-].
    pitch_position_gain : float
        pybullet position gain of rigid pitch motors (zero stiffness) [-].
    yaw_max_lag_rad : float
        Anti-windup: the yaw target stays this close to the measured angle [rad].
    cone_friction : bool
        Bullet's friction cone (on) or pyramid; the pyramid made a straight body on three
        wheel pairs drift unstably (7 mm in 12 s, against 0.3 mm with the cone) [-].
    friction_anchor : bool
        Bullet's friction anchors at the wheel contacts (off: with them a rolling wheel drags its
        anchor, the lateral slip of an all-grounded turn doubled and a straight body crept).
    solver_residual_threshold : float
        The solver stops iterating below this residual; 0 runs every iteration.  Bullet's
        default 1e-7 let a curled body creep on its wheels: idle for 20 s (``hardware``) 94 um,
        with 0 12 um.
    wheel_rolling_friction_m : float
        Bullet's rolling friction at a wheel contact, torque = this x normal force [m]: the
        rolling resistance coefficient c_rr times the wheel radius.
    """

    rate_hz: int = 240
    wheel_friction: float = 1.5
    ground_friction: float = 1.0
    wheel_spinning_friction: float = 0.001
    wheel_bearing_torque_nm: float = 0.002
    solver_iterations: int = 100
    settle_s: float = 0.25
    yaw_position_gain: float = 1.0
    pitch_position_gain: float = 1.0
    friction_anchor: bool = False
    solver_residual_threshold: float = 0.0
    cone_friction: bool = True
    yaw_max_lag_rad: float = 0.05
    wheel_rolling_friction_m: float = 0.0


def yaw_from_quaternion(q) -> float:
    """Yaw [rad] (rotation about +z, z-y-x convention) of a quaternion ``(x, y, z, w)``."""
    x, y, z, w = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class PybulletPlant(RobotInterface):
    """The simulated snake in one pybullet client.

    Parameters
    ----------
    robot : RobotParams
        Geometry, limits and joint names.
    command_timeout_s : float
        Yaw command watchdog [s] of sim time.
    physics : PhysicsSettings, optional
        Step rate, friction and solver settings.
    geometry : SimGeometry, optional
        Body design of :mod:`sim_bridge.body_builder`.
    gui : bool
        Open the pybullet GUI instead of the headless DIRECT mode.
    initial_head_pose : sequence of 3 float
        ``[x0, y0, theta0]`` of the head link's centre [m, m, rad].
    initial_joint_angles : sequence of n float, optional
        Yaw-joint angles [rad] at the start (default zeros).
    realism : RealismSettings, optional
        The hardware models to compose (default: ``ideal``, none).  Its ``wheel_friction`` and
        ``wheel_rolling_resistance`` replace those of ``physics`` when non-zero, and its
        ``body`` (default: the robot's ``lift_mechanism``) picks the body when ``geometry`` is
        not given.
    """

    def __init__(
        self,
        robot: RobotParams,
        command_timeout_s: float = 0.5,
        physics: PhysicsSettings | None = None,
        geometry: SimGeometry | None = None,
        gui: bool = False,
        initial_head_pose=(0.0, 0.0, math.pi),
        initial_joint_angles=None,
        realism: RealismSettings | None = None,
    ):
        super().__init__(robot, command_timeout_s)
        self.realism = realism or RealismSettings()
        physics = physics or PhysicsSettings()
        if self.realism.wheel_friction > 0.0:
            physics = dataclasses.replace(physics, wheel_friction=self.realism.wheel_friction)
        if self.realism.wheel_rolling_resistance > 0.0:
            physics = dataclasses.replace(
                physics, wheel_rolling_friction_m=self.realism.wheel_rolling_resistance * robot.wheel_radius_m
            )
        self.physics = physics
        self.geometry = geometry or SimGeometry(
            body=self.realism.body or BODY_OF_MECHANISM[robot.lift_mechanism]
        )
        self.time_step_s = 1.0 / self.physics.rate_hz
        self.step_count = 0
        self._reset_step = 0
        self._yaw_target = np.zeros(self.n)
        self._make_servos()
        self._urdf = build_urdf(robot, self.geometry)
        self.client = pybullet.connect(pybullet.GUI if gui else pybullet.DIRECT)
        if self.client < 0:
            raise RuntimeError('cannot connect to pybullet')
        self.body = -1
        self.ground = -1
        self.reset(initial_head_pose, initial_joint_angles)

    # ------------------------------------------------------------------ world
    @property
    def time_s(self) -> float:
        """Simulated time since the start [s]."""
        return self.step_count / self.physics.rate_hz

    @property
    def time_ns(self) -> int:
        """Simulated time [ns], exact at whole multiples of a step."""
        return self.step_count * 1_000_000_000 // self.physics.rate_hz

    def reset(self, head_pose=(0.0, 0.0, math.pi), joint_angles=None) -> None:
        """Rebuild the world with the robot at rest at ``head_pose`` with ``joint_angles``.

        Time keeps running (it never goes back); commands go to the safe state and the
        watchdog starts tripped.  Rebuilding, rather than moving the body, makes a run after a
        reset repeat a run from a fresh start exactly.

        Parameters
        ----------
        head_pose : sequence of 3 float
            ``[x0, y0, theta0]`` [m, m, rad].
        joint_angles : sequence of n float, optional
            Yaw-joint angles [rad], default zeros.
        """
        head_pose = np.asarray(head_pose, dtype=float).reshape(-1)
        angles = np.zeros(self.n) if joint_angles is None else np.asarray(joint_angles, dtype=float)
        if head_pose.size != 3 or angles.size != self.n:
            raise ValueError(f'need a head pose of 3 values and {self.n} joint angles')
        if not (np.all(np.isfinite(head_pose)) and np.all(np.isfinite(angles))):
            raise ValueError('initial pose and angles must be finite')
        if np.any(np.abs(angles) > self.robot.phi_limit_rad):
            raise ValueError('initial joint angles beyond phi_limit_rad')
        c = self.client
        pybullet.resetSimulation(physicsClientId=c)
        pybullet.setGravity(0.0, 0.0, -9.81, physicsClientId=c)
        pybullet.setPhysicsEngineParameter(
            fixedTimeStep=self.time_step_s,
            numSolverIterations=self.physics.solver_iterations,
            solverResidualThreshold=self.physics.solver_residual_threshold,
            deterministicOverlappingPairs=1,
            enableConeFriction=int(self.physics.cone_friction),
            physicsClientId=c,
        )
        plane = pybullet.createCollisionShape(pybullet.GEOM_PLANE, physicsClientId=c)
        self.ground = pybullet.createMultiBody(0.0, plane, physicsClientId=c)
        pybullet.changeDynamics(
            self.ground, -1, lateralFriction=self.physics.ground_friction, physicsClientId=c
        )
        self.body = self._load_body()
        self._index_joints()
        for k in self.wheel_links:
            pybullet.changeDynamics(
                self.body,
                k,
                lateralFriction=self.physics.wheel_friction,
                spinningFriction=self.physics.wheel_spinning_friction,
                rollingFriction=self.physics.wheel_rolling_friction_m,
                restitution=0.0,
                frictionAnchor=int(self.physics.friction_anchor),
                physicsClientId=c,
            )
        z = self.geometry.ride_height_m(self.robot)
        quat = pybullet.getQuaternionFromEuler((0.0, 0.0, float(head_pose[2])))
        pybullet.resetBasePositionAndOrientation(
            self.body, (float(head_pose[0]), float(head_pose[1]), z), quat, physicsClientId=c
        )
        for j, angle in zip(self.yaw_joints, angles, strict=True):
            pybullet.resetJointState(self.body, j, float(angle), 0.0, physicsClientId=c)
        self._yaw_target = angles.copy()
        for j in self.pitch_joints:
            pybullet.resetJointState(self.body, j, self.robot.pitch_grounded_rad, 0.0, physicsClientId=c)
        self._reset_step = self.step_count
        self._make_servos()
        # Passive wheels: pybullet's default velocity motor, limited to the bearing friction.
        pybullet.setJointMotorControlArray(
            self.body,
            self.wheel_joints,
            pybullet.VELOCITY_CONTROL,
            targetVelocities=[0.0] * len(self.wheel_joints),
            forces=[self.physics.wheel_bearing_torque_nm] * len(self.wheel_joints),
            physicsClientId=c,
        )
        self.safe_state()
        self.watchdog = type(self.watchdog)(self.watchdog.timeout_s)
        self.watchdog_tripped = True
        for _ in range(round(self.physics.settle_s * self.physics.rate_hz)):
            self._drive_yaw()
            self._drive_pitch()
            pybullet.stepSimulation(physicsClientId=c)
        self._pitch_torque_peak = np.zeros(self.n)  # the settling is not the run's

    def _make_servos(self) -> None:
        r = self.robot
        self.yaw_servo = YawServoModel(self.n, self.realism, r.servo_stall_torque_nm, r.servo_max_speed_rad_s)
        self.pitch_servo = PitchServoModel(
            np.full(self.n, r.pitch_grounded_rad),
            self.realism,
            r.servo_stall_torque_nm,
            r.servo_max_speed_rad_s,
            r.pitch_profile_velocity_rad_s,
            r.pitch_profile_acceleration_rad_s2,
        )
        self._pitch_torque_peak = np.zeros(self.n)
        self._pitch_spring = np.zeros(self.n)

    def _load_body(self) -> int:
        # loadURDF reads files only; the text is generated and never kept on disk.
        handle, path = tempfile.mkstemp(suffix='.urdf', prefix='snake_')
        try:
            with os.fdopen(handle, 'w', encoding='utf-8') as stream:
                stream.write(self._urdf)
            flags = pybullet.URDF_USE_INERTIA_FROM_FILE | pybullet.URDF_MAINTAIN_LINK_ORDER
            return pybullet.loadURDF(path, flags=flags, physicsClientId=self.client)
        finally:
            os.unlink(path)

    def _index_joints(self) -> None:
        joints, links = {}, {}
        for j in range(pybullet.getNumJoints(self.body, physicsClientId=self.client)):
            info = pybullet.getJointInfo(self.body, j, physicsClientId=self.client)
            joints[info[1].decode()] = j
            links[info[12].decode()] = j
        links[link_name(1)] = -1
        self.yaw_joints = [joints[name] for name in self.robot.yaw_joint_names]
        self.pitch_joints = [joints[name] for name in self.robot.pitch_joint_names]
        pairs = range(1, self.n + 1)
        self.wheel_joints = [joints[wheel_joint_name(i, s)] for i in pairs for s in ('left', 'right')]
        self.wheel_links = [links[wheel_link_name(i, s)] for i in pairs for s in ('left', 'right')]
        self.link_indices = [links[link_name(k)] for k in range(1, self.n + 2)]
        # The bodies a pitch joint moves: the carrier arms, or the rear halves of the paper's body.
        moved = (lambda i: rear_name(i + 1)) if self.geometry.axle_pitch else carrier_name
        self.carrier_links = [links[moved(i)] for i in pairs]
        for j in self.pitch_joints:
            pybullet.enableJointForceTorqueSensor(self.body, j, 1, physicsClientId=self.client)
        if self.geometry.axle_pitch:
            # The pitch servos' rotor inertia, about the lateral axis of both halves of each link.
            for i in pairs:
                for k in (links[link_name(i + 1)], links[rear_name(i + 1)]):
                    diagonal = list(pybullet.getDynamicsInfo(self.body, k, physicsClientId=self.client)[2])
                    diagonal[1] += self.geometry.pitch_rotor_inertia_kg_m2
                    pybullet.changeDynamics(
                        self.body, k, localInertiaDiagonal=diagonal, physicsClientId=self.client
                    )

    def step_once(self) -> bool:
        """Run the watchdog and advance the physics by one step.

        Returns
        -------
        bool
            True when the watchdog has just stopped the yaw joints.
        """
        tripped = self.update(self.time_s)
        self._drive_yaw()
        self._drive_pitch()
        pybullet.stepSimulation(physicsClientId=self.client)
        self.step_count += 1
        return tripped

    def step(self, dt: float) -> None:
        """Advance the simulation by ``dt`` seconds, a whole number of physics steps.

        Raises
        ------
        ValueError
            ``dt`` is negative or not a multiple of the step ``1 / rate_hz``.
        """
        steps = round(dt * self.physics.rate_hz)
        if steps < 0 or abs(steps - dt * self.physics.rate_hz) > 1e-6:
            raise ValueError(f'dt = {dt} s is not a whole number of {self.time_step_s:.6g} s steps')
        for _ in range(steps):
            self.step_once()

    # ------------------------------------------------------------------ measurements
    def read_state(self) -> JointStateSI:
        """Joint positions [rad] and velocities [rad/s] of the yaw and pitch joints now."""
        yaw = pybullet.getJointStates(self.body, self.yaw_joints, physicsClientId=self.client)
        pitch = pybullet.getJointStates(self.body, self.pitch_joints, physicsClientId=self.client)
        return JointStateSI(
            stamp_s=self.time_s,
            yaw_position=np.array([s[0] for s in yaw]),
            yaw_velocity=np.array([s[1] for s in yaw]),
            pitch_position=np.array([s[0] for s in pitch]),
            pitch_velocity=np.array([s[1] for s in pitch]),
        )

    def joint_efforts(self) -> tuple[np.ndarray, np.ndarray]:
        """Motor torques [N m] applied in the last step: (yaw, pitch).

        A pitch servo's is its P loop's joint torque plus its motor's (``_drive_pitch``).
        """
        yaw = pybullet.getJointStates(self.body, self.yaw_joints, physicsClientId=self.client)
        pitch = pybullet.getJointStates(self.body, self.pitch_joints, physicsClientId=self.client)
        return np.array([s[3] for s in yaw]), self._pitch_spring + np.array([s[3] for s in pitch])

    def head_pose(self) -> np.ndarray:
        """Ground truth ``[x0, y0, theta0]`` of the head link's centre [m, m, rad]."""
        pos, quat = pybullet.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        return np.array([pos[0], pos[1], yaw_from_quaternion(quat)])

    def head_pose_3d(self) -> tuple[np.ndarray, np.ndarray]:
        """Head link centre ``(x, y, z)`` [m] and orientation quaternion ``(x, y, z, w)``."""
        pos, quat = pybullet.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        return np.array(pos), np.array(quat)

    def link_poses(self) -> np.ndarray:
        """Centre ``(x, y, z)`` [m] and ``(roll, pitch, yaw)`` [rad] of links 1..n+1, shape (n+1, 6)."""
        rows = []
        centre_in_frame = (-self.robot.half_link_length_m, 0.0, 0.0)
        for k in self.link_indices:
            if k < 0:
                pos, quat = pybullet.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
            else:
                # The link frame is at the yaw joint; the centre is l behind it.  (The
                # inertial origin is not the centre: the box's mass balances the carrier.)
                frame_pos, quat = pybullet.getLinkState(self.body, k, physicsClientId=self.client)[4:6]
                pos, _ = pybullet.multiplyTransforms(frame_pos, quat, centre_in_frame, (0, 0, 0, 1))
            rows.append([*pos, *pybullet.getEulerFromQuaternion(quat)])
        return np.array(rows)

    def centre_of_mass(self) -> np.ndarray:
        """Whole-robot centre of mass ``(x, y, z)`` [m] from every body's mass and position."""
        total, moment = 0.0, np.zeros(3)
        c = self.client
        n_links = pybullet.getNumJoints(self.body, physicsClientId=c)
        for k in range(-1, n_links):
            mass = pybullet.getDynamicsInfo(self.body, k, physicsClientId=c)[0]
            if k < 0:
                pos = pybullet.getBasePositionAndOrientation(self.body, physicsClientId=c)[0]
            else:
                pos = pybullet.getLinkState(self.body, k, physicsClientId=c)[0]
            total += mass
            moment += mass * np.asarray(pos)
        return moment / total

    def _ground_points(self, link: int | None = None):
        kwargs = {} if link is None else {'linkIndexA': link}
        points = pybullet.getContactPoints(self.body, self.ground, physicsClientId=self.client, **kwargs)
        return [p for p in points if p[8] < CONTACT_TOLERANCE_M]

    def wheel_contacts(self) -> np.ndarray:
        """Which wheels touch the ground after the last step, shape (n, 2): (left, right)."""
        touching = [bool(self._ground_points(k)) for k in self.wheel_links]
        return np.array(touching).reshape(self.n, 2)

    def contacts(self) -> np.ndarray:
        """Which wheel pairs touch the ground (either wheel), shape (n,) of bool."""
        return self.wheel_contacts().any(axis=1)

    def ground_contact_points(self) -> list[tuple[str, np.ndarray, float]]:
        """Every contact of the robot with the ground: (body name, world point [m], normal force [N])."""
        names = {-1: link_name(1)}
        for k in range(pybullet.getNumJoints(self.body, physicsClientId=self.client)):
            names[k] = pybullet.getJointInfo(self.body, k, physicsClientId=self.client)[12].decode()
        return [(names[p[3]], np.array(p[6]), p[9]) for p in self._ground_points()]

    def non_wheel_contacts(self) -> list[str]:
        """Names of the bodies other than wheels that touch the ground (should be empty)."""
        wheels = {wheel_link_name(i, s) for i in range(1, self.n + 1) for s in ('left', 'right')}
        return sorted({name for name, _, _ in self.ground_contact_points() if name not in wheels})

    def clearance(self, links) -> np.ndarray:
        """Smallest distance [m] of each pybullet link index in ``links`` to the ground (<= 0.1 m)."""
        out = []
        for k in links:
            points = pybullet.getClosestPoints(
                self.body, self.ground, 0.1, linkIndexA=k, physicsClientId=self.client
            )
            out.append(min((p[8] for p in points), default=0.1))
        return np.array(out)

    def body_clearance(self) -> float:
        """Smallest ground distance of any link box or carrier [m]."""
        return float(self.clearance(self.link_indices + self.carrier_links).min())

    def wheel_pair_velocities(self) -> np.ndarray:
        """Velocity of the axle midpoint of each wheel pair, shape (n, 3) [m/s]."""
        states = pybullet.getLinkStates(
            self.body, self.wheel_links, computeLinkVelocity=1, physicsClientId=self.client
        )
        v = np.array([s[6] for s in states]).reshape(self.n, 2, 3)
        return v.mean(axis=1)

    def lateral_slip(self) -> np.ndarray:
        """Lateral velocity of each wheel pair's axle midpoint [m/s], shape (n,).

        The lateral axis of pair i is ``(-sin th_i, cos th_i)`` of the carrying link i + 1;
        with the wheels on the ground this is the slip the nonholonomic constraint forbids.
        """
        yaws = self.link_poses()[1:, 5]
        v = self.wheel_pair_velocities()
        return -np.sin(yaws) * v[:, 0] + np.cos(yaws) * v[:, 1]

    # ------------------------------------------------------------------ actuator hooks
    def _write_yaw_velocities(self, velocities: np.ndarray) -> None:
        self.yaw_servo.command(velocities, self.time_s)

    def _drive_yaw(self) -> None:
        """Advance the yaw servos' integrated-rate targets by one step and send them."""
        states = pybullet.getJointStates(self.body, self.yaw_joints, physicsClientId=self.client)
        angle = np.array([s[0] for s in states])
        rate, torque = self.yaw_servo.step(self.time_s, self.time_step_s, np.array([s[1] for s in states]))
        lag, limit = self.physics.yaw_max_lag_rad, self.robot.phi_limit_rad
        target = self._yaw_target + rate * self.time_step_s
        target = np.clip(np.clip(target, angle - lag, angle + lag), -limit, limit)
        self._yaw_target = target
        gain = self.physics.yaw_position_gain
        pybullet.setJointMotorControlArray(
            self.body,
            self.yaw_joints,
            pybullet.POSITION_CONTROL,
            targetPositions=target.tolist(),
            targetVelocities=rate.tolist(),
            forces=torque.tolist(),
            positionGains=[gain] * self.n,
            velocityGains=[1.0] * self.n,
            physicsClientId=self.client,
        )

    def _servo_time_s(self) -> float:
        """Time since the last reset [s], from whole steps.

        The pitch profiles of a run after a reset then see exactly the times of a fresh start.
        """
        return (self.step_count - self._reset_step) / self.physics.rate_hz

    def _write_pitch_positions(self, positions: np.ndarray) -> None:
        self.pitch_servo.command(positions, self._servo_time_s())
        self._drive_pitch()

    def _drive_pitch(self) -> None:
        """Drive the pitch servos towards their profile reference now (the goal after the bus latency).

        Each servo follows its trapezoidal profile (:class:`~sim_bridge.servo_model.PitchServoModel`).
        With a stiffness k > 0 (robot.yaml ``pitch_servo_stiffness_nm_per_rad``) it is the MX-106's
        P loop on its motor: the torque ``k (reference - angle)`` within the torque limit, a joint
        torque, and the motor's back-EMF ``b (reference rate - rate)``, ``b`` = stall torque /
        no-load speed (the slope of the torque-speed line), as pybullet's velocity motor with the
        force limit ``b |reference rate - rate|`` (a constraint solved with the contacts, so the
        damping is implicit).  Under a static load T the joint gives T / k.  The spring is
        explicit: the rotor's inertia in the body (``SimGeometry.pitch_rotor_inertia_kg_m2``)
        keeps it stable at 240 Hz.  k = 0: pybullet's position motor, rigid up to the torque limit.
        """
        if self.body < 0:
            return
        reference, rate = self.pitch_servo.reference(self._servo_time_s())
        stiffness = self.robot.pitch_servo_stiffness_nm_per_rad
        states = pybullet.getJointStates(self.body, self.pitch_joints, physicsClientId=self.client)
        angle, speed = np.array([s[0] for s in states]), np.array([s[1] for s in states])
        # The torque each servo applied over the last step: its P loop's and its motor's.
        self._pitch_torque_peak = np.maximum(
            self._pitch_torque_peak, np.abs(self._pitch_spring + np.array([s[3] for s in states]))
        )
        limit = self.pitch_servo.torque(speed)
        c = self.client
        if stiffness > 0.0:
            self._pitch_spring = np.clip(stiffness * (reference - angle), -limit, limit)
            back_emf = self.robot.servo_stall_torque_nm / self.robot.servo_max_speed_rad_s
            pybullet.setJointMotorControlArray(
                self.body,
                self.pitch_joints,
                pybullet.VELOCITY_CONTROL,
                targetVelocities=rate.tolist(),
                forces=(back_emf * np.abs(rate - speed)).tolist(),
                physicsClientId=c,
            )
            pybullet.setJointMotorControlArray(
                self.body,
                self.pitch_joints,
                pybullet.TORQUE_CONTROL,
                forces=self._pitch_spring.tolist(),
                physicsClientId=c,
            )
            return
        pybullet.setJointMotorControlArray(
            self.body,
            self.pitch_joints,
            pybullet.POSITION_CONTROL,
            targetPositions=reference.tolist(),
            targetVelocities=rate.tolist(),
            forces=limit.tolist(),
            positionGains=[self.physics.pitch_position_gain] * self.n,
            velocityGains=[1.0] * self.n,
            physicsClientId=c,
        )

    def take_pitch_torque_peaks(self) -> np.ndarray:
        """Largest |torque| [N m] each pitch motor applied in a step since the last call, shape (n,)."""
        peaks, self._pitch_torque_peak = self._pitch_torque_peak, np.zeros(self.n)
        return peaks

    def pitch_reaction_torques(self) -> np.ndarray:
        """Joint reaction torque [N m] of each pitch joint about its axis after the last step, shape (n,).

        pybullet's force-torque sensor: the moment the joint transmits between its two bodies,
        about the joint axis (the link frame's lateral axis ``y``).
        """
        states = pybullet.getJointStates(self.body, self.pitch_joints, physicsClientId=self.client)
        return np.array([s[2][4] for s in states])

    def _shutdown(self) -> None:
        if self.client >= 0:
            try:
                pybullet.disconnect(physicsClientId=self.client)
            except pybullet.error:
                pass
            self.client = -1
