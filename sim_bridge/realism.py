"""Realism profiles of the simulated hardware: which models the plant composes, with what figures.

``config/realism.yaml`` names the profiles (``ideal``: every model off; ``hardware``: the MX-106
servos on a 1 Mbit/s bus, optical mocap, a real floor; both on the paper's body) and gives the
source of every figure.  :class:`RealismSettings` is the typed, validated form; the models that use it are

- :class:`sim_bridge.servo_model.YawServoModel` / :class:`~sim_bridge.servo_model.PitchServoModel`:
  velocity quantization, velocity-loop lag, torque-speed limit, command latency;
- :class:`sim_bridge.servo_model.JointStateChannel`: encoder counts, rate and latency of
  ``joint_states``;
- :mod:`sim_bridge.body_builder`: the body, the paper's (pitch joints at the wheel axles, rigid
  yaw joint units) or the carrier-arm body;
- :class:`sim_bridge.mocap.MocapEmulator`: noise, latency with jitter, dropouts;
- :class:`sim_bridge.plant.PhysicsSettings`: floor friction and rolling resistance.

The controller never sees which profile runs.  No ROS here.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

from snake_shape_ros.dynamixel import control_table as ct
from snake_shape_ros.params import ParameterError, _field, _read_yaml, config_dir, from_mapping

ROUNDING = ('nearest', 'carry')
# Quanta a profile names instead of typing a rounded copy: the Dynamixel driver's own units, so
# that a simulated count converts to the angle the driver would report (1024 counts: pi/2).
NAMED_QUANTA = {
    'velocity_unit_rad_s': {'mx106': ct.VELOCITY_UNIT_RAD_S},
    'position_unit_rad': {'mx106': ct.POSITION_UNIT_RAD},
}
BODIES = ('paper', 'carrier_arm')
# The body of each robot.yaml lift_mechanism.
BODY_OF_MECHANISM = {'pitch_at_axle': 'paper', 'carrier_arm': 'carrier_arm'}


@dataclass(frozen=True)
class RealismSettings:
    """One realism profile; the defaults are the ``ideal`` profile.

    ``ideal`` turns off every imperfection of bus, encoders, mocap and floor; what the robot is
    made of stays: its body (robot.yaml ``lift_mechanism``: the paper's body for
    ``pitch_at_axle``), whose pitch servos follow the driver's profile and hold with the
    position loop's stiffness (robot.yaml ``pitch_servo_stiffness_nm_per_rad``) up to the stall
    torque.
    """

    velocity_unit_rad_s: float = _field(0.0, 'yaw Goal Velocity quantum, 0 = continuous [rad/s]', 0.0, 1.0)
    velocity_rounding: str = _field('nearest', 'rounding of the goal velocity', choices=ROUNDING)
    velocity_rewrite_hz: float = _field(
        0.0,
        'the driver re-sends the held rate, rounded with the carry, this often; 0 = per command [1/s]',
        0.0,
        1000.0,
    )
    position_unit_rad: float = _field(0.0, 'encoder position quantum, 0 = exact [rad]', 0.0, 0.1)
    velocity_time_constant_s: float = _field(
        0.0, 'first-order lag of the yaw velocity loop, 0 = dead-beat [s]', 0.0, 1.0
    )
    torque_speed_limit: bool = _field(False, 'torque falls linearly from stall to zero at no-load speed')
    command_latency_s: float = _field(0.0, 'command to servo goal, sim time [s]', 0.0, 0.5)
    joint_state_rate_hz: float = _field(
        0.0, 'joint_states rate, 0 = the node parameter joint_state_rate_hz [1/s]', 0.0, 1000.0
    )
    joint_state_latency_s: float = _field(0.0, 'age of a joint state when published [s]', 0.0, 0.5)
    body: str = _field(
        '',
        "'paper': pitch joints at the wheel axles (Sec. II); 'carrier_arm': an arm lifts each axle; "
        "'' = the robot's (robot.yaml lift_mechanism)",
        choices=('', *BODIES),
    )
    pitch_profile_time_scale: float = _field(
        1.0,
        'a pitch move takes s times its robot.yaml profile time (velocity / s, acceleration / s^2) [-]',
        0.1,
        10.0,
    )
    mocap_rate_hz: float = _field(0.0, 'mocap rate, 0 = the node parameter [1/s]', 0.0, 1000.0)
    mocap_position_noise_m: float = _field(0.0, 'mocap position noise std [m]', 0.0, 1.0)
    mocap_yaw_noise_rad: float = _field(0.0, 'mocap yaw noise std [rad]', 0.0, 1.0)
    mocap_latency_s: float = _field(0.0, 'mocap latency, least [s]', 0.0, 1.0)
    mocap_latency_jitter_s: float = _field(0.0, 'mocap latency, uniform extra [s]', 0.0, 1.0)
    mocap_dropout_probability: float = _field(0.0, 'probability that a mocap frame is lost [-]', 0.0, 1.0)
    wheel_friction: float = _field(0.0, 'wheel-floor friction, 0 = the node parameter [-]', 0.0, 10.0)
    wheel_rolling_resistance: float = _field(0.0, 'rolling resistance coefficient c_rr [-]', 0.0, 0.5)

    def check(self) -> None:
        """Cross-field checks (none needed beyond the ranges)."""

    def with_overrides(self, overrides: dict) -> RealismSettings:
        """Return a copy with ``overrides`` (field -> value) applied and validated."""
        data = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        data.update(overrides)
        return from_mapping(RealismSettings, data, 'realism overrides')

    def summary(self) -> str:
        """One line naming the fields that differ from ``ideal``."""
        ideal = RealismSettings()
        changed = [
            f'{f.name}={getattr(self, f.name)}'
            for f in dataclasses.fields(self)
            if getattr(self, f.name) != getattr(ideal, f.name)
        ]
        return ', '.join(changed) or 'ideal (bus, encoders, mocap and floor exact)'


def default_path() -> Path:
    """Return the package's ``config/realism.yaml``."""
    return config_dir() / 'realism.yaml'


def read_realism_file(path: str | Path | None = None) -> dict:
    """Return the ``profiles`` and ``factors`` mappings of a realism file."""
    path = Path(path) if path else default_path()
    data = _read_yaml(path)
    profiles = data.get('profiles')
    if not isinstance(profiles, dict) or 'ideal' not in profiles:
        raise ParameterError(f'{path}: needs a "profiles" mapping with at least "ideal"')
    factors = data.get('factors') or {}
    return {'profiles': profiles, 'factors': factors, 'path': str(path)}


def parse_overrides(text: str) -> dict:
    """Parse ``"name=value,name=value"`` into a mapping (numbers, true/false, strings)."""
    out = {}
    for item in filter(None, (part.strip() for part in text.split(','))):
        name, sep, value = item.partition('=')
        if not sep or not name.strip():
            raise ParameterError(f'realism override {item!r}: expected name=value')
        value = value.strip()
        if value.lower() in ('true', 'false'):
            out[name.strip()] = value.lower() == 'true'
            continue
        try:
            out[name.strip()] = float(value)
        except ValueError:
            out[name.strip()] = value
    return out


def format_overrides(overrides: dict) -> str:
    """Format overrides as ``"name=value,..."``, the inverse of :func:`parse_overrides`."""
    return ','.join(
        f'{k}={str(v).lower() if isinstance(v, bool) else v!r}'.replace("'", '') for k, v in overrides.items()
    )


def load_realism(
    name: str = 'ideal', path: str | Path | None = None, overrides: str | dict = ''
) -> RealismSettings:
    """Load profile ``name`` of a realism file, with optional overrides.

    Raises
    ------
    ParameterError
        Unknown profile or field, a value of the wrong type or out of range.
    """
    data = read_realism_file(path)
    if name not in data['profiles']:
        raise ParameterError(
            f'{data["path"]}: no realism profile {name!r} (have {", ".join(data["profiles"])})'
        )
    where = f'{data["path"]}: {name}'
    settings = from_mapping(RealismSettings, _named_quanta(data['profiles'][name] or {}, where), where)
    extra = parse_overrides(overrides) if isinstance(overrides, str) else dict(overrides)
    return settings.with_overrides(extra) if extra else settings


def _named_quanta(profile: dict, where: str) -> dict:
    """Replace the quanta given by name (:data:`NAMED_QUANTA`) with their values."""
    out = dict(profile)
    for field, names in NAMED_QUANTA.items():
        value = out.get(field)
        if isinstance(value, str):
            if value not in names:
                raise ParameterError(
                    f'{where}: {field}: {value!r} is neither a number nor one of {", ".join(names)}'
                )
            out[field] = names[value]
    return out


def scaled_overrides(settings: RealismSettings, factor_fields: dict) -> dict:
    """Return overrides that multiply each field of ``factor_fields`` (name -> factor) in ``settings``."""
    out = {}
    for name, factor in factor_fields.items():
        value = getattr(settings, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(factor):
            raise ParameterError(f'factor on {name}: not a numeric field')
        out[name] = float(value) * float(factor)
    return out
