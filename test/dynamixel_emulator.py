"""A chain of MX-106 (Protocol 2.0) servos emulated behind a pseudo-terminal, for tests.

The unmodified ``dynamixel_sdk`` talks to it through pyserial: pass :attr:`DynamixelEmulator.port`
(the pty slave path) as the port name.  A thread reads instruction packets from the pty master and
answers with status packets, byte for byte as Protocol 2.0 prescribes: header, byte stuffing,
CRC-16 (polynomial 0x8005), error field with the alert bit.

Emulated: PING, READ, WRITE, SYNC_READ, SYNC_WRITE, REBOOT; the control-table rows of
:mod:`snake_shape_ros.dynamixel.control_table` with their access rules (EEPROM writable only with
torque off, read-only rows, goal ranges); velocity mode integrates Goal Velocity into Present
Position over real time, position mode moves toward Goal Position on the velocity-based
trapezoidal profile (Profile Velocity, else the Velocity Limit; Profile Acceleration); torque
enable gates motion; the Bus Watchdog expires and stops the servo; Return Delay Time delays replies;
the baud rate must match the one the port was opened with (else the servos stay silent).

Faults, each switchable on and off per servo: silent (unplugged), corrupt CRC in its replies,
a hardware error (Hardware Error Status bits, shutdown, alert bit), slow replies.
"""

from __future__ import annotations

import fcntl
import math
import os
import select
import struct
import termios
import threading
import time
import tty

from snake_shape_ros.dynamixel import control_table as ct

INST_PING = 0x01
INST_READ = 0x02
INST_WRITE = 0x03
INST_REBOOT = 0x08
INST_STATUS = 0x55
INST_SYNC_READ = 0x82
INST_SYNC_WRITE = 0x83
BROADCAST_ID = 0xFE

ERR_RESULT_FAIL = 1
ERR_INSTRUCTION = 2
ERR_CRC = 3
ERR_DATA_RANGE = 4
ERR_DATA_LENGTH = 5
ERR_DATA_LIMIT = 6
ERR_ACCESS = 7

TABLE_SIZE = 148  # up to Present Temperature (146)
READ_ONLY = {
    ct.MODEL_NUMBER.address,
    ct.HARDWARE_ERROR_STATUS.address,
    ct.PRESENT_VELOCITY.address,
    ct.PRESENT_POSITION.address,
}
FIRMWARE_VERSION = 45
REBOOT_TIME_S = 0.05
COUNTS_PER_S_PER_VELOCITY_COUNT = ct.VELOCITY_UNIT_RPM / 60.0 * ct.COUNTS_PER_TURN
ACCELERATION_COUNTS_PER_S2 = ct.ACCELERATION_UNIT_RPM2 / 3600.0 * ct.COUNTS_PER_TURN


def crc16(data: bytes | bytearray, crc: int = 0) -> int:
    """Dynamixel Protocol 2.0 CRC-16 (polynomial 0x8005, no reflection, initial value 0)."""
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc


def stuff(body: bytes | bytearray) -> bytearray:
    """Byte stuffing: after every FF FF FD in the instruction/parameters insert an extra FD."""
    out = bytearray()
    for byte in body:
        out.append(byte)
        if byte == 0xFD and len(out) >= 3 and out[-3] == 0xFF and out[-2] == 0xFF:
            out.append(0xFD)
    return out


def unstuff(body: bytes | bytearray) -> bytearray:
    """Undo :func:`stuff`: drop the FD that follows FF FF FD."""
    out = bytearray()
    i = 0
    while i < len(body):
        out.append(body[i])
        if (
            body[i] == 0xFD
            and len(out) >= 3
            and out[-3] == 0xFF
            and out[-2] == 0xFF
            and i + 1 < len(body)
            and body[i + 1] == 0xFD
        ):
            i += 1
        i += 1
    return out


def build_packet(servo_id: int, instruction: int, params: bytes | bytearray) -> bytearray:
    """A complete Protocol 2.0 packet with stuffing and CRC."""
    body = stuff(bytes([instruction]) + bytes(params))
    length = len(body) + 2
    packet = bytearray([0xFF, 0xFF, 0xFD, 0x00, servo_id, length & 0xFF, length >> 8]) + body
    crc = crc16(packet)
    return packet + bytes([crc & 0xFF, crc >> 8])


class EmulatedServo:
    """One MX-106 2.0: its control table and the motion it integrates."""

    def __init__(
        self,
        servo_id: int,
        model_number: int = ct.MODEL_NUMBER_MX106_P2,
        position_counts: float = ct.CENTER_COUNTS,
    ):
        self.servo_id = servo_id
        self.table = bytearray(TABLE_SIZE)
        self._set(ct.MODEL_NUMBER, model_number)
        self.table[6] = FIRMWARE_VERSION
        self.table[7] = servo_id
        self.table[8] = 3  # baud rate 1 Mbps
        self._set(ct.RETURN_DELAY_TIME, 250)
        self._set(ct.OPERATING_MODE, ct.MODE_POSITION)
        self._set(ct.VELOCITY_LIMIT, 360)
        self._set(ct.MAX_POSITION_LIMIT, ct.POSITION_MAX_COUNTS)
        self._set(ct.MIN_POSITION_LIMIT, ct.POSITION_MIN_COUNTS)
        self._set(ct.SHUTDOWN, 52)
        self.position = float(position_counts)
        self.velocity = 0.0  # counts of 0.229 rpm
        self.last_heard_s = time.monotonic()
        self._t = self.last_heard_s
        self._reset_ram()
        # faults
        self.silent = False
        self.corrupt_crc = False
        self.reply_delay_s = 0.0
        self.unresponsive_until_s = 0.0
        self.hardware_error_persists = False

    # ------------------------------------------------------------------ table access
    def _get(self, reg: ct.Register) -> int:
        raw = int.from_bytes(self.table[reg.address : reg.address + reg.size], 'little')
        return ct.to_signed(raw, reg.size) if reg.signed else raw

    def _set(self, reg: ct.Register, value: int) -> None:
        raw = ct.to_unsigned(value, reg.size)
        self.table[reg.address : reg.address + reg.size] = raw.to_bytes(reg.size, 'little')

    def get(self, reg: ct.Register) -> int:
        """Register value (signed where the row is), after advancing the motion to now."""
        self.advance(time.monotonic())
        return self._get(reg)

    def _reset_ram(self) -> None:
        for address in range(ct.TORQUE_ENABLE.address, TABLE_SIZE):
            self.table[address] = 0
        self.table[68] = 2  # status return level: reply to everything
        self.position = float(int(round(self.position)) % ct.COUNTS_PER_TURN)
        self.velocity = 0.0
        self._set(ct.GOAL_POSITION, int(round(self.position)))
        self._publish_present()

    def _publish_present(self) -> None:
        self._set(ct.PRESENT_POSITION, int(round(self.position)))
        self._set(ct.PRESENT_VELOCITY, int(round(self.velocity)))

    # ------------------------------------------------------------------ motion
    def advance(self, now_s: float) -> None:
        """Integrate the motion up to ``now_s``, expiring the Bus Watchdog on the way."""
        if now_s <= self._t:
            return
        watchdog = self._get(ct.BUS_WATCHDOG)
        if watchdog > 0 and self._get(ct.TORQUE_ENABLE):
            expiry = self.last_heard_s + watchdog * ct.BUS_WATCHDOG_UNIT_S
            if expiry < now_s:
                if expiry > self._t:
                    self._integrate(expiry - self._t)
                    self._t = expiry
                self._expire_watchdog()
        self._integrate(now_s - self._t)
        self._t = now_s
        self._publish_present()

    def _integrate(self, dt: float) -> None:
        if not self._get(ct.TORQUE_ENABLE) or dt <= 0.0:
            self.velocity = 0.0
            return
        mode = self._get(ct.OPERATING_MODE)
        if mode == ct.MODE_VELOCITY:
            self.velocity = float(self._get(ct.GOAL_VELOCITY))
            self.position += self.velocity * COUNTS_PER_S_PER_VELOCITY_COUNT * dt
        elif mode == ct.MODE_POSITION:
            self._move_on_profile(dt)
        else:
            self.velocity = 0.0

    def _move_on_profile(self, dt: float) -> None:
        """Position mode: accelerate at Profile Acceleration to the top speed, brake to the goal."""
        top = self._get(ct.PROFILE_VELOCITY) or self._get(ct.VELOCITY_LIMIT)
        top = min(top, self._get(ct.VELOCITY_LIMIT)) * COUNTS_PER_S_PER_VELOCITY_COUNT  # counts/s
        accel = self._get(ct.PROFILE_ACCELERATION) * ACCELERATION_COUNTS_PER_S2
        error = self._get(ct.GOAL_POSITION) - self.position
        speed = self.velocity * COUNTS_PER_S_PER_VELOCITY_COUNT  # signed, counts/s
        t = 0.0
        while t < dt and (abs(error) > 1e-9 or speed):
            h = min(1e-3, dt - t)  # fine steps: the caller's dt may be tens of ms
            wanted = math.copysign(min(top, math.sqrt(2.0 * accel * abs(error)) if accel else top), error)
            if accel:
                speed += max(-accel * h, min(accel * h, wanted - speed))
            else:
                speed = wanted
            step = speed * h
            if abs(step) >= abs(error) or (step and error and (step > 0) != (error > 0)):
                step, speed = error, 0.0
            self.position += step
            error -= step
            t += h
        self.velocity = speed / COUNTS_PER_S_PER_VELOCITY_COUNT

    def _expire_watchdog(self) -> None:
        self._set(ct.BUS_WATCHDOG, ct.BUS_WATCHDOG_EXPIRED)
        self._set(ct.GOAL_VELOCITY, 0)
        self._set(ct.GOAL_POSITION, int(round(self.position)))

    def heard(self, now_s: float) -> None:
        """An instruction packet for this servo arrived: feed its Bus Watchdog."""
        self.advance(now_s)
        self.last_heard_s = now_s

    # ------------------------------------------------------------------ faults
    def set_hardware_error(self, bits: int) -> None:
        """Raise Hardware Error Status ``bits``; a bit enabled in Shutdown turns torque off."""
        self.advance(time.monotonic())
        self._set(ct.HARDWARE_ERROR_STATUS, bits)
        if bits & self._get(ct.SHUTDOWN):
            self._set(ct.TORQUE_ENABLE, 0)
            self.velocity = 0.0

    def reboot(self, now_s: float) -> None:
        """REBOOT: RAM back to its initial values, hardware error cleared unless it persists."""
        self.advance(now_s)
        bits = self._get(ct.HARDWARE_ERROR_STATUS) if self.hardware_error_persists else 0
        self._reset_ram()
        self._set(ct.HARDWARE_ERROR_STATUS, bits)
        self.unresponsive_until_s = now_s + REBOOT_TIME_S
        self.last_heard_s = now_s
        self._t = now_s

    # ------------------------------------------------------------------ instructions
    def status_error(self, number: int = 0) -> int:
        """Error field of a status packet: error number plus the alert bit on a hardware error."""
        alert = ct.ALERT_BIT if self._get(ct.HARDWARE_ERROR_STATUS) else 0
        return number | alert

    def read(self, address: int, length: int) -> tuple[int, bytes]:
        """READ: (error number, data)."""
        self.advance(time.monotonic())
        if length < 1 or address + length > TABLE_SIZE:
            return ERR_ACCESS, b''
        return 0, bytes(self.table[address : address + length])

    def write(self, address: int, data: bytes) -> int:
        """WRITE: apply ``data`` at ``address`` with the access and range rules; error number."""
        now = time.monotonic()
        self.advance(now)
        end = address + len(data)
        if not data or end > TABLE_SIZE:
            return ERR_ACCESS
        touched = [reg for reg in ct.REGISTERS if reg.address < end and address < reg.address + reg.size]
        if any(reg.address in READ_ONLY for reg in touched):
            return ERR_ACCESS
        if address < ct.TORQUE_ENABLE.address and self._get(ct.TORQUE_ENABLE):
            return ERR_ACCESS  # EEPROM is locked while torque is on
        expired = self._get(ct.BUS_WATCHDOG) == ct.BUS_WATCHDOG_EXPIRED
        goals = (ct.GOAL_VELOCITY, ct.GOAL_POSITION)
        if expired and any(reg in goals for reg in touched):
            return ERR_DATA_RANGE
        candidate = bytearray(self.table)
        candidate[address:end] = data
        old, self.table = self.table, candidate
        error = self._check_ranges(touched)
        if error:
            self.table = old
            return error
        if ct.TORQUE_ENABLE in touched:
            if self._get(ct.TORQUE_ENABLE) and self._get(ct.HARDWARE_ERROR_STATUS) & self._get(ct.SHUTDOWN):
                self._set(ct.TORQUE_ENABLE, 0)  # only REBOOT re-enables after a shutdown
            if not old[ct.TORQUE_ENABLE.address] and self._get(ct.TORQUE_ENABLE):
                self.last_heard_s = now
        return 0

    def _check_ranges(self, touched) -> int:
        limit = self._get(ct.VELOCITY_LIMIT)
        for reg in touched:
            value = self._get(reg)
            if reg is ct.GOAL_VELOCITY and abs(value) > limit:
                return ERR_DATA_LIMIT
            if (
                reg is ct.GOAL_POSITION
                and self._get(ct.OPERATING_MODE) == ct.MODE_POSITION
                and not (self._get(ct.MIN_POSITION_LIMIT) <= value <= self._get(ct.MAX_POSITION_LIMIT))
            ):
                return ERR_DATA_LIMIT
            if reg is ct.PROFILE_VELOCITY and not 0 <= value <= limit:
                return ERR_DATA_LIMIT
            if reg is ct.PROFILE_ACCELERATION and not 0 <= value <= ct.PROFILE_ACCELERATION_MAX_COUNTS:
                return ERR_DATA_LIMIT
            if reg is ct.VELOCITY_LIMIT and not 0 <= value <= ct.VELOCITY_LIMIT_MAX_COUNTS:
                return ERR_DATA_RANGE
            if reg in (ct.MAX_POSITION_LIMIT, ct.MIN_POSITION_LIMIT) and not (
                ct.POSITION_MIN_COUNTS <= value <= ct.POSITION_MAX_COUNTS
            ):
                return ERR_DATA_RANGE
            if reg is ct.OPERATING_MODE and value not in (0, 1, 3, 4, 5, 16):
                return ERR_DATA_RANGE
            if reg is ct.TORQUE_ENABLE and value not in (0, 1):
                return ERR_DATA_RANGE
            if reg is ct.BUS_WATCHDOG and not 0 <= value <= ct.BUS_WATCHDOG_MAX_COUNTS:
                return ERR_DATA_RANGE
        return 0


class DynamixelEmulator:
    """Servos with the given IDs on one emulated bus behind a pty; a context manager.

    Parameters
    ----------
    ids : iterable of int
        Servo IDs on the bus.
    baud_rate : int
        The servos' baud rate [bit/s]; a port opened at another rate hears nothing.
    model_number : int
        Model Number every servo reports (321 = MX-106 2.0).
    """

    def __init__(self, ids, baud_rate: int = 1_000_000, model_number: int = ct.MODEL_NUMBER_MX106_P2):
        self.servos = {int(i): EmulatedServo(int(i), model_number) for i in ids}
        self.baud_rate = int(baud_rate)
        self.lock = threading.RLock()
        self.packets: dict[int, int] = {}  # instruction -> count, for tests
        self.corrupt_packets = 0
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.port = os.ttyname(self._slave)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='dynamixel-emulator', daemon=True)
        self._buffer = bytearray()
        self._busy = False

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> DynamixelEmulator:
        """Start answering packets."""
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the thread and close the pty."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        for fd in (self._master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()

    # ------------------------------------------------------------------ test helpers
    def drain(self, timeout_s: float = 1.0, quiet_s: float = 0.003) -> None:
        """Wait until the bytes sent to the bus so far have been handled (sync writes have no reply).

        The kernel hands pty bytes to the master side asynchronously, so "nothing pending" must
        hold for ``quiet_s`` [s] in a row.
        """
        deadline = time.monotonic() + timeout_s
        quiet_since = None
        while time.monotonic() < deadline:
            pending = struct.unpack('i', fcntl.ioctl(self._master, termios.FIONREAD, b'\0\0\0\0'))[0]
            if pending or self._busy:
                quiet_since = None
            elif quiet_since is None:
                quiet_since = time.monotonic()
            elif time.monotonic() - quiet_since >= quiet_s:
                return
            time.sleep(0.001)

    def place(self, servo_id: int, counts: float) -> None:
        """Put servo ``servo_id`` at ``counts`` (Present Position), its Goal Position with it."""
        self.drain()
        with self.lock:
            servo = self.servos[servo_id]
            servo.advance(time.monotonic())
            servo.position = float(counts)
            servo._set(ct.GOAL_POSITION, int(round(counts)))
            servo._publish_present()

    def get(self, servo_id: int, reg: ct.Register) -> int:
        """Value of ``reg`` in servo ``servo_id`` now, after the bus traffic so far was handled."""
        self.drain()
        with self.lock:
            return self.servos[servo_id].get(reg)

    def set_silent(self, servo_id: int, on: bool = True) -> None:
        """Unplug (True) or replug (False) one servo."""
        with self.lock:
            self.servos[servo_id].silent = on

    def set_corrupt_crc(self, servo_id: int, on: bool = True) -> None:
        """Make one servo's status packets carry a wrong CRC."""
        with self.lock:
            self.servos[servo_id].corrupt_crc = on

    def set_reply_delay(self, servo_id: int, seconds: float) -> None:
        """Delay one servo's replies by ``seconds`` [s] on top of its Return Delay Time."""
        with self.lock:
            self.servos[servo_id].reply_delay_s = float(seconds)

    def set_hardware_error(self, servo_id: int, bits: int, persists: bool = False) -> None:
        """Raise (bits != 0) a hardware error; ``persists`` keeps it through a reboot."""
        with self.lock:
            servo = self.servos[servo_id]
            servo.hardware_error_persists = persists
            servo.set_hardware_error(bits)

    def count(self, instruction: int) -> int:
        """How many packets with ``instruction`` the bus carried."""
        with self.lock:
            return self.packets.get(instruction, 0)

    # ------------------------------------------------------------------ the bus
    def _baud_matches(self) -> bool:
        try:
            speed = termios.tcgetattr(self._master)[5]  # the slave's settings, seen through the master
        except termios.error:
            return True
        return speed == getattr(termios, f'B{self.baud_rate}', speed)

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self._master], [], [], 0.05)
                if not ready:
                    continue
                self._busy = True
                chunk = os.read(self._master, 4096)
            except OSError:
                return
            try:
                if self._baud_matches():  # else framing garbage at the servos' end: nobody answers
                    self._buffer += chunk
                    self._parse()
            finally:
                self._busy = False

    def _parse(self) -> None:
        buf = self._buffer
        while True:
            start = buf.find(b'\xff\xff\xfd\x00')
            if start < 0:
                del buf[: max(0, len(buf) - 3)]
                return
            del buf[:start]
            if len(buf) < 7:
                return
            length = buf[5] | (buf[6] << 8)
            total = 7 + length
            if length < 3 or length > 1024:
                del buf[:1]
                continue
            if len(buf) < total:
                return
            packet = bytes(buf[:total])
            del buf[:total]
            self._handle(packet)

    def _handle(self, packet: bytes) -> None:
        now = time.monotonic()
        servo_id = packet[4]
        crc_ok = crc16(packet[:-2]) == (packet[-2] | (packet[-1] << 8))
        body = unstuff(packet[7:-2])
        instruction, params = body[0], bytes(body[1:])
        replies: list[tuple[EmulatedServo, bytearray]] = []
        with self.lock:
            self.packets[instruction] = self.packets.get(instruction, 0) + 1
            if not crc_ok:
                self.corrupt_packets += 1
                servo = self._listening(servo_id, now)
                if servo is not None:
                    replies.append((servo, self._status(servo, ERR_CRC)))
            elif instruction == INST_SYNC_WRITE:
                self._sync_write(params, now)
            elif instruction == INST_SYNC_READ:
                replies = self._sync_read(params, now)
            elif servo_id == BROADCAST_ID:
                for servo in self._all_listening(now):
                    servo.heard(now)
                    reply = self._unicast(servo, instruction, params, now)
                    if instruction == INST_PING:
                        replies.append((servo, reply))
            else:
                servo = self._listening(servo_id, now)
                if servo is not None:
                    servo.heard(now)
                    replies.append((servo, self._unicast(servo, instruction, params, now)))
        for servo, reply in replies:
            self._send(servo, reply)

    def _listening(self, servo_id: int, now: float) -> EmulatedServo | None:
        servo = self.servos.get(servo_id)
        if servo is None or servo.silent or now < servo.unresponsive_until_s:
            return None
        return servo

    def _all_listening(self, now: float):
        return [s for s in self.servos.values() if self._listening(s.servo_id, now) is not None]

    def _unicast(self, servo: EmulatedServo, instruction: int, params: bytes, now: float) -> bytearray:
        if instruction == INST_PING:
            model = servo._get(ct.MODEL_NUMBER)
            return self._status(servo, 0, bytes([model & 0xFF, model >> 8, FIRMWARE_VERSION]))
        if instruction == INST_READ:
            if len(params) != 4:
                return self._status(servo, ERR_DATA_LENGTH)
            address = params[0] | (params[1] << 8)
            length = params[2] | (params[3] << 8)
            error, data = servo.read(address, length)
            return self._status(servo, error, data)
        if instruction == INST_WRITE:
            if len(params) < 3:
                return self._status(servo, ERR_DATA_LENGTH)
            error = servo.write(params[0] | (params[1] << 8), params[2:])
            return self._status(servo, error)
        if instruction == INST_REBOOT:
            status = self._status(servo, 0)
            servo.reboot(now)
            return status
        return self._status(servo, ERR_INSTRUCTION)

    def _sync_write(self, params: bytes, now: float) -> None:
        address = params[0] | (params[1] << 8)
        length = params[2] | (params[3] << 8)
        chunk = 1 + length
        for i in range(4, len(params) - chunk + 1, chunk):
            servo = self._listening(params[i], now)
            if servo is not None:
                servo.heard(now)
                servo.write(address, params[i + 1 : i + chunk])

    def _sync_read(self, params: bytes, now: float):
        address = params[0] | (params[1] << 8)
        length = params[2] | (params[3] << 8)
        replies = []
        for servo_id in params[4:]:
            servo = self._listening(servo_id, now)
            if servo is None:
                continue
            servo.heard(now)
            error, data = servo.read(address, length)
            replies.append((servo, self._status(servo, error, data)))
        return replies

    def _status(self, servo: EmulatedServo, number: int, data: bytes = b'') -> bytearray:
        packet = build_packet(servo.servo_id, INST_STATUS, bytes([servo.status_error(number)]) + data)
        if servo.corrupt_crc:
            packet[-1] ^= 0xA5
        return packet

    def _send(self, servo: EmulatedServo, packet: bytearray) -> None:
        delay = servo.reply_delay_s + servo._get(ct.RETURN_DELAY_TIME) * ct.RETURN_DELAY_UNIT_S
        if delay > 0.0:
            time.sleep(delay)
        try:
            os.write(self._master, packet)
        except OSError:
            pass
