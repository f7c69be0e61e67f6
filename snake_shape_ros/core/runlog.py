"""Time series of one shape change, and its CSV form.

The kinematic simulator, the benchmark and the demo record a :class:`RunLog`; the plots read it.
CSV columns: ``t,x0,y0,theta0,phi1..phin,u1..un,g1..gn,phase,mode``; one row per sample, ``u``
held over ``[t, t + dt)``, ``g_i`` = 1 while wheel i is grounded; the last row is the final
state (its ``u`` is zero).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field

import numpy as np


@dataclass
class RunLog:
    """Samples of a run; every array has one row per sample.

    Attributes
    ----------
    t : list of float
        Sample times [s].
    w : list of numpy.ndarray (3,)
        Head pose [m, m, rad].
    phi, u : list of numpy.ndarray (n,)
        Joint angles [rad] and the rates held until the next sample [rad/s].
    grounded : list of numpy.ndarray of bool (n,)
        Wheel pairs on the ground during the sample.
    phase, mode : list of int
        SCP joint and mode index.
    target : numpy.ndarray (n,) or None
        Target joint angles [rad].
    w_d : numpy.ndarray (3,) or None
        Desired head pose.
    """

    t: list = field(default_factory=list)
    w: list = field(default_factory=list)
    phi: list = field(default_factory=list)
    u: list = field(default_factory=list)
    grounded: list = field(default_factory=list)
    phase: list = field(default_factory=list)
    mode: list = field(default_factory=list)
    target: np.ndarray | None = None
    w_d: np.ndarray | None = None

    def append(self, t, w, phi, u, grounded, phase, mode) -> None:
        """Add one sample."""
        self.t.append(float(t))
        self.w.append(np.array(w, dtype=float))
        self.phi.append(np.array(phi, dtype=float))
        self.u.append(np.array(u, dtype=float))
        self.grounded.append(np.array(grounded, dtype=bool))
        self.phase.append(int(phase))
        self.mode.append(int(mode))

    def arrays(self) -> dict:
        """Return the samples as stacked arrays: t (T,), w (T, 3), phi/u/grounded (T, n), phase, mode."""
        return {
            't': np.array(self.t),
            'w': np.array(self.w),
            'phi': np.array(self.phi),
            'u': np.array(self.u),
            'grounded': np.array(self.grounded),
            'phase': np.array(self.phase),
            'mode': np.array(self.mode),
        }

    def subset(self, keep) -> RunLog:
        """Return a log of the rows where ``keep`` (T bools) is true, with the same target and w_d."""
        out = RunLog(target=self.target, w_d=self.w_d)
        for k in np.flatnonzero(keep):
            out.append(
                self.t[k], self.w[k], self.phi[k], self.u[k], self.grounded[k], self.phase[k], self.mode[k]
            )
        return out

    def write_csv(self, path) -> None:
        """Write the CSV described in the module docstring."""
        n = len(self.phi[0])
        header = ['t', 'x0', 'y0', 'theta0'] + [f'phi{i}' for i in range(1, n + 1)]
        header += [f'u{i}' for i in range(1, n + 1)] + [f'g{i}' for i in range(1, n + 1)] + ['phase', 'mode']
        with open(path, 'w', newline='', encoding='utf-8') as stream:
            writer = csv.writer(stream)
            writer.writerow(header)
            for k in range(len(self.t)):
                row = (
                    [f'{self.t[k]:.6f}'] + [f'{v:.9g}' for v in self.w[k]] + [f'{v:.9g}' for v in self.phi[k]]
                )
                row += [f'{v:.9g}' for v in self.u[k]] + [str(int(g)) for g in self.grounded[k]]
                row += [str(self.phase[k]), str(self.mode[k])]
                writer.writerow(row)

    @classmethod
    def read_csv(cls, path) -> RunLog:
        """Read a CSV written by :meth:`write_csv`."""
        with open(path, newline='', encoding='utf-8') as stream:
            rows = list(csv.reader(stream))
        header, body = rows[0], np.array(rows[1:], dtype=float)
        n = sum(1 for name in header if name.startswith('phi'))
        log = cls()
        for row in body:
            log.append(
                row[0],
                row[1:4],
                row[4 : 4 + n],
                row[4 + n : 4 + 2 * n],
                row[4 + 2 * n : 4 + 3 * n] > 0.5,
                row[-2],
                row[-1],
            )
        return log


def latest_index(stamps, times) -> np.ndarray:
    """Index of the newest sample with stamp <= each time, -1 where there is none.

    Parameters
    ----------
    stamps : array_like (S,)
        Sample stamps [s], in any order of arrival; sorted here (stable).
    times : array_like (T,)
        Query times [s].
    """
    stamps = np.asarray(stamps, dtype=float)
    order = np.argsort(stamps, kind='stable')
    # A microsecond of slack: a stamp and a time made from the same clock reading may differ by
    # the float rounding of ns -> s.
    k = np.searchsorted(stamps[order], np.asarray(times, dtype=float) + 1e-6, side='right') - 1
    return np.where(k >= 0, order[np.maximum(k, 0)], -1)


def _period_status(sent, status_sent) -> tuple[np.ndarray, np.ndarray]:
    """Each command's status index and whether it is the status of the command's own period.

    The controller publishes its status right after its commands, so a command's period has the
    first status sent after it and before the next command; a command without one (a cancel, a
    stop) gets the newest status sent before it.
    """
    order = np.argsort(status_sent, kind='stable')
    after = np.searchsorted(status_sent[order], sent, side='left')
    limit = np.append(sent[1:], np.inf)
    own = after < len(order)
    own[own] &= status_sent[order[after[own]]] < limit[own]
    index = np.where(own, order[np.minimum(after, len(order) - 1)], -1)
    before = latest_index(status_sent, sent)
    return np.where(own, index, before), own


def append_commands(log: RunLog, times, commands, head, joints, periods=None, lifted=None, sent=None) -> None:
    """Append one row per yaw command, with the state at the command's time (the demo's rule).

    A command's time is the stamp of its period's status (the controller's clock at that period)
    when both carry the time they were sent (``sent`` and the status' sent times), else its receive
    time.  A row's head pose and joint angles are the newest samples *stamped* at or before the
    command's time, whatever order they arrived in (in lockstep, a burst of states can arrive after
    the next command).  Phase, mode and lifted wheels come from the status of the command's period
    (by sent time; without sent times, the newest status stamped at or before the command); a status
    that is no longer ACTIVE (the period that ends a goal) keeps the last ACTIVE phase and mode.
    Commands before the first head pose or joint state are left out.

    Parameters
    ----------
    log : RunLog
        Where the rows go.
    times : array_like (C,)
        Receive times of the commands [s], in the order they were sent.
    commands : array_like (C, n)
        Yaw rates [rad/s].
    head, joints : tuple of (stamps (H,), values (H, 3)) and (stamps (J,), values (J, n))
        Head poses [m, m, rad] and joint angles [rad] with their stamps [s].
    periods : tuple, optional
        The controller's status messages, ``(stamps, active, phase, mode, lifted (S, n), sent)``:
        header stamp [s], state ACTIVE, phase, mode, lifted wheels, and the time each was sent
        [s] (None when unknown).
    lifted : array_like (C, n) of bool, optional
        Lifted wheels per command, used without ``periods`` (all down when neither is given).
    sent : array_like (C,), optional
        When each command was sent [s], on the clock of the status' sent times.
    """
    times = np.asarray(times, dtype=float)
    commands = np.asarray(commands, dtype=float)
    n = commands.shape[1] if commands.ndim == 2 else 0
    status = np.full(len(times), -1)
    if periods is not None and len(periods[0]):
        stamps, active, phase, mode = (np.asarray(a) for a in periods[:4])
        lifted_of, status_sent = periods[4], periods[5]
        if sent is not None and status_sent is not None:
            status, own = _period_status(np.asarray(sent, dtype=float), np.asarray(status_sent, dtype=float))
            times = np.where(own, stamps[np.maximum(status, 0)], times)
        else:
            status = latest_index(stamps, times)
        # The newest ACTIVE status at or before each status, for the period that ends a goal.
        last_active = np.maximum.accumulate(np.where(active.astype(bool), np.arange(len(stamps)), -1))
    ih, ij = latest_index(head[0], times), latest_index(joints[0], times)
    for k in range(len(times)):
        if ih[k] < 0 or ij[k] < 0:
            continue
        phase_k = mode_k = 0
        if status[k] >= 0:
            s = status[k]
            a = s if active[s] else last_active[s]
            if a >= 0:
                phase_k, mode_k = int(phase[a]), int(mode[a])
            up = np.asarray(lifted_of[s], dtype=bool)
            up = up if up.shape == (n,) else np.zeros(n, dtype=bool)
        else:
            up = np.asarray(lifted[k], dtype=bool) if lifted is not None else np.zeros(n, dtype=bool)
        log.append(times[k], head[1][ih[k]], joints[1][ij[k]], commands[k], ~up, phase_k, mode_k)
