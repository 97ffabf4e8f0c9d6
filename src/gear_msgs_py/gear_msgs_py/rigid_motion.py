"""The rigid-body pinion motion of a run: angle, speed and acceleration against time.

A run's speed is either constant or a speed profile (``operating_point.speed_profile``,
docs/scenario.md): piecewise linear in time and held at its last value. For piecewise linear
omega(t) the rigid-body angle theta_r(t) = int_0^t omega is exact in closed form (quadratic
within a segment), and so is its inverse t(theta_r), which places the contact-line events and
the sub-steps at a varying speed in the twin, and maps a turned angle back to the time of the
profile in the encoders' consistency checks (gear_encoders.speed_profile). Before t = 0 the
first segment is extended (the quasi-static start looks one step back). Pure numpy.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Sequence

import numpy as np


class RigidMotion:
    """theta_r(t), omega(t), omega'(t) of the pinion (rad, rad/s, rad/s^2).

    Args:
        profile: ((t_s, pinion_speed_hz), ...) with t from 0 strictly increasing (checked by
            gear_msgs_py.rig_config.check_speed_profile), or () for a constant speed.
        speed_hz: the constant speed (Hz) when ``profile`` is empty.
    """

    def __init__(self, profile: Sequence[Sequence[float]], speed_hz: float) -> None:
        points = np.asarray(profile, dtype=float).reshape(-1, 2)
        self.constant = points.shape[0] < 2 or bool(np.all(points[:, 1] == points[0, 1]))
        if points.shape[0] < 2:
            points = np.array([[0.0, speed_hz], [1.0, speed_hz]])
        #: breakpoint times (s), speeds (rad/s), segment accelerations (rad/s^2) and the
        #: rigid angle at each breakpoint (rad)
        self.t = points[:, 0]
        self.omega = 2.0 * math.pi * points[:, 1]
        self.alpha = np.diff(self.omega) / np.diff(self.t)
        seg = np.diff(self.t)
        self.theta = np.concatenate([[0.0], np.cumsum(
            self.omega[:-1] * seg + 0.5 * self.alpha * seg * seg)])
        #: the slope of each segment and 0 after the last point (indexed by segment)
        self._slope = np.append(self.alpha, 0.0)
        #: the breakpoint times and angles, as arrays and as lists (bisection of one instant)
        self._breaks = {'t': (self.t, self.t.tolist()), 'theta': (self.theta, self.theta.tolist())}
        self.initial_speed = float(self.omega[0])
        self.initial_accel = float(self.alpha[0])

    def _index(self, name: str, x: np.ndarray, increasing: bool = False) -> np.ndarray | int:
        """The segment of each x between the breakpoints ``name`` ('t' or 'theta'), clipped.

        A single int when every x lies in one segment (a chunk of steps inside one ramp, the
        usual case): the per-step arithmetic then broadcasts scalars, with the same values,
        instead of gathering per-step copies of them. ``increasing``: x is sorted, so its
        first and last entries bound it.
        """
        breaks, points = self._breaks[name]
        last = len(points) - 1
        if x.size and x.ndim <= 1:
            low, high = (x[0], x[-1]) if increasing and x.ndim == 1 else (x.min(), x.max())
            lo = min(max(bisect_right(points, float(low)) - 1, 0), last)
            hi = min(max(bisect_right(points, float(high)) - 1, 0), last)
            if lo == hi:
                return lo
        return np.clip(np.searchsorted(breaks, x, side='right') - 1, 0, last)

    def _segment(self, t: np.ndarray, increasing: bool = False,
                 ) -> tuple[np.ndarray | int, np.ndarray, np.ndarray]:
        """Segment index, time into it and its acceleration (0 after the last point)."""
        k = self._index('t', t, increasing)
        return k, t - self.t[k], self._slope[k]

    def _angle_in(self, k: np.ndarray | int, tau: np.ndarray, alpha: np.ndarray) -> np.ndarray:
        """The angle ``tau`` into segment ``k`` of slope ``alpha`` (`_segment`'s output)."""
        return self.theta[k] + self.omega[k] * tau + 0.5 * alpha * tau * tau

    def _speed_in(self, k: np.ndarray | int, tau: np.ndarray, alpha: np.ndarray) -> np.ndarray:
        """The speed ``tau`` into segment ``k`` of slope ``alpha``."""
        return self.omega[k] + alpha * tau

    def angle(self, t_s: np.ndarray | float) -> np.ndarray:
        """theta_r(t) (rad), exact for the piecewise linear speed."""
        return self._angle_in(*self._segment(np.asarray(t_s, dtype=float)))

    def speed(self, t_s: np.ndarray | float) -> np.ndarray:
        """omega(t) (rad/s); the first segment extended before t = 0."""
        return self._speed_in(*self._segment(np.asarray(t_s, dtype=float)))

    def accel(self, t_s: np.ndarray | float) -> np.ndarray:
        """omega'(t) (rad/s^2): the slope of the segment holding t (0 after the last point)."""
        return self._segment(np.asarray(t_s, dtype=float))[2]

    def mean_accel(self, t0_s: np.ndarray | float, t1_s: np.ndarray | float) -> np.ndarray:
        """Average of omega' over [t0, t1] (exact across a breakpoint): the change of speed / dt."""
        t0 = np.asarray(t0_s, dtype=float)
        t1 = np.asarray(t1_s, dtype=float)
        return (self.speed(t1) - self.speed(t0)) / (t1 - t0)

    def steps(self, t_s: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`angle` and `speed` at the step ends t, and `mean_accel` over each step [t - dt, t].

        The same expressions as those three, with one segment search per instant set (the
        twin's per-chunk cost at a varying speed). t must increase.
        """
        t = np.asarray(t_s, dtype=float)
        at_end = self._segment(t, increasing=True)
        speed = self._speed_in(*at_end)
        t0 = t - dt_s
        before = self._speed_in(*self._segment(t0, increasing=True))
        return self._angle_in(*at_end), speed, (speed - before) / (t - t0)

    def time_of_angle(self, angle_rad: np.ndarray | float) -> np.ndarray:
        """t(theta_r), the inverse of `angle` (the speed stays > 0, so it is monotonic)."""
        theta = np.asarray(angle_rad, dtype=float)
        k = self._index('theta', theta)
        d = theta - self.theta[k]
        w = self.omega[k]
        alpha = self._slope[k]
        # tau from d = w tau + alpha tau^2 / 2, in the form without cancellation
        root = np.sqrt(np.maximum(w * w + 2.0 * alpha * d, 0.0))
        return self.t[k] + 2.0 * d / (w + root)
