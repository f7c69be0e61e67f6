"""MX-106 (firmware 2.0, Protocol 2.0) control table rows used by the driver, and their units.

Checked on 2026-12-14 against the ROBOTIS e-manual source for the MX-106(2.0)
(``ROBOTIS-GIT/emanual``, ``docs/en/dxl/mx/mx-106-2.md`` and its ``_includes``):

- EEPROM area (writable only with Torque Enable = 0): Model Number 0 (2 bytes, read-only,
  value 321), Return Delay Time 9 (1 byte, 2 us per count, initial 250 = 500 us),
  Operating Mode 11 (1 byte: 0 current, 1 velocity, 3 position (initial), 4 extended
  position, 5 current-based position, 16 PWM), Velocity Limit 44 (4 bytes, 0.229 rpm per
  count, initial 360), Max Position Limit 48 and Min Position Limit 52 (4 bytes each,
  0..4095, initial 4095 and 0), Shutdown 63 (1 byte, initial 52 = overheating, electrical
  shock and overload).
- RAM area: Torque Enable 64 (1 byte), Hardware Error Status 70 (1 byte, read-only),
  Bus Watchdog 98 (1 byte, 20 ms per count, 1..127 arms it, 0 disarms and clears the error,
  -1 (0xFF) = expired; while expired the goal registers are read-only and writes get a Range
  error), Goal Velocity 104 (4 bytes signed, 0.229 rpm, within +-Velocity Limit),
  Profile Acceleration 108 (4 bytes, 214.577 rev/min^2 per count, 0..32767, 0 = infinite),
  Profile Velocity 112 (4 bytes, 0.229 rpm per count, 0..Velocity Limit, 0 = infinite; with
  the velocity-based profile of Drive Mode 0, a position move accelerates at Profile
  Acceleration to Profile Velocity and decelerates to the goal: a trapezoid),
  Goal Position 116 (4 bytes, within Min..Max Position Limit in position mode),
  Present Velocity 128 (4 bytes signed, 0.229 rpm), Present Position 132 (4 bytes signed;
  multi-turn in velocity mode).
- Hardware Error Status / Shutdown bits: 0 input voltage, 2 overheating, 3 motor encoder,
  4 electrical shock, 5 overload (bits 1, 6, 7 unused). A shutdown clears Torque Enable and sets
  the alert bit (0x80) of every status packet's error field; only REBOOT clears it.
- Position: 4096 counts per turn (12-bit absolute encoder, 0.088 deg); we map 2048 to 0 rad.

This module imports neither ROS nor the SDK.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

MODEL_NUMBER_MX106_P2 = 321


@dataclass(frozen=True)
class Register:
    """One control-table row: address, size in bytes and whether the value is signed."""

    name: str
    address: int
    size: int
    signed: bool = False
    eeprom: bool = False


MODEL_NUMBER = Register('model_number', 0, 2, eeprom=True)
RETURN_DELAY_TIME = Register('return_delay_time', 9, 1, eeprom=True)
OPERATING_MODE = Register('operating_mode', 11, 1, eeprom=True)
VELOCITY_LIMIT = Register('velocity_limit', 44, 4, eeprom=True)
MAX_POSITION_LIMIT = Register('max_position_limit', 48, 4, eeprom=True)
MIN_POSITION_LIMIT = Register('min_position_limit', 52, 4, eeprom=True)
SHUTDOWN = Register('shutdown', 63, 1, eeprom=True)
TORQUE_ENABLE = Register('torque_enable', 64, 1)
HARDWARE_ERROR_STATUS = Register('hardware_error_status', 70, 1)
BUS_WATCHDOG = Register('bus_watchdog', 98, 1, signed=True)
GOAL_VELOCITY = Register('goal_velocity', 104, 4, signed=True)
PROFILE_ACCELERATION = Register('profile_acceleration', 108, 4)
PROFILE_VELOCITY = Register('profile_velocity', 112, 4)
GOAL_POSITION = Register('goal_position', 116, 4, signed=True)
PRESENT_VELOCITY = Register('present_velocity', 128, 4, signed=True)
PRESENT_POSITION = Register('present_position', 132, 4, signed=True)

REGISTERS = (
    MODEL_NUMBER,
    RETURN_DELAY_TIME,
    OPERATING_MODE,
    VELOCITY_LIMIT,
    MAX_POSITION_LIMIT,
    MIN_POSITION_LIMIT,
    SHUTDOWN,
    TORQUE_ENABLE,
    HARDWARE_ERROR_STATUS,
    BUS_WATCHDOG,
    GOAL_VELOCITY,
    PROFILE_ACCELERATION,
    PROFILE_VELOCITY,
    GOAL_POSITION,
    PRESENT_VELOCITY,
    PRESENT_POSITION,
)

# Present Velocity and Present Position are adjacent: one sync read of 8 bytes from 128 gets both.
PRESENT_BLOCK_ADDRESS = PRESENT_VELOCITY.address
PRESENT_BLOCK_SIZE = PRESENT_POSITION.address + PRESENT_POSITION.size - PRESENT_VELOCITY.address

# Hardware Error Status (70) .. Bus Watchdog (98): one 29-byte sync read checks both.
STATUS_BLOCK_ADDRESS = HARDWARE_ERROR_STATUS.address
STATUS_BLOCK_SIZE = BUS_WATCHDOG.address + BUS_WATCHDOG.size - HARDWARE_ERROR_STATUS.address

MODE_VELOCITY = 1
MODE_POSITION = 3

VELOCITY_UNIT_RPM = 0.229
VELOCITY_UNIT_RAD_S = VELOCITY_UNIT_RPM * 2.0 * math.pi / 60.0  # 0.02398 rad/s per count
COUNTS_PER_TURN = 4096
POSITION_UNIT_RAD = 2.0 * math.pi / COUNTS_PER_TURN  # 1.534e-3 rad per count
CENTER_COUNTS = 2048  # 0 rad
POSITION_MIN_COUNTS = 0
POSITION_MAX_COUNTS = COUNTS_PER_TURN - 1
VELOCITY_LIMIT_MAX_COUNTS = 1023
ACCELERATION_UNIT_RPM2 = 214.577
ACCELERATION_UNIT_RAD_S2 = ACCELERATION_UNIT_RPM2 * 2.0 * math.pi / 3600.0  # 0.3745 rad/s^2 per count
PROFILE_ACCELERATION_MAX_COUNTS = 32767
BUS_WATCHDOG_UNIT_S = 0.020
BUS_WATCHDOG_MAX_COUNTS = 127
BUS_WATCHDOG_EXPIRED = -1
RETURN_DELAY_UNIT_S = 2e-6

HARDWARE_ERROR_BITS = {
    0: 'input voltage error',
    2: 'overheating error',
    3: 'motor encoder error',
    4: 'electrical shock error',
    5: 'overload error',
}
# Status packet error field (Protocol 2.0): bit 7 is the alert (hardware error) flag,
# bits 0..6 one error number.
ALERT_BIT = 0x80
STATUS_ERRORS = {
    1: 'result fail',
    2: 'instruction error',
    3: 'CRC error',
    4: 'data range error',
    5: 'data length error',
    6: 'data limit error',
    7: 'access error',
}


def decode_hardware_error(bits: int) -> list[str]:
    """Return the names of the bits set in a Hardware Error Status value (empty when 0)."""
    names = [name for bit, name in HARDWARE_ERROR_BITS.items() if bits & (1 << bit)]
    unknown = bits & ~sum(1 << bit for bit in HARDWARE_ERROR_BITS) & 0xFF
    if unknown:
        names.append(f'unknown bits 0x{unknown:02x}')
    return names


def decode_status_error(error: int) -> str:
    """Describe the error field of a status packet ('' when it reports nothing)."""
    parts = []
    if error & ALERT_BIT:
        parts.append('hardware error alert')
    number = error & ~ALERT_BIT
    if number:
        parts.append(STATUS_ERRORS.get(number, f'unknown error {number}'))
    return ', '.join(parts)


def to_unsigned(value: int, size: int) -> int:
    """Two's-complement bit pattern of ``value`` in ``size`` bytes."""
    return int(value) & ((1 << (8 * size)) - 1)


def to_signed(value: int, size: int) -> int:
    """Signed integer from a ``size``-byte two's-complement bit pattern."""
    bits = 8 * size
    value = int(value) & ((1 << bits) - 1)
    return value - (1 << bits) if value >= 1 << (bits - 1) else value
