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
        self.initial_speed = float(self.omega[0])
        self.initial_accel = float(self.alpha[0])

    def _segment(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Segment index, time into it and its acceleration (0 after the last point)."""
        k = np.clip(np.searchsorted(self.t, t, side='right') - 1, 0, self.t.size - 1)
        alpha = np.where(k < self.alpha.size, self.alpha[np.minimum(k, self.alpha.size - 1)],
                         0.0)
        return k, t - self.t[k], alpha

    def angle(self, t_s: np.ndarray | float) -> np.ndarray:
        """theta_r(t) (rad), exact for the piecewise linear speed."""
        t = np.asarray(t_s, dtype=float)
        k, tau, alpha = self._segment(t)
        return self.theta[k] + self.omega[k] * tau + 0.5 * alpha * tau * tau

    def speed(self, t_s: np.ndarray | float) -> np.ndarray:
        """omega(t) (rad/s); the first segment extended before t = 0."""
        t = np.asarray(t_s, dtype=float)
        k, tau, alpha = self._segment(t)
        return self.omega[k] + alpha * tau

    def accel(self, t_s: np.ndarray | float) -> np.ndarray:
        """omega'(t) (rad/s^2): the slope of the segment holding t (0 after the last point)."""
        return self._segment(np.asarray(t_s, dtype=float))[2]

    def mean_accel(self, t0_s: np.ndarray | float, t1_s: np.ndarray | float) -> np.ndarray:
        """Average of omega' over [t0, t1] (exact across a breakpoint): the change of speed / dt."""
        t0 = np.asarray(t0_s, dtype=float)
        t1 = np.asarray(t1_s, dtype=float)
        return (self.speed(t1) - self.speed(t0)) / (t1 - t0)

    def time_of_angle(self, angle_rad: np.ndarray | float) -> np.ndarray:
        """t(theta_r), the inverse of `angle` (the speed stays > 0, so it is monotonic)."""
        theta = np.asarray(angle_rad, dtype=float)
        k = np.clip(np.searchsorted(self.theta, theta, side='right') - 1, 0, self.t.size - 1)
        d = theta - self.theta[k]
        w = self.omega[k]
        alpha = np.where(k < self.alpha.size, self.alpha[np.minimum(k, self.alpha.size - 1)],
                         0.0)
        # tau from d = w tau + alpha tau^2 / 2, in the form without cancellation
        root = np.sqrt(np.maximum(w * w + 2.0 * alpha * d, 0.0))
        return self.t[k] + 2.0 * d / (w + root)
