"""The one peak criterion of gear_diagnostics, used by the sideband count and by Eq. 7's peaks.

A peak is a native bin of the Blackman spectrum that is
  1. a local maximum: larger than its lower neighbour and not smaller than its upper one, and
  2. above ``margin`` x the noise floor,
where the noise floor is estimated from the spectrum itself: the median amplitude of the band's
bins lying at least 3 native bins away from every hunting-period grid line. Synchronous lines
(and their +-2-bin Blackman skirts) occupy only grid lines and their neighbours, so those bins
hold non-synchronous content only: noise, transients, speed-unrelated components. When the
record is too short to leave such bins (fewer than 6 hunting periods), the bins at least 3
native bins away from every pinion-order and gear-order line are taken instead (given the tooth
counts): in a window of 3 hunting periods of 16/24 the gear-order lines are 6 bins apart and
their skirts cover 5 of every 6 bins, so the median of all band bins rose to the level of a gear
pit's sidebands and hid them (a gear pit read healthy in 9-revolution windows, fault in 12),
while the hunting-only orders between them hold no shaft-synchronous line. Without tooth counts,
or when no bin is that far from them, the median of all band bins is used. The floor never drops
below ``DYNAMIC_RANGE`` (2.5e-4, -72 dB) x the record's spectrum maximum, so the threshold is at
least 1e-3 of it (-60 dB): deterministic lines that weak are measurement artefacts, not tooth
faults, and sit above any floor estimated off the grid. Measured: at a constant speed the 80 MHz
timer quantisation of Eq. 6 puts lines on the hunting grid at ~5e-5 of a 3e-4 rad H1; a healthy
simulated run leaves 1e-4 .. 7e-4 lines of changing amplitude between a run and its baseline;
the simulated paper pit's sidebands are at 5e-3 .. 8e-3. The reference stays the record's
maximum when the searched array is the record's excess over a baseline (whose own maximum is
much smaller).

The default margin of 4 (12 dB) puts the false-peak rate of Rayleigh-distributed noise bins at
exp(-(4 x 1.1774)^2 / 2) = 1.5e-5 per bin, i.e. about 0.01 false peaks over [4 Fm, 6 Fm].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gear_diagnostics.errors import DiagnosticsError

PEAK_MARGIN = 4.0
DYNAMIC_RANGE = 2.5e-4
SKIRT_BINS = 3  # the periodic Blackman line shape spans +-2 bins; 3 bins away it is exactly zero


@dataclass(frozen=True, eq=False)
class Peaks:
    """Peaks found in one band.

    Attributes:
        order: pinion order of each peak (native bin / R).
        amplitude: amplitude of each peak, same unit as the searched amplitude array.
        noise_floor: the estimated floor; threshold = margin x noise_floor.
        threshold: the amplitude a local maximum had to exceed.
    """

    order: np.ndarray
    amplitude: np.ndarray
    noise_floor: float
    threshold: float

    def __len__(self) -> int:
        return len(self.order)

    def between(self, low_order: float, high_order: float) -> Peaks:
        """The peaks strictly between two orders (half a native bin of tolerance)."""
        eps = 1e-9
        keep = (self.order > low_order + eps) & (self.order < high_order - eps)
        return Peaks(self.order[keep], self.amplitude[keep], self.noise_floor, self.threshold)


def _off_lines(bins: np.ndarray, spacing: float) -> np.ndarray:
    """Which bins lie at least SKIRT_BINS from every multiple of ``spacing`` (native bins)."""
    return np.abs(bins - spacing * np.rint(bins / spacing)) >= SKIRT_BINS - 1e-9


def noise_floor(
    native_amplitude: np.ndarray,
    record_revs: float,
    band_bins: tuple[int, int],
    hunting_revs: int,
    reference: float | None = None,
    teeth: tuple[int, int] | None = None,
) -> float:
    """Median amplitude of the band's bins off the hunting-grid skirts (see module).

    ``reference`` is the spectrum maximum the dynamic-range floor refers to (default: the
    searched array's own maximum; pass the record's when searching its excess over a baseline).
    ``teeth`` (z1, z2): in a record too short for bins off the grid, those off the pinion- and
    gear-order lines.
    """
    low, high = band_bins
    bins = np.arange(low, high + 1)
    quiet = bins[_off_lines(bins, record_revs / hunting_revs)]  # grid lines: R / H bins apart
    if not quiet.size and teeth is not None:
        # pinion orders every R bins, gear orders every R z1 / z2
        quiet = bins[_off_lines(bins, record_revs)
                     & _off_lines(bins, record_revs * teeth[0] / teeth[1])]
    chosen = quiet if quiet.size else bins
    floor = float(np.median(native_amplitude[chosen]))
    if reference is None:
        reference = float(native_amplitude[1:].max()) if native_amplitude.size > 1 else 0.0
    return max(floor, DYNAMIC_RANGE * reference)


def find_peaks(
    native_amplitude: np.ndarray,
    record_revs: float,
    band_orders: tuple[float, float],
    hunting_revs: int,
    margin: float = PEAK_MARGIN,
    reference: float | None = None,
    teeth: tuple[int, int] | None = None,
) -> Peaks:
    """Apply the peak criterion (module docstring) to the native bins of one band.

    Args:
        native_amplitude: spectrum amplitude at the native bins k / R orders.
        record_revs: R, pinion revolutions in the record.
        band_orders: (low, high) band edges in pinion orders, inclusive.
        hunting_revs: H, pinion revolutions per hunting period.
        margin: threshold over the noise floor (linear amplitude ratio).
        reference: spectrum maximum for the dynamic-range floor (default: the array's own).
        teeth: (z1, z2), for the noise floor of a record shorter than 6 hunting periods.

    Returns:
        The peaks, sorted by order.

    Raises:
        DiagnosticsError: the band lies outside the spectrum or is empty, or margin <= 0.
    """
    if not margin > 0:
        raise DiagnosticsError(f'peak margin must be > 0, got {margin}')
    a = np.asarray(native_amplitude, dtype=float)
    low = int(np.ceil(band_orders[0] * record_revs - 1e-6))
    high = int(np.floor(band_orders[1] * record_revs + 1e-6))
    if low < 1 or high > a.size - 2 or high < low:
        top = (a.size - 2) / record_revs
        raise DiagnosticsError(
            f'band {band_orders} orders is empty or outside the spectrum (1 / R .. {top:.3f} '
            'orders): lower the band or raise the sampling (pulses per revolution)'
        )
    floor = noise_floor(a, record_revs, (low, high), hunting_revs, reference, teeth)
    threshold = margin * floor
    centre = a[low : high + 1]
    rises = centre > a[low - 1 : high]
    is_peak = rises & (centre >= a[low + 1 : high + 2]) & (centre > threshold)
    bins = np.flatnonzero(is_peak) + low
    return Peaks(bins / record_revs, a[bins], floor, threshold)
