"""TE amplitude spectra in pinion orders and Hz (paper Sec. 4.2): Blackman window, zero padding.

TE is sampled once per pinion encoder edge, i.e. in angle, so the order axis is exact whatever
the speed fluctuations; Hz come from the measured mean edge rate. On a record of a whole number of
hunting periods every line of a stationary TE (all lie on the grid f_r1 / H, H = lcm(Z1, Z2) / Z1)
falls exactly on a DFT bin, where the periodic Blackman window has only five non-zero
coefficients (0.42 at the line, -0.25 at +-1 bin, 0.04 at +-2 bins). So amplitudes read at the
bins are exact, and lines three or more bins apart do not leak into each other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import get_window

from gear_diagnostics.errors import RecordError

# A record must hold this many hunting periods: grid lines then sit R / H >= 3 native bins
# apart, so the +-2-bin Blackman line shape of one grid line never reaches the next.
MIN_HUNTING_PERIODS = 3
DEFAULT_PAD_FACTOR = 4


@dataclass(frozen=True, eq=False)
class TeSpectrum:
    """One-sided Blackman amplitude spectrum of a TE record, zero padded.

    Attributes:
        amplitude: absolute amplitude in rad of the pinion at each padded bin; a sinusoid
            A cos(...) reads A at its line (DC reads the mean).
        record_revs: R, pinion revolutions in the record (native bin spacing 1 / R orders).
        pad_factor: padded bins per native bin.
        pinion_rotation_hz: measured mean pinion speed f_r1, Hz.
    """

    amplitude: np.ndarray
    record_revs: float
    pad_factor: int
    pinion_rotation_hz: float

    @property
    def order(self) -> np.ndarray:
        """Pinion order of each padded bin."""
        return np.arange(len(self.amplitude)) / (self.record_revs * self.pad_factor)

    @property
    def frequency_hz(self) -> np.ndarray:
        """Frequency of each padded bin, Hz."""
        return self.order * self.pinion_rotation_hz

    @property
    def native_amplitude(self) -> np.ndarray:
        """Absolute amplitude at the native (unpadded) bins, k / R orders."""
        return self.amplitude[:: self.pad_factor]

    @property
    def maximum(self) -> float:
        """Largest amplitude of the spectrum, DC excluded: the paper's normalisation divisor."""
        return float(self.amplitude[1:].max()) if len(self.amplitude) > 1 else 0.0

    @property
    def normalised(self) -> np.ndarray:
        """Amplitude divided by the spectrum's maximum (DC excluded), as in the paper's figures."""
        peak = self.maximum
        return self.amplitude / peak if peak > 0 else np.zeros_like(self.amplitude)

    def native_bin(self, order: float | np.ndarray) -> np.ndarray:
        """Nearest native bin index of a pinion order (array of int)."""
        return np.rint(np.asarray(order) * self.record_revs).astype(np.int64)

    def amplitude_at(self, order: float | np.ndarray) -> np.ndarray:
        """Peak amplitude within +-1 native bin of each order, read on the padded spectrum.

        The zero padding resolves a line lying between native bins (a non-synchronous
        component); on-bin lines read their exact value.
        """
        orders = np.atleast_1d(np.asarray(order, dtype=float))
        centre = np.rint(orders * self.record_revs * self.pad_factor).astype(np.int64)
        offsets = np.arange(-self.pad_factor, self.pad_factor + 1)
        index = np.clip(centre[:, None] + offsets[None, :], 0, len(self.amplitude) - 1)
        return self.amplitude[index].max(axis=1)


def mean_pinion_rotation_hz(
    edge_index: np.ndarray, time_s: np.ndarray, pinion_pulses_per_rev: int
) -> float:
    """Mean pinion speed from the measured edge rate: edges per second / N1.

    Raises:
        RecordError: fewer than two samples, or time not increasing.
    """
    if len(edge_index) < 2:
        raise RecordError('TE record needs at least two samples to measure the speed')
    edges = float(edge_index[-1] - edge_index[0])
    duration = float(time_s[-1] - time_s[0])
    if not duration > 0:
        raise RecordError(f'TE record time_s does not increase (duration {duration} s)')
    return edges / duration / pinion_pulses_per_rev


def te_spectrum(
    te_rad: np.ndarray,
    pinion_pulses_per_rev: int,
    pinion_rotation_hz: float,
    pad_factor: int = DEFAULT_PAD_FACTOR,
) -> TeSpectrum:
    """Blackman amplitude spectrum of a gap-free TE record (Sec. 4.2), mean removed first.

    Args:
        te_rad: TE samples, one per pinion edge, rad of the pinion.
        pinion_pulses_per_rev: N1, samples per pinion revolution.
        pinion_rotation_hz: mean pinion speed, Hz (only scales the Hz axis).
        pad_factor: zero-padding factor (1 = none).

    Returns:
        The spectrum; amplitude correction is 2 / sum(window), so an on-bin sinusoid reads its
        amplitude.

    Raises:
        RecordError: empty record, non-finite samples or a pad factor below 1.
    """
    x = np.asarray(te_rad, dtype=np.float64)
    if x.size < 8:
        raise RecordError(f'TE record has {x.size} samples; a spectrum needs at least 8')
    if not np.all(np.isfinite(x)):
        raise RecordError('TE record holds NaN or infinite samples')
    if int(pad_factor) < 1:
        raise RecordError(f'pad_factor must be >= 1, got {pad_factor}')
    window = get_window('blackman', x.size, fftbins=True)  # periodic: exact 5-bin line shape
    spectrum = np.fft.rfft((x - x.mean()) * window, n=x.size * int(pad_factor))
    amplitude = np.abs(spectrum) * (2.0 / window.sum())
    amplitude[0] = abs(x.mean())
    return TeSpectrum(
        amplitude=amplitude,
        record_revs=x.size / pinion_pulses_per_rev,
        pad_factor=int(pad_factor),
        pinion_rotation_hz=float(pinion_rotation_hz),
    )


def hunting_grid_orders(low_order: float, high_order: float, hunting_revs: int) -> np.ndarray:
    """Orders of the hunting-period grid (multiples of 1 / H) inside [low, high], inclusive."""
    first = int(np.ceil(low_order * hunting_revs - 1e-9))
    last = int(np.floor(high_order * hunting_revs + 1e-9))
    return np.arange(first, last + 1) / hunting_revs
