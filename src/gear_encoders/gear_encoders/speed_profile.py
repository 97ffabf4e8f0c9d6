"""The configured pinion speed along a run, as a function of the angle the pinion has turned.

A rig config gives the pinion speed either as a constant (``operating_point.pinion_speed_hz``)
or as a profile, piecewise linear in time from t = 0 and held at its last value
(``operating_point.speed_profile``, a run-up or a coast-down). The edge streams carry angle
(a line index counted from the stream's start) and timer counts, not the time of the profile,
so the consistency checks compare speeds at the angle where they were measured: the pinion has
turned

    r(t) = R_k + f_k (t - t_k) + a_k (t - t_k)^2 / 2,   a_k = (f_{k+1} - f_k) / (t_{k+1} - t_k)

revolutions at time t of segment k, R_k the revolutions up to t_k (exact integral of the
piecewise-linear speed). ``time_of_revs`` inverts it in closed form (gear_msgs_py.rigid_motion,
the twin's own rigid-body motion), so the mean speed the
profile predicts over the edges i0..i1 of a pinion disk of N lines is

    (i1 - i0) / N / (T(i1 / N) - T(i0 / N)).

That needs no counter wrap to be resolved and holds for a stream joined mid-way (its line
index still counts from the stream start, ``EdgeBatch.first_index``). Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from gear_msgs_py.rig_config import profile_speed_hz
from gear_msgs_py.rigid_motion import RigidMotion

if TYPE_CHECKING:
    from gear_msgs_py.rig_config import OperatingPoint


@dataclass(frozen=True)
class SpeedSchedule:
    """The configured pinion speed against time and turned angle.

    Attributes:
        times_s: profile times, s, from 0 (one point for a constant speed).
        speeds_hz: pinion speed at each time, Hz (held after the last).
    """

    times_s: np.ndarray
    speeds_hz: np.ndarray

    @classmethod
    def of(cls, point: OperatingPoint) -> SpeedSchedule:
        """The schedule of an operating point: its ``speed_profile``, or its constant speed."""
        profile = point.speed_profile
        if not profile:
            return cls(np.zeros(1), np.array([float(point.pinion_speed_hz)]))
        table = np.asarray(profile, dtype=float)
        return cls(table[:, 0].copy(), table[:, 1].copy())

    @cached_property
    def is_constant(self) -> bool:
        """True when the configured speed never changes."""
        return bool(np.all(self.speeds_hz == self.speeds_hz[0]))

    @property
    def range_hz(self) -> tuple[float, float]:
        """Lowest and highest configured pinion speed, Hz."""
        return float(self.speeds_hz.min()), float(self.speeds_hz.max())

    def describe(self) -> str:
        """'a constant 30 Hz' or 'a speed_profile of 10 -> 50 Hz over 5 s'."""
        if self.is_constant:
            return f'a constant {self.speeds_hz[0]:.4g} Hz'
        path = ' -> '.join(f'{f:.4g}' for f in self.speeds_hz)
        return f'a speed_profile of {path} Hz over {self.times_s[-1]:.4g} s'

    def speed_hz(self, time_s: np.ndarray | float) -> np.ndarray:
        """Configured pinion speed at the given profile times, Hz (held beyond both ends)."""
        return profile_speed_hz(np.column_stack((self.times_s, self.speeds_hz)), time_s)

    @cached_property
    def _motion(self) -> RigidMotion:
        """The rigid-body motion of the schedule (gear_msgs_py.rigid_motion)."""
        if self.times_s.size < 2:
            return RigidMotion((), float(self.speeds_hz[0]))
        return RigidMotion(np.column_stack((self.times_s, self.speeds_hz)), 0.0)

    def time_of_revs(self, revs: np.ndarray | float) -> np.ndarray:
        """Profile time at which the pinion has turned ``revs`` revolutions since t = 0, s.

        The closed-form inverse of the integrated piecewise-linear speed
        (``RigidMotion.time_of_angle``); before the stream's first edge (negative revolutions)
        the first segment is extended.
        """
        return self._motion.time_of_angle(2.0 * np.pi * np.asarray(revs, dtype=float))

    def mean_speed_hz(self, revs_start: np.ndarray, revs_end: np.ndarray) -> np.ndarray:
        """Mean configured pinion speed between two turned angles (revolutions), Hz."""
        r0 = np.asarray(revs_start, dtype=float)
        r1 = np.asarray(revs_end, dtype=float)
        if self.is_constant:
            return np.full(np.broadcast(r0, r1).shape, float(self.speeds_hz[0]))
        span = self.time_of_revs(r1) - self.time_of_revs(r0)
        with np.errstate(invalid='ignore', divide='ignore'):
            mean = (r1 - r0) / span
        return np.where(span > 0, mean, self.speed_hz(self.time_of_revs(r0)))
