"""One driver process through repeated faults, reboots and command timeouts (issue 10).

The driver runs as its own process against the emulated servo chain.  Each cycle: a fault (a
hardware error or a lost servo), a ``~/reboot_faulted`` that fails while the fault persists and
one that succeeds once it is gone, commands resuming; then a command timeout and commands
resuming.  The process must never exit (a logging call site that changed its severity once
killed it on the second reboot call, and the shutdown handler then turned every servo limp),
and every answer and diagnostic must say what is true.
"""

import signal
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.executors import SingleThreadedExecutor
from std_srvs.srv import Trigger
from test_dynamixel_driver_node import Probe, driver_command, goals

from snake_shape_ros.dynamixel import control_table as ct
from snake_shape_ros.params import load_robot

ROBOT = load_robot()
YAW_IDS = list(range(1, 9))
PITCH_IDS = list(range(11, 19))
IDS = YAW_IDS + PITCH_IDS
CYCLES = 6
OVERHEATING = 0b100


def _values(status) -> dict:
    return {v.key: v.value for v in status.values}


class Session:
    """The probe on a spinning executor of its own, and the checks of one cycle."""

    def __init__(self, proc, emulator):
        self.proc, self.emu = proc, emulator
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.probe = Probe(self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.probe)
        self.answers = []

    def spin_until(self, predicate, timeout=5.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            assert self.proc.poll() is None, 'the driver process exited'
            self.executor.spin_once(timeout_sec=0.01)
            if predicate():
                return True
        return predicate()

    def bus(self, state, words=''):
        """Wait for the bus diagnostic to report ``state`` (and ``words`` in its message)."""

        def right():
            status = self.probe.status('bus')
            return status is not None and _values(status)['state'] == state and words in status.message

        assert self.spin_until(right), (state, words, self.probe.status('bus'))
        status = self.probe.status('bus')
        assert status.level == (DiagnosticStatus.OK if state == 'ok' else DiagnosticStatus.ERROR)
        return status

    def servo(self, label, level, message):
        def right():
            status = self.probe.status(label)
            return status is not None and status.level == level and status.message == message

        assert self.spin_until(right), (label, self.probe.status(label))

    def reboot(self, success, words):
        assert self.spin_until(lambda: self.probe.reboot.service_is_ready(), 10.0), 'no ~/reboot_faulted'
        future = self.probe.reboot.call_async(Trigger.Request())
        assert self.spin_until(future.done, 10.0), 'reboot_faulted did not answer'
        answer = future.result()
        self.answers.append(answer.success)
        assert answer.success is success and words in answer.message, answer
        return answer

    def command_lands(self):
        """Command 20 units (0.48 rad/s) toward straight (the limit guard would stop a joint near pi/2).

        A whole number of velocity units: the driver carries the rounding remainder from one
        write to the next, so another rate would alternate between two counts.
        """
        phi = np.array(self.probe.joint_states[-1].position[:8])
        counts = [-20 if p > 0.0 else 20 for p in phi]
        rates = [c * ct.VELOCITY_UNIT_RAD_S for c in counts]

        sent = [0.0]

        def landed():
            if time.monotonic() - sent[0] >= 0.05:  # a commander's rate, not a flood
                self.probe.yaw(rates)
                sent[0] = time.monotonic()
            return goals(self.emu, YAW_IDS, ct.GOAL_VELOCITY) == counts

        assert self.spin_until(landed), (counts, goals(self.emu, YAW_IDS, ct.GOAL_VELOCITY), phi)

    def fault_cycle(self, k):
        self.command_lands()
        if k % 2 == 0:  # a hardware error that survives the first reboot
            sid = PITCH_IDS[k % 8]
            label = f'pitch_joint_{sid - 10} (ID {sid})'
            self.emu.set_hardware_error(sid, OVERHEATING, persists=True)
            self.bus('hardware fault', f'faulted: {label}')
            self.servo(label, DiagnosticStatus.ERROR, 'hardware error: overheating error')
            self.refused()
            self.reboot(False, f'{label}: still overheating error')
            self.bus('hardware fault', f'faulted: {label}')
            self.emu.set_hardware_error(sid, OVERHEATING, persists=False)
        else:  # a servo that stops answering, and is still unplugged at the first reboot
            sid = YAW_IDS[k % 8]
            label = f'yaw_joint_{sid} (ID {sid})'
            self.emu.set_silent(sid)
            self.bus('communication error', f'no reply from {label}')
            self.servo(label, DiagnosticStatus.ERROR, 'communication lost')
            self.refused(silent=sid)
            self.reboot(False, f'{label}: no answer after reboot')
            self.bus('communication error', f'no reply from {label}')
            self.emu.set_silent(sid, False)
        self.reboot(True, f'{label}: rebooted and configured')
        self.bus('ok')
        self.servo(label, DiagnosticStatus.OK, 'ok')
        assert self.emu.get(sid, ct.TORQUE_ENABLE) == 1
        self.reboot(True, 'no faulted servo')  # a second call with nothing to do
        self.command_lands()

    def refused(self, silent=None):
        """A command in a fault moves nothing: every servo that still answers holds zero.

        ``silent`` is the unplugged servo: no write reaches it, so its register keeps its old
        goal (on the robot its own Bus Watchdog stops it).
        """
        self.probe.yaw([0.0] * 7 + [0.5])
        self.spin_until(lambda: False, 0.1)
        answering = [sid for sid in YAW_IDS if sid != silent]
        held = goals(self.emu, answering, ct.GOAL_VELOCITY)
        assert held == [0] * len(answering), 'commands refused in a fault'
        assert self.probe.status('bus').level == DiagnosticStatus.ERROR

    def timeout_cycle(self):
        self.command_lands()
        stopped = time.monotonic()  # the commander goes quiet
        assert self.spin_until(lambda: goals(self.emu, YAW_IDS, ct.GOAL_VELOCITY) == [0] * 8, 3.0)
        assert time.monotonic() - stopped >= 0.45, 'the command timeout is 0.5 s'
        assert self.spin_until(lambda: _values(self.probe.status('bus'))['yaw_command_timed_out'] == 'True')
        self.command_lands()
        assert self.spin_until(lambda: _values(self.probe.status('bus'))['yaw_command_timed_out'] == 'False')

    def close(self):
        self.executor.shutdown()
        self.probe.destroy_node()
        rclpy.try_shutdown(context=self.context)


def test_driver_process_survives_faults_reboots_and_timeouts(ros_domain, emulator, processes, tmp_path):
    cmd = driver_command(
        emulator.port,
        'diagnostics_period_s:=0.1',
        'bus_watchdog_s:=1.0',  # a loaded CI machine must not expire it
        'usb_latency_ms:=50.0',
    )
    log = tmp_path / 'driver.log'
    proc = processes.start(cmd, log_path=log)
    session = Session(proc, emulator)
    try:
        assert session.spin_until(lambda: len(session.probe.joint_states) >= 10, 20.0), 'no joint_states'
        session.bus('ok')
        for k in range(CYCLES):
            session.fault_cycle(k)
            session.timeout_cycle()
        assert proc.poll() is None, 'the driver process exited'
        assert goals(emulator, IDS, ct.TORQUE_ENABLE) == [1] * 16, 'no servo went limp'
    except AssertionError as exc:
        raise AssertionError(f'{exc}\n--- driver log ---\n{log.read_text(encoding="utf-8")[-3000:]}') from exc
    finally:
        session.close()
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=15)
    output = log.read_text(encoding='utf-8')
    print(
        f'\ndriver long session: {CYCLES} fault cycles and {CYCLES} command timeouts on one process, '
        f'reboot_faulted: {session.answers.count(True)} successes, {session.answers.count(False)} failures'
    )
    assert proc.returncode == 0, output
    assert 'Traceback' not in output and 'severity cannot be changed' not in output, output
    assert session.answers.count(False) == CYCLES and session.answers.count(True) == 2 * CYCLES
