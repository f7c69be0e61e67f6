"""The MX-106 chain as a :class:`~snake_shape_ros.robot_interface.RobotInterface`, in SI units.

Yaw servos run in velocity mode, pitch servos in position mode.  This module owns the ID map
(``config/dynamixel.yaml``), the SI <-> counts conversion, the start-up sequence, the
read/write cycle and the bus-level safety: the yaw joint limit guard of every read cycle,
communication-loss stop, hardware-fault stop, the servos' own Bus Watchdog and the reboot of
faulted servos.  It imports no ROS package.

Conversion, per joint with ``direction`` s (+-1) and ``zero_offset_rad`` z::

    servo angle [rad] = (counts - 2048) * 2 pi / 4096
    joint angle [rad] = s * (servo angle - z)
    joint rate [rad/s] = s * velocity counts * 0.229 rpm
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from snake_shape_ros.dynamixel import control_table as ct
from snake_shape_ros.dynamixel.bus import BusError, CommError, DynamixelBus, latency_timer_warning
from snake_shape_ros.dynamixel.quantization import RateQuantizer
from snake_shape_ros.params import ParameterError, RobotParams, _read_yaml, config_dir
from snake_shape_ros.robot_interface import CommandRejected, JointStateSI, RobotInterface

SUPPORTED_BAUD_RATES = (57600, 115200, 1000000, 2000000, 3000000, 4000000)
JOINT_KEYS = ('id', 'direction', 'zero_offset_rad', 'min_rad', 'max_rad')
STATE_OK = 'ok'
STATE_COMM_ERROR = 'communication error'
STATE_HARDWARE_FAULT = 'hardware fault'
REBOOT_WAIT_S = 1.0


@dataclass
class ServoConfig:
    """One joint's servo: ID, role, direction, zero offset and limits [rad]."""

    joint: str
    servo_id: int
    role: str  # 'yaw' (velocity mode) or 'pitch' (position mode)
    direction: int = 1
    zero_offset_rad: float = 0.0
    min_rad: float = -math.pi / 2
    max_rad: float = math.pi / 2

    @property
    def label(self) -> str:
        """``joint (ID n)`` for messages."""
        return f'{self.joint} (ID {self.servo_id})'

    def angle_to_counts(self, angle_rad: float) -> int:
        """Joint angle [rad] -> Goal Position counts (unclamped)."""
        servo_angle = self.direction * angle_rad + self.zero_offset_rad
        return int(round(ct.CENTER_COUNTS + servo_angle / ct.POSITION_UNIT_RAD))

    def counts_to_angle(self, counts: int) -> float:
        """Present Position counts -> joint angle [rad]."""
        return self.direction * ((counts - ct.CENTER_COUNTS) * ct.POSITION_UNIT_RAD - self.zero_offset_rad)

    def rate_to_counts(self, rate_rad_s: float) -> int:
        """Joint rate [rad/s] -> Goal Velocity counts (unclamped)."""
        return int(round(self.direction * rate_rad_s / ct.VELOCITY_UNIT_RAD_S))

    def counts_to_rate(self, counts: int) -> float:
        """Present Velocity counts -> joint rate [rad/s]."""
        return self.direction * counts * ct.VELOCITY_UNIT_RAD_S

    def position_limit_counts(self) -> tuple[int, int]:
        """(Min Position Limit, Max Position Limit) register values of the joint limits."""
        a, b = self.angle_to_counts(self.min_rad), self.angle_to_counts(self.max_rad)
        return min(a, b), max(a, b)


@dataclass
class BusConfig:
    """Port, baud rate and servos (yaw joints head to tail, then pitch joints)."""

    port: str
    baud_rate: int
    servos: list[ServoConfig] = field(default_factory=list)
    source: str = ''

    @property
    def yaw(self) -> list[ServoConfig]:
        """Yaw-joint servos, head to tail."""
        return [s for s in self.servos if s.role == 'yaw']

    @property
    def pitch(self) -> list[ServoConfig]:
        """Pitch-joint servos, head to tail."""
        return [s for s in self.servos if s.role == 'pitch']


def default_config_path() -> Path:
    """Return the path of the package's ``config/dynamixel.yaml``."""
    return config_dir() / 'dynamixel.yaml'


def load_bus_config(
    path: str | Path | None, robot: RobotParams, port: str = '', baud_rate: int = 0
) -> BusConfig:
    """Load the ID map of ``dynamixel.yaml`` (``dynamixel_driver.ros__parameters`` section).

    Parameters
    ----------
    path : str or Path, optional
        The file; None or '' for the package's own.
    robot : RobotParams
        Joint names and limits (from ``robot.yaml``).
    port, baud_rate : optional
        Override the file's ``port`` and ``baud_rate`` when non-empty / non-zero.

    Raises
    ------
    ParameterError
        Missing port, unsupported baud rate, unknown or missing joints, duplicate IDs,
        bad directions or limits; the message names the file and the joint.
    """
    path = Path(path) if path else default_config_path()
    data = _read_yaml(path)
    try:
        section = data['dynamixel_driver']['ros__parameters']
    except (KeyError, TypeError) as exc:
        raise ParameterError(f'{path}: no dynamixel_driver.ros__parameters section') from exc
    if not isinstance(section, dict):
        raise ParameterError(f'{path}: dynamixel_driver.ros__parameters is not a mapping')
    section = dict(section)
    if port:
        section['port'] = port
    if baud_rate:
        section['baud_rate'] = baud_rate
    return bus_config_from_mapping(section, robot, str(path))


def bus_config_from_mapping(section: dict, robot: RobotParams, where: str = 'dynamixel config') -> BusConfig:
    """Build and check a :class:`BusConfig` from a mapping with port, baud_rate and joints."""
    port = section.get('port')
    if not isinstance(port, str) or not port.strip():
        raise ParameterError(f'{where}: no serial "port" given (e.g. port: /dev/ttyUSB0)')
    baud = section.get('baud_rate')
    if isinstance(baud, bool) or not isinstance(baud, int) or baud not in SUPPORTED_BAUD_RATES:
        raise ParameterError(
            f'{where}: baud_rate {baud!r} is not one of {", ".join(str(b) for b in SUPPORTED_BAUD_RATES)}'
        )
    joints = section.get('joints')
    if not isinstance(joints, dict) or not joints:
        raise ParameterError(f'{where}: no "joints" map (joint name -> id, direction, ...)')
    roles = {name: 'yaw' for name in robot.yaw_joint_names}
    roles.update({name: 'pitch' for name in robot.pitch_joint_names})
    unknown = sorted(set(joints) - set(roles))
    if unknown:
        raise ParameterError(
            f'{where}: unknown joint(s) {", ".join(unknown)}: robot.yaml names {", ".join(roles)}'
        )
    missing = [name for name in roles if name not in joints]
    if missing:
        raise ParameterError(f'{where}: no servo for joint(s) {", ".join(missing)}')
    servos = [_servo_config(name, roles[name], joints[name], robot, where) for name in roles]
    by_id: dict[int, list[str]] = {}
    for servo in servos:
        by_id.setdefault(servo.servo_id, []).append(servo.joint)
    duplicates = {i: names for i, names in by_id.items() if len(names) > 1}
    if duplicates:
        text = '; '.join(f'ID {i} for {" and ".join(names)}' for i, names in sorted(duplicates.items()))
        raise ParameterError(f'{where}: duplicate servo IDs: {text}')
    return BusConfig(port=port.strip(), baud_rate=baud, servos=servos, source=where)


def _servo_config(name: str, role: str, entry, robot: RobotParams, where: str) -> ServoConfig:
    here = f'{where}: joints.{name}'
    if not isinstance(entry, dict):
        raise ParameterError(f'{here}: expected a mapping with {", ".join(JOINT_KEYS)}')
    unknown = sorted(set(entry) - set(JOINT_KEYS))
    if unknown:
        raise ParameterError(f'{here}: unknown key(s) {", ".join(unknown)}')
    servo_id = entry.get('id')
    if isinstance(servo_id, bool) or not isinstance(servo_id, int) or not 0 <= servo_id <= 252:
        raise ParameterError(f'{here}: id {servo_id!r} must be an integer 0..252')
    direction = entry.get('direction', 1)
    if direction not in (1, -1) or isinstance(direction, bool):
        raise ParameterError(f'{here}: direction {direction!r} must be 1 or -1')
    limit = robot.phi_limit_rad if role == 'yaw' else robot.pitch_limit_rad
    values = {}
    for key, default in (('zero_offset_rad', 0.0), ('min_rad', -limit), ('max_rad', limit)):
        value = entry.get(key, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ParameterError(f'{here}: {key} {value!r} is not a finite number')
        values[key] = float(value)
    if abs(values['zero_offset_rad']) > math.pi:
        raise ParameterError(f'{here}: zero_offset_rad {values["zero_offset_rad"]} is beyond +-pi')
    if not -limit - 1e-9 <= values['min_rad'] < values['max_rad'] <= limit + 1e-9:
        raise ParameterError(
            f'{here}: limits [{values["min_rad"]}, {values["max_rad"]}] rad must be '
            f'increasing and within +-{limit:.4f} rad of robot.yaml'
        )
    servo = ServoConfig(name, servo_id, role, direction, **values)
    low, high = servo.position_limit_counts()
    if low < ct.POSITION_MIN_COUNTS or high > ct.POSITION_MAX_COUNTS:
        raise ParameterError(
            f'{here}: with zero_offset_rad the limits fall outside one servo turn '
            f'({low}..{high} counts, allowed 0..4095)'
        )
    return servo


class DynamixelRobot(RobotInterface):
    """MX-106 servos on one bus behind the SI robot contract.

    Parameters
    ----------
    robot : RobotParams
        Geometry, limits and joint names.
    config : BusConfig
        Port, baud rate and ID map.
    command_timeout_s : float
        Command watchdog [s] (yaw velocities to zero without a fresh command).
    bus_watchdog_s : float
        The servos' own Bus Watchdog [s], 0.02..2.54 in 20 ms steps; 0 leaves it off.
    comm_failure_limit : int
        Consecutive failed read cycles that stop commanding (communication error state).
    keep_torque_on : bool
        Leave torque on at :meth:`close` (the servos then hold, and stop when the Bus
        Watchdog expires).
    usb_latency_ms : float
        USB-serial latency [ms] the reply timeouts allow for (timeout = 2 x this + 2 ms + transfer).
    cycle_period_s : float
        Period of the read cycle (:meth:`poll`) [s]; the yaw limit guard looks this far ahead.
    log : callable, optional
        ``log(level, text)`` with level 'info', 'warn' or 'error'.
    velocity_rounding : {'carry', 'nearest'}
        How a joint rate becomes Goal Velocity counts (0.229 rpm each): ``carry`` adds the
        remainder of the last rounding to the next command, so that the integrated rate is the
        one asked for (:class:`~snake_shape_ros.dynamixel.quantization.RateQuantizer`); ``nearest``
        rounds each command on its own, and rates below half a unit (0.012 rad/s) never move.
    velocity_rewrite : bool
        Re-send the held yaw rates, rounded with the carry, in every :meth:`poll`: the goal then
        alternates between the two units around the asked rate within a few read cycles
        rather than a few commands (in the pybullet robustness runs this cut the wheels' slip
        from 0.21 to 0.09 m and the final joint error from 0.009 to 0.002 rad).
    """

    def __init__(
        self,
        robot: RobotParams,
        config: BusConfig,
        command_timeout_s: float = 0.5,
        bus_watchdog_s: float = 0.2,
        comm_failure_limit: int = 5,
        keep_torque_on: bool = False,
        usb_latency_ms: float = 16.0,
        cycle_period_s: float = 0.01,
        log=None,
        velocity_rounding: str = 'carry',
        velocity_rewrite: bool = True,
    ):
        super().__init__(robot, command_timeout_s)
        if velocity_rounding not in ('carry', 'nearest'):
            raise ParameterError(f'velocity_rounding {velocity_rounding!r} is not carry or nearest')
        self.velocity_rewrite = bool(velocity_rewrite) and velocity_rounding == 'carry'
        self._rate_quantizer = RateQuantizer(
            ct.VELOCITY_UNIT_RAD_S, robot.n_joints, velocity_rounding == 'carry'
        )
        self.config = config
        self.bus = DynamixelBus(config.port, config.baud_rate, usb_latency_ms)
        self.yaw_servos = config.yaw
        self.pitch_servos = config.pitch
        self.servos = {s.servo_id: s for s in config.servos}
        self.bus_watchdog_counts = int(round(bus_watchdog_s / ct.BUS_WATCHDOG_UNIT_S))
        if bus_watchdog_s and not 1 <= self.bus_watchdog_counts <= ct.BUS_WATCHDOG_MAX_COUNTS:
            raise ParameterError(f'bus_watchdog_s {bus_watchdog_s} is outside 0.02..2.54 s')
        self.comm_failure_limit = int(comm_failure_limit)
        self.keep_torque_on = keep_torque_on
        self._log = log or (lambda level, text: None)
        self.velocity_limit_counts = min(
            ct.VELOCITY_LIMIT_MAX_COUNTS, math.ceil(robot.servo_max_speed_rad_s / ct.VELOCITY_UNIT_RAD_S)
        )
        self.cycle_period_s = float(cycle_period_s)
        # Pitch servos move on a trapezoidal profile (robot.yaml): a lift takes robot.lift_time_s().
        self.pitch_profile_velocity_counts = min(
            self.velocity_limit_counts, round(robot.pitch_profile_velocity_rad_s / ct.VELOCITY_UNIT_RAD_S)
        )
        self.pitch_profile_acceleration_counts = min(
            ct.PROFILE_ACCELERATION_MAX_COUNTS,
            round(robot.pitch_profile_acceleration_rad_s2 / ct.ACCELERATION_UNIT_RAD_S2),
        )
        self.yaw_goal_counts: dict[int, int] = {}  # Goal Velocity last written per yaw servo
        self.limit_stops = 0  # read cycles in which the limit guard stopped a yaw joint
        n = self.n
        self._state = JointStateSI(0.0, np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n))
        self.present_counts: dict[int, int] = {}
        self.state = STATE_OK
        self.consecutive_failures = 0
        self.failure_counts = {i: 0 for i in self.servos}
        self.comm_failures_total = 0
        self.failed_ids: list[int] = []
        self.hardware_errors: dict[int, int] = {}
        self.watchdog_expiries = 0
        self.alert_seen = False
        self.started = False

    # ------------------------------------------------------------------ start-up
    def start(self) -> list[str]:
        """Open the port, check and configure every servo, torque on holding the present pose.

        Returns
        -------
        list of str
            Warnings for a person (latency timer, pitch poses outside the limits).

        Raises
        ------
        BusError
            Port problems, no servo answering (wrong baud rate), missing servos or wrong models.
        """
        warnings = []
        self.bus.open()
        try:
            note = latency_timer_warning(self.config.port)
            if note:
                warnings.append(note)
            self._check_presence()
            for servo in self.config.servos:
                warnings += self._configure(servo, arm_watchdog=False)
            # Armed once all are configured: the unicasts to the others do not feed a servo's
            # Bus Watchdog, and 16 servos' set-up takes longer than 0.2 s on a slow USB link.
            for servo in self.config.servos:
                self._arm_bus_watchdog(servo.servo_id)
            self._read_present(strict=True)
        except BaseException:
            self._torque_off_all()
            self.bus.close()
            raise
        self.started = True
        return warnings

    def _check_presence(self) -> None:
        models = {}
        for servo in self.config.servos:
            model = None
            for _ in range(3):  # a single lost reply is not a missing servo
                model = self.bus.ping(servo.servo_id)
                if model is not None:
                    break
            models[servo.servo_id] = model
        missing = [s for s in self.config.servos if models[s.servo_id] is None]
        where = f'{self.config.port} at {self.config.baud_rate} baud'
        if len(missing) == len(self.config.servos):
            raise BusError(
                f'no servo answered on {where}; check baud_rate (MX-106 2.0 factory default '
                f'57600), the power supply and the cable'
            )
        if missing:
            raise BusError(
                f'{len(missing)} servo(s) not answering on {where}: {", ".join(s.label for s in missing)}'
            )
        wrong = [
            f'{s.label} is model {models[s.servo_id]}'
            for s in self.config.servos
            if models[s.servo_id] != ct.MODEL_NUMBER_MX106_P2
        ]
        if wrong:
            raise BusError(f'not MX-106 2.0 (model {ct.MODEL_NUMBER_MX106_P2}): {", ".join(wrong)}')

    def _configure(self, servo: ServoConfig, arm_watchdog: bool = True) -> list[str]:
        """Write one servo's settings: torque off first (EEPROM rows), torque on holding at the end."""
        warnings = []
        sid = servo.servo_id
        self.bus.write(sid, ct.TORQUE_ENABLE, 0)
        self.bus.write(sid, ct.BUS_WATCHDOG, 0)  # clears an expired watchdog of an earlier run
        self.bus.write(sid, ct.RETURN_DELAY_TIME, 0)
        mode = ct.MODE_VELOCITY if servo.role == 'yaw' else ct.MODE_POSITION
        self.bus.write(sid, ct.OPERATING_MODE, mode)
        self.bus.write(sid, ct.VELOCITY_LIMIT, self.velocity_limit_counts)
        low, high = servo.position_limit_counts()
        self.bus.write(sid, ct.MAX_POSITION_LIMIT, high)
        self.bus.write(sid, ct.MIN_POSITION_LIMIT, low)
        if servo.role == 'yaw':
            # No profile in velocity mode: the limit guard's stop must act at once.
            self.bus.write(sid, ct.PROFILE_ACCELERATION, 0)
            self.bus.write(sid, ct.GOAL_VELOCITY, 0)
            self.yaw_goal_counts[sid] = 0
        else:
            self.bus.write(sid, ct.PROFILE_ACCELERATION, self.pitch_profile_acceleration_counts)
            self.bus.write(sid, ct.PROFILE_VELOCITY, self.pitch_profile_velocity_counts)
            present = self.bus.read(sid, ct.PRESENT_POSITION)
            hold = min(max(present, low), high)
            if hold != present:
                warnings.append(
                    f'{servo.label} is outside its limits ({servo.counts_to_angle(present):.3f} rad); '
                    f'it moves to {servo.counts_to_angle(hold):.3f} rad at torque on'
                )
            self.bus.write(sid, ct.GOAL_POSITION, hold)
        self.bus.write(sid, ct.TORQUE_ENABLE, 1)
        if arm_watchdog:
            self._arm_bus_watchdog(sid)
        return warnings

    def _arm_bus_watchdog(self, sid: int) -> None:
        if self.bus_watchdog_counts:
            self.bus.write(sid, ct.BUS_WATCHDOG, self.bus_watchdog_counts)

    # ------------------------------------------------------------------ the cycle
    def read_state(self) -> JointStateSI:
        """Return the newest measured joint state (from the last :meth:`poll`)."""
        return self._state

    def poll(self, now_s: float) -> list[str]:
        """One read cycle: present velocity + position of every servo; failure bookkeeping.

        Returns
        -------
        list of str
            Events for a person (entering the communication error state).
        """
        events = []
        failed = self._read_present(strict=False)
        self._state.stamp_s = now_s
        if failed:
            self.consecutive_failures += 1
            self.comm_failures_total += 1
            for sid in failed:
                self.failure_counts[sid] += 1
            if self.consecutive_failures >= self.comm_failure_limit and self.state == STATE_OK:
                self.failed_ids = failed
                self.state = STATE_COMM_ERROR
                self._stop_all()
                events.append(
                    f'{self.consecutive_failures} read cycles failed in a row; commanding stopped. '
                    f'No valid reply from: {", ".join(self.servos[i].label for i in failed)}'
                )
        else:
            self.consecutive_failures = 0
        if self.velocity_rewrite and self.commanding and np.any(self.yaw_velocity_command):
            # The held rate again, with the carried remainder (its integral stays the one
            # asked), and the limit guard's look-ahead, to every servo with a fresh reading.
            fresh = [s for s in self.yaw_servos if s.servo_id not in failed]
            values = self._yaw_goal_counts(self.yaw_velocity_command, fresh)
            held = dict(zip((s.servo_id for s in self.yaw_servos), self.yaw_velocity_command, strict=True))
            if any(
                c == 0 and held[sid] != 0.0 and self.yaw_goal_counts.get(sid) for sid, c in values.items()
            ):
                self.limit_stops += 1  # the guard stopped a joint that was moving
            self._sync_write(ct.GOAL_VELOCITY, values)
        else:
            self._guard_yaw_limits(failed)
        return events

    def _guard_yaw_limits(self, failed: list[int]) -> None:
        """Stop, in this read cycle, every yaw joint that would pass its limit before the next one.

        Velocity mode ignores the position limits, and commands come at the controller's rate
        (5-50 Hz) or stop altogether, so the guard runs on every fresh reading (100 Hz).
        """
        if not self.commanding or not any(self.yaw_goal_counts.values()):
            return
        fresh = [s for s in self.yaw_servos if s.servo_id not in failed]
        values = self._yaw_goal_counts(self.yaw_velocity_command, fresh, move_carry=False)
        changed = {sid: c for sid, c in values.items() if c != self.yaw_goal_counts.get(sid)}
        if changed:
            self.limit_stops += 1
            self._sync_write(ct.GOAL_VELOCITY, changed)

    def _read_present(self, strict: bool) -> list[int]:
        replies, failed = self.bus.sync_read(ct.PRESENT_BLOCK_ADDRESS, ct.PRESENT_BLOCK_SIZE, self.servos)
        if strict and failed:
            raise BusError(f'no state from {", ".join(self.servos[i].label for i in failed)}')
        for sid, (error, data) in replies.items():
            if error & ct.ALERT_BIT:
                self.alert_seen = True
            velocity = ct.to_signed(int.from_bytes(data[0:4], 'little'), 4)
            position = ct.to_signed(int.from_bytes(data[4:8], 'little'), 4)
            self.present_counts[sid] = position
            servo = self.servos[sid]
            group = self.yaw_servos if servo.role == 'yaw' else self.pitch_servos
            index = group.index(servo)
            if servo.role == 'yaw':
                self._state.yaw_position[index] = servo.counts_to_angle(position)
                self._state.yaw_velocity[index] = servo.counts_to_rate(velocity)
            else:
                self._state.pitch_position[index] = servo.counts_to_angle(position)
                self._state.pitch_velocity[index] = servo.counts_to_rate(velocity)
        return failed

    def check_hardware(self) -> list[str]:
        """Read Hardware Error Status and Bus Watchdog of every servo; act on faults.

        A hardware error stops every joint (hardware fault state until :meth:`reboot_faulted`);
        an expired Bus Watchdog is re-armed after stopping the yaw joints.

        Returns
        -------
        list of str
            Events for a person.
        """
        events = []
        self.alert_seen = False
        # One block 70..98 holds both rows; its size also tells it apart from a late state reply.
        replies, _ = self.bus.sync_read(ct.STATUS_BLOCK_ADDRESS, ct.STATUS_BLOCK_SIZE, self.servos)
        new = {}
        expired = []
        for sid, (_, data) in replies.items():
            bits = data[0]
            if bits and self.hardware_errors.get(sid) != bits:
                try:
                    bits = self.bus.read(sid, ct.HARDWARE_ERROR_STATUS)  # confirm before stopping all
                except CommError:
                    pass  # the sync read said so; a lost confirmation is no all-clear
                if bits:
                    new[sid] = bits
            if bits:
                self.hardware_errors[sid] = bits
            watchdog = ct.to_signed(data[ct.BUS_WATCHDOG.address - ct.STATUS_BLOCK_ADDRESS], 1)
            if watchdog == ct.BUS_WATCHDOG_EXPIRED and self.bus_watchdog_counts:
                expired.append(sid)
        if new:
            self.state = STATE_HARDWARE_FAULT
            self._stop_all()
            text = '; '.join(
                f'{self.servos[i].label}: {", ".join(ct.decode_hardware_error(b))}' for i, b in new.items()
            )
            events.append(f'hardware error, all joints stopped: {text}')
        if expired and self.state == STATE_OK:
            self.watchdog_expiries += 1
            for sid in expired:
                self._rearm_bus_watchdog(sid)
            self._stop_all()
            events.append(
                f'Bus Watchdog expired (no packet for {self.bus_watchdog_counts * 20} ms) on '
                f'{", ".join(self.servos[i].label for i in expired)}; stopped and re-armed'
            )
        return events

    def _rearm_bus_watchdog(self, sid: int) -> None:
        try:
            self.bus.write(sid, ct.BUS_WATCHDOG, 0)
            self.bus.write(sid, ct.BUS_WATCHDOG, self.bus_watchdog_counts)
        except CommError as exc:
            self._log('warn', str(exc))

    # ------------------------------------------------------------------ commands
    @property
    def commanding(self) -> bool:
        """True when goals may reach the servos (no communication error, no hardware fault)."""
        return self.state == STATE_OK

    def _write_yaw_velocities(self, velocities: np.ndarray) -> None:
        if not self.commanding and np.any(velocities):
            raise CommandRejected(f'driver in {self.state} state: yaw command refused')
        self._sync_write(ct.GOAL_VELOCITY, self._yaw_goal_counts(velocities, self.yaw_servos))

    def _yaw_goal_counts(self, velocities, servos, move_carry: bool = True) -> dict[int, int]:
        """Goal Velocity counts of ``servos`` for the yaw rates, zero where a limit is near.

        Velocity mode ignores the position limits: a joint whose last measured angle, advanced
        by one read cycle at its rate, reaches a limit gets zero rate toward that limit.  The
        rates are rounded to counts by the driver's :class:`RateQuantizer` (with the carry, only
        the carry of the servos written moves).
        """
        wanted = {s.servo_id for s in servos}
        rates = np.array(velocities, dtype=float)
        for k, (servo, angle) in enumerate(zip(self.yaw_servos, self._state.yaw_position, strict=True)):
            ahead = angle + rates[k] * self.cycle_period_s
            if (ahead >= servo.max_rad and rates[k] > 0.0) or (ahead <= servo.min_rad and rates[k] < 0.0):
                rates[k] = 0.0
        sent = np.array([move_carry and s.servo_id in wanted for s in self.yaw_servos])
        joint_counts = self._rate_quantizer.counts(rates, sent)
        values = {}
        for servo, counts in zip(self.yaw_servos, joint_counts, strict=True):
            if servo.servo_id not in wanted:
                continue
            counts = servo.direction * int(counts)
            values[servo.servo_id] = max(-self.velocity_limit_counts, min(self.velocity_limit_counts, counts))
        return values

    def _write_pitch_positions(self, positions: np.ndarray) -> None:
        if not self.commanding:
            raise CommandRejected(f'driver in {self.state} state: pitch command refused')
        values = {}
        for servo, angle in zip(self.pitch_servos, positions, strict=True):
            low, high = servo.position_limit_counts()
            values[servo.servo_id] = min(max(servo.angle_to_counts(angle), low), high)
        self._sync_write(ct.GOAL_POSITION, values)

    def _sync_write(self, reg: ct.Register, values: dict[int, int]) -> None:
        if not self.bus.is_open:
            return
        try:
            self.bus.sync_write(reg, values)
            if reg is ct.GOAL_VELOCITY:
                self.yaw_goal_counts.update(values)
        except BusError as exc:
            self.consecutive_failures += 1
            self.comm_failures_total += 1
            self._log('error', str(exc))

    def _stop_all(self) -> None:
        """Zero every yaw velocity and hold every pitch servo where it is (goes out even in a fault)."""
        self.yaw_velocity_command = np.zeros(self.n)
        self._sync_write(ct.GOAL_VELOCITY, {s.servo_id: 0 for s in self.yaw_servos})
        hold = {
            s.servo_id: self.present_counts[s.servo_id]
            for s in self.pitch_servos
            if s.servo_id in self.present_counts and s.servo_id not in self.hardware_errors
        }
        self._sync_write(ct.GOAL_POSITION, hold)

    def safe_state(self) -> None:
        """Zero yaw velocity and every wheel down; in a fault state: stop and hold instead."""
        if self.commanding:
            super().safe_state()
        else:
            self._stop_all()

    # ------------------------------------------------------------------ recovery
    def reboot_faulted(self) -> tuple[bool, str]:
        """Reboot every servo with a hardware error or failed communication; restore its settings.

        Returns
        -------
        ok : bool
            True when every servo is healthy again and commanding resumed.
        message : str
            What was done, per servo.
        """
        targets = sorted(set(self.hardware_errors) | set(self.failed_ids))
        if not targets:
            return True, 'no faulted servo'
        notes, still = [], []
        for sid in targets:
            servo = self.servos[sid]
            self.bus.reboot(sid)
            if self.bus.wait_for(sid, REBOOT_WAIT_S) is None:
                still.append(sid)
                notes.append(f'{servo.label}: no answer after reboot')
                continue
            try:
                bits = self.bus.read(sid, ct.HARDWARE_ERROR_STATUS)
                if bits:
                    still.append(sid)
                    notes.append(f'{servo.label}: still {", ".join(ct.decode_hardware_error(bits))}')
                    continue
                self._configure(servo)
            except CommError as exc:
                still.append(sid)
                notes.append(f'{servo.label}: {exc}')
                continue
            self.hardware_errors.pop(sid, None)
            notes.append(f'{servo.label}: rebooted and configured')
        self.failed_ids = [i for i in self.failed_ids if i in still]
        if still:
            return False, '; '.join(notes)
        self.state = STATE_OK
        self.consecutive_failures = 0
        self.stop_yaw()
        self.watchdog_tripped = True
        return True, '; '.join(notes)

    # ------------------------------------------------------------------ shutdown
    def _torque_off_all(self) -> None:
        if not self.bus.is_open:
            return
        for sid in self.servos:
            try:
                self.bus.write(sid, ct.TORQUE_ENABLE, 0)
            except CommError as exc:
                self._log('warn', f'torque off: {exc}')

    def _shutdown(self) -> None:
        if not self.bus.is_open:
            return
        try:
            if not self.keep_torque_on:
                self._torque_off_all()
        finally:
            self.bus.close()
