"""Rate quantization to a servo's velocity unit, with the rounding error carried forward.

A Dynamixel MX-106 takes its Goal Velocity in whole units of 0.229 rpm (0.02398 rad/s).  Rounding
each command to the nearest unit loses up to half a unit for the whole period the command is
held: a joint asked for 0.011 rad/s does not move at all, and a slow final approach stalls.
:class:`RateQuantizer` with ``carry=True`` adds the remainder of the last rounding to the next
command (first-order sigma-delta), so that over successive equal-length periods the integrated
rate equals the integral of the rates asked for within half a unit times one period.

A command of exactly zero (stop, safe state, watchdog) clears the carry: a stopped joint stays
stopped.  No ROS here: the Dynamixel driver and the pybullet bridge's simulated servos both use it.
"""

from __future__ import annotations

import numpy as np


class RateQuantizer:
    """Rounds joint rates to whole multiples of ``unit``.

    Parameters
    ----------
    unit : float
        Quantum of the rate [rad/s]; 0 passes rates through unchanged.
    size : int
        Number of joints.
    carry : bool
        Carry each joint's rounding remainder into its next command.
    """

    def __init__(self, unit: float, size: int, carry: bool = False):
        if not unit >= 0.0:
            raise ValueError('the rate unit must not be negative')
        self.unit = float(unit)
        self.carry = bool(carry)
        self._remainder = np.zeros(size)

    def counts(self, rates, sent=None) -> np.ndarray:
        """Return the whole units (int array) for ``rates`` [rad/s]; updates the carry.

        ``sent`` (bool array) names the joints whose counts go out; only their carry moves.
        """
        rates = np.asarray(rates, dtype=float)
        if self.unit == 0.0:
            raise ValueError('counts() needs a positive unit')
        wanted = rates + self._remainder if self.carry else rates
        counts = np.rint(wanted / self.unit).astype(np.int64)
        if self.carry:
            remainder = np.where(rates == 0.0, 0.0, wanted - counts * self.unit)
            self._remainder = remainder if sent is None else np.where(sent, remainder, self._remainder)
        return counts

    def quantize(self, rates) -> np.ndarray:
        """Return ``rates`` [rad/s] rounded to the unit (unchanged when the unit is 0)."""
        rates = np.asarray(rates, dtype=float)
        if self.unit == 0.0:
            return rates.copy()
        return self.counts(rates) * self.unit

    def reset(self) -> None:
        """Forget the carried remainders."""
        self._remainder[:] = 0.0
