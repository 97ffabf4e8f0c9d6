"""Simulated optical encoder: shaft angle history in, latched timer counts at rising edges out.

The rig's counter electronics (paper Sec. 3.2, Fig. 7) latch a free-running 80 MHz, 32-bit
counter at every rising edge of the encoder signal. An edge happens when the shaft angle
crosses a line of the disk, nominally at k 2 pi / N. Here the edge time is found on the cubic
Hermite interpolant of the solver's angle samples (angle and speed at each step), solved by
Newton iterations to far below one timer tick, then quantised as floor(t f_timer) and wrapped
to the counter width. Per-disk and per-edge imperfections come from `encoder_imperfections`.
"""

from __future__ import annotations

import zlib
from typing import TYPE_CHECKING

import numba as nb
import numpy as np

from gear_msgs_py.messages import EdgeBatch
from gear_twin_sim.encoder_imperfections import (
    EncoderImperfections,
    counter_normal,
    counter_uniform,
    graduation_errors,
)
from gear_twin_sim.errors import GearTwinSimInputError

if TYPE_CHECKING:
    from gear_msgs_py.rig_config import Encoder, Timer

_NEWTON_STEPS = 6
_ECCENTRICITY_STEPS = 3
_SALT_JITTER = 1
_SALT_MISSING = 2
_SALT_SPURIOUS = 3
_SALT_SPURIOUS_DELAY = 4


class EncoderModelError(GearTwinSimInputError):
    """The angle history given to the encoder model is unusable (shape, order or values)."""


class EncoderModel:
    """One encoder on one shaft; `push` turns chunks of angle history into edge batches.

    Chunking does not change the result: the last sample of each chunk is carried to bridge
    the interval to the next one, and every random draw is keyed by the line crossing number.
    """

    def __init__(
        self,
        encoder: Encoder,
        timer: Timer,
        imperfections: EncoderImperfections | None = None,
        seed: int = 0,
    ) -> None:
        """Set up the disk (lines and their errors) and the counter.

        Args:
            encoder: which encoder (name, shaft, pulses per revolution).
            timer: the shared timer (frequency, counter width).
            imperfections: non-ideal behaviour; None means an ideal encoder.
            seed: scenario seed for the imperfections.

        Raises:
            EncoderModelError: pulses per revolution, timer frequency or counter width invalid.
        """
        if int(encoder.pulses_per_rev) < 1:
            raise EncoderModelError(
                f'encoder {encoder.name!r} pulses_per_rev must be >= 1, '
                f'got {encoder.pulses_per_rev}.'
            )
        if not np.isfinite(timer.frequency_hz) or timer.frequency_hz <= 0.0:
            raise EncoderModelError(f'timer frequency_hz must be > 0, got {timer.frequency_hz}.')
        if not 8 <= int(timer.counter_bits) <= 32:
            raise EncoderModelError(
                f'timer counter_bits must be in 8..32 (EdgeBatch edge_ticks are uint32), '
                f'got {timer.counter_bits}.'
            )
        self.encoder = encoder
        self.timer = timer
        self.imperfections = imperfections or EncoderImperfections()
        self.seed = int(seed)
        self._lines = int(encoder.pulses_per_rev)
        self._pitch = 2.0 * np.pi / self._lines
        self._seed = self.seed ^ zlib.crc32(encoder.name.encode())
        self._graduation = graduation_errors(
            self._lines, self.imperfections.graduation_error_rms_rad, self.seed, encoder.name
        )
        self._max_line_error = (
            float(np.max(np.abs(self._graduation))) + self.imperfections.eccentricity_rad
        )
        one_rev = self.line_angles(np.arange(self._lines + 1, dtype=np.int64))
        if np.any(np.diff(one_rev) <= 0.0):
            raise EncoderModelError(
                f'encoder {encoder.name!r}: the imperfections put lines out of order on the disk; '
                'graduation errors and eccentricity must stay well below the line pitch.'
            )
        self._mask = (1 << int(timer.counter_bits)) - 1
        self._last: tuple[float, float, float] | None = None
        self._next_line: int | None = None
        self._emitted = 0

    @property
    def edges_emitted(self) -> int:
        """Number of edges emitted so far (the stream index of the next edge)."""
        return self._emitted

    def line_angles(self, lines: np.ndarray) -> np.ndarray:
        """Shaft angle at which each line crossing gives an edge (rad).

        Line k sits at 2 pi k / N + graduation error; the head reads theta + e/R sin(theta + phase),
        so the edge comes at the shaft angle theta solving theta + e/R sin(theta + phase) = line
        position (fixed-point iterations, error (e/R)^4).

        Args:
            lines: int64 line crossing numbers k (k-th line counted from angle 0).

        Returns:
            Shaft angles (rad), increasing with k.
        """
        target = lines * self._pitch + self._graduation[np.mod(lines, self._lines)]
        ecc = self.imperfections.eccentricity_rad
        if ecc == 0.0:
            return target
        theta = target.copy()
        for _ in range(_ECCENTRICITY_STEPS):
            theta = target - ecc * np.sin(theta + self.imperfections.eccentricity_phase_rad)
        return theta

    def push(self, t_s: np.ndarray, angle_rad: np.ndarray, speed_rad_s: np.ndarray) -> EdgeBatch:
        """Consume one chunk of shaft angle history and return the edges found in it.

        Args:
            t_s: sample times (s), strictly increasing, continuing the previous chunk.
            angle_rad: total shaft angle at those times (rad), non-decreasing.
            speed_rad_s: shaft speed at those times (rad/s), the angle's time derivative.

        Returns:
            EdgeBatch with the latched counts of the rising edges between the end of the previous
            chunk (or this chunk's first sample) and this chunk's last sample.

        Raises:
            EncoderModelError: arrays of different shapes, not 1-D, not finite, time not strictly
                increasing or angle decreasing.
        """
        t, theta, omega = self._checked(t_s, angle_rad, speed_rad_s)
        if t.size == 0:
            return self._batch(np.empty(0, np.int64))
        if self._last is not None:
            t = np.concatenate(([self._last[0]], t))
            theta = np.concatenate(([self._last[1]], theta))
            omega = np.concatenate(([self._last[2]], omega))
        if self._next_line is None:
            self._next_line = self._first_line_after(float(theta[0]))
        self._last = (float(t[-1]), float(theta[-1]), float(omega[-1]))
        lines, angles = self._lines_up_to(float(theta[-1]))
        if lines.size == 0 or t.size < 2:
            return self._batch(np.empty(0, np.int64))
        self._next_line = int(lines[-1]) + 1
        edge_t, edge_speed = _hermite_crossings(t, theta, omega, angles)
        return self._batch(self._latch(lines, edge_t, edge_speed))

    def _checked(
        self, t_s: np.ndarray, angle_rad: np.ndarray, speed_rad_s: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Validate one chunk and return it as float64 arrays."""
        t = np.asarray(t_s, dtype=np.float64)
        theta = np.asarray(angle_rad, dtype=np.float64)
        omega = np.asarray(speed_rad_s, dtype=np.float64)
        if t.ndim != 1 or t.shape != theta.shape or t.shape != omega.shape:
            raise EncoderModelError(
                f'encoder {self.encoder.name!r}: t_s, angle_rad and speed_rad_s must be 1-D arrays '
                f'of one length, got shapes {t.shape}, {theta.shape}, {omega.shape}.'
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(theta))
                and np.all(np.isfinite(omega))):
            raise EncoderModelError(f'encoder {self.encoder.name!r}: the chunk holds NaN or inf.')
        if t.size and self._last is not None and t[0] <= self._last[0]:
            raise EncoderModelError(
                f'encoder {self.encoder.name!r}: chunk starts at t = {t[0]!r} s, not after the '
                f'previous chunk end {self._last[0]!r} s.'
            )
        if np.any(np.diff(t) <= 0.0):
            raise EncoderModelError(
                f'encoder {self.encoder.name!r}: t_s is not strictly increasing.'
            )
        previous = -np.inf if self._last is None else self._last[1]
        back = np.flatnonzero(np.diff(np.concatenate([[previous], theta])) < 0.0)
        if back.size:
            at = float(t[back[0]])
            raise EncoderModelError(
                f'encoder {self.encoder.name!r}: angle_rad decreases (the shaft turns backwards '
                f'at t = {at:.6g} s); the single-channel encoder model needs a shaft that does '
                'not turn backwards. In the twin this happens at a very low speed, where the '
                'vibration of the mesh modes exceeds the rigid-body speed: raise the (lowest) '
                'pinion speed or lower the load.'
            )
        return t, theta, omega

    def _first_line_after(self, theta0: float) -> int:
        """Smallest line crossing number whose edge angle is above theta0."""
        k = int(np.floor((theta0 - self._max_line_error) / self._pitch)) - 1
        k_end = int(np.floor((theta0 + self._max_line_error) / self._pitch)) + 3
        candidates = np.arange(k, k_end, dtype=np.int64)
        above = candidates[self.line_angles(candidates) > theta0]
        return int(above[0])

    def _lines_up_to(self, theta_end: float) -> tuple[np.ndarray, np.ndarray]:
        """Pending line crossing numbers with edge angle <= theta_end, and those angles."""
        k_hi = int(np.floor((theta_end + self._max_line_error) / self._pitch)) + 1
        lines = np.arange(self._next_line, max(k_hi + 1, self._next_line), dtype=np.int64)
        angles = self.line_angles(lines)
        keep = int(np.searchsorted(angles, theta_end, side='right'))
        return lines[:keep], angles[:keep]

    def _latch(self, lines: np.ndarray, edge_t: np.ndarray, edge_speed: np.ndarray) -> np.ndarray:
        """Apply per-edge faults and jitter, then quantise to counter values (int64)."""
        imp = self.imperfections
        if imp.spurious_edge_probability > 0.0:
            draw = counter_uniform(self._seed, _SALT_SPURIOUS, lines)
            extra = draw < imp.spurious_edge_probability
            delay = counter_uniform(self._seed, _SALT_SPURIOUS_DELAY, lines[extra])
            speed = np.maximum(edge_speed[extra], 1e-12)
            spurious_t = edge_t[extra] + (0.05 + 0.4 * delay) * self._pitch / speed
        if imp.timer_jitter_rms_s > 0.0:
            jitter = counter_normal(self._seed, _SALT_JITTER, lines)
            edge_t = edge_t + imp.timer_jitter_rms_s * jitter
        if imp.missing_edge_probability > 0.0:
            kept = counter_uniform(self._seed, _SALT_MISSING, lines) >= imp.missing_edge_probability
            edge_t = edge_t[kept]
        if imp.spurious_edge_probability > 0.0:
            edge_t = np.sort(np.concatenate((edge_t, spurious_t)), kind='stable')
        return np.floor(edge_t * self.timer.frequency_hz).astype(np.int64)

    def _batch(self, counts: np.ndarray) -> EdgeBatch:
        """Wrap counts to the counter width and package them with their stream index."""
        batch = EdgeBatch(
            encoder=self.encoder.name,
            first_index=self._emitted,
            edge_ticks=(counts & self._mask).astype(np.uint32),
            counter_bits=int(self.timer.counter_bits),
        )
        self._emitted += int(counts.size)
        return batch


def _hermite_crossings(
    t: np.ndarray, theta: np.ndarray, omega: np.ndarray, targets: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Times where the cubic Hermite interpolant of (t, theta, omega) reaches each target angle.

    Args:
        t: sample times (s), increasing.
        theta: angles at t (rad), non-decreasing.
        omega: angle derivatives at t (rad/s).
        targets: increasing angles in (theta[0], theta[-1]] (rad).

    Returns:
        (crossing times in s, interpolated speed in rad/s at those times).
    """
    edge_t = np.empty(targets.shape[0])
    edge_speed = np.empty(targets.shape[0])
    _hermite_newton(t, theta, omega, targets, edge_t, edge_speed,
                    np.empty((7, targets.shape[0])))
    return edge_t, edge_speed


@nb.njit(cache=True, nogil=True, error_model='numpy')
def _hermite_newton(t: np.ndarray, theta: np.ndarray, omega: np.ndarray, targets: np.ndarray,
                    edge_t: np.ndarray, edge_speed: np.ndarray, work: np.ndarray) -> None:
    """`_hermite_crossings` compiled: its arithmetic in its order, each Newton step one pass.

    The interval of each target is found by one merge walk (targets increasing):
    theta[right - 1] < target <= theta[right], so the span is positive.
    """
    n = targets.shape[0]
    h_ = work[0]
    span_ = work[1]
    y_ = work[2]
    m0_ = work[3]
    m1_ = work[4]
    s_ = work[5]
    t_ = work[6]
    last = theta.shape[0] - 1
    r = 0
    for i in range(n):
        while r < last and theta[r] < targets[i]:
            r += 1
        k = r - 1
        t_[i] = t[k]
        h = t[r] - t[k]
        span = theta[r] - theta[k]
        y = targets[i] - theta[k]
        h_[i] = h
        span_[i] = span
        y_[i] = y
        m0_[i] = omega[k] * h
        m1_[i] = omega[r] * h
        s_[i] = min(max(y / span, 0.0), 1.0)
    for _ in range(_NEWTON_STEPS):
        for i in range(n):
            s = s_[i]
            m0 = m0_[i]
            m1 = m1_[i]
            span = span_[i]
            s2 = s * s
            value = (s2 * s - 2.0 * s2 + s) * m0 + (3.0 * s2 - 2.0 * s2 * s) * span
            value += (s2 * s - s2) * m1
            slope = (3.0 * s2 - 4.0 * s + 1.0) * m0 + (6.0 * s - 6.0 * s2) * span + (
                3.0 * s2 - 2.0 * s) * m1
            s = s - (value - y_[i]) / (slope if slope > 0.0 else span)
            s = 0.0 if s < 0.0 else s
            s_[i] = 1.0 if s > 1.0 else s
    for i in range(n):
        s = s_[i]
        s2 = s * s
        edge_t[i] = t_[i] + s * h_[i]
        edge_speed[i] = ((3.0 * s2 - 4.0 * s + 1.0) * m0_[i] + (6.0 * s - 6.0 * s2) * span_[i]
                         + (3.0 * s2 - 2.0 * s) * m1_[i]) / h_[i]


def _hermite_crossings_numpy(
    t: np.ndarray, theta: np.ndarray, omega: np.ndarray, targets: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """`_hermite_crossings` in array operations (the reference of its compiled loop)."""
    right = np.searchsorted(theta, targets, side='left')
    left = right - 1
    h = t[right] - t[left]
    span = theta[right] - theta[left]
    y = targets - theta[left]
    m0 = omega[left] * h
    m1 = omega[right] * h
    s = np.clip(y / span, 0.0, 1.0)
    for _ in range(_NEWTON_STEPS):
        s2 = s * s
        value = (s2 * s - 2.0 * s2 + s) * m0 + (3.0 * s2 - 2.0 * s2 * s) * span
        value += (s2 * s - s2) * m1
        slope = _hermite_slope(s, m0, m1, span)
        s = np.clip(s - (value - y) / np.where(slope > 0.0, slope, span), 0.0, 1.0)
    return t[left] + s * h, _hermite_slope(s, m0, m1, span) / h


def _hermite_slope(s: np.ndarray, m0: np.ndarray, m1: np.ndarray, span: np.ndarray) -> np.ndarray:
    """Derivative over s of the Hermite cubic with end slopes m0, m1 and rise span."""
    s2 = s * s
    return (3.0 * s2 - 4.0 * s + 1.0) * m0 + (6.0 * s - 6.0 * s2) * span + (3.0 * s2 - 2.0 * s) * m1
