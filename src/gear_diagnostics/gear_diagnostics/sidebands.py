"""Modulation sidebands between consecutive mesh harmonics and their attribution to a wheel.

A once-per-revolution defect of the pinion modulates the mesh at f_r1 and puts lines on every
integer pinion order; one of the gear does so at f_r2, i.e. every Z1 / Z2 pinion orders. Lines
that only the pinion can explain are the integer orders that are not multiples of Z1 / Z2 (for
16/24: odd orders); lines only the gear can explain are its multiples that are not integers.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from gear_diagnostics.peaks import PEAK_MARGIN, Peaks, find_peaks
from gear_diagnostics.spectrum import hunting_grid_orders


@dataclass(frozen=True)
class SidebandInterval:
    """Sidebands strictly between harmonics k and k + 1.

    Attributes:
        count: number of peaks strictly between the two harmonics.
        spacing_hz: median spacing of consecutive lines (the harmonics included), Hz, or None.
        lower_energy: sum of squared normalised peak amplitudes in the interval's lower half.
        upper_energy: the same in the upper half (a peak exactly at the middle counts half in each).
        orders: pinion orders of the sideband peaks (for plots; not in the JSON).
    """

    count: int
    spacing_hz: float | None
    lower_energy: float
    upper_energy: float
    orders: tuple[float, ...] = ()

    def to_dict(self) -> dict[str, float | int | None]:
        """JSON form."""
        return {
            'count': self.count,
            'spacing_hz': self.spacing_hz,
            'lower_energy': self.lower_energy,
            'upper_energy': self.upper_energy,
        }


def sideband_interval(
    peaks: Peaks, low_order: float, high_order: float, normaliser: float, pinion_rotation_hz: float
) -> SidebandInterval:
    """Summarise the peaks strictly between two harmonic orders."""
    inside = peaks.between(low_order, high_order)
    if not len(inside):
        return SidebandInterval(0, None, 0.0, 0.0)
    lines = np.concatenate(([low_order], inside.order, [high_order]))
    spacing_hz = float(np.median(np.diff(lines))) * pinion_rotation_hz
    energy = (inside.amplitude / normaliser) ** 2 if normaliser > 0 else np.zeros(len(inside))
    middle = 0.5 * (low_order + high_order)
    weight_low = np.where(np.isclose(inside.order, middle), 0.5, inside.order < middle)
    lower = float(np.sum(energy * weight_low))
    upper = float(np.sum(energy * (1.0 - weight_low)))
    return SidebandInterval(len(inside), spacing_hz, lower, upper, tuple(inside.order.tolist()))


def sideband_table(
    native_amplitude: np.ndarray,
    record_revs: float,
    pinion_teeth: int,
    hunting_revs: int,
    normaliser: float,
    pinion_rotation_hz: float,
    harmonic_count: int = 10,
    margin: float = PEAK_MARGIN,
    reference: float | None = None,
    gear_teeth: int | None = None,
) -> dict[str, SidebandInterval]:
    """Sidebands of every interval "k-(k+1)", k = 1..harmonic_count - 1, one peak search each.

    ``normaliser`` (the record's spectrum maximum) normalises the energies; ``reference`` sets
    the dynamic-range floor of the peak criterion (default: ``normaliser``); ``gear_teeth``
    lets a record shorter than 6 hunting periods estimate its noise floor off the shaft-order
    lines (peaks.noise_floor).
    """
    teeth = None if gear_teeth is None else (pinion_teeth, gear_teeth)
    table = {}
    for k in range(1, harmonic_count):
        low, high = k * pinion_teeth, (k + 1) * pinion_teeth
        peaks = find_peaks(
            native_amplitude, record_revs, (low, high), hunting_revs, margin,
            normaliser if reference is None else reference, teeth,
        )
        table[f'{k}-{k + 1}'] = sideband_interval(
            peaks, low, high, normaliser, pinion_rotation_hz
        )
    return table


def exclusive_line_power(
    native_amplitude: np.ndarray,
    record_revs: float,
    band_orders: tuple[float, float],
    pinion_teeth: int,
    gear_teeth: int,
    hunting_revs: int,
) -> tuple[float, float]:
    """Mean squared amplitude of the band's lines only the pinion, resp. only the gear, explain.

    Returns:
        (pinion power, gear power), mean over their exclusive grid lines (0 if none).
    """
    orders = hunting_grid_orders(*band_orders, hunting_revs)
    step = Fraction(pinion_teeth, gear_teeth)  # gear order in pinion orders
    as_fraction = [Fraction(round(o * hunting_revs), hunting_revs) for o in orders]
    on_pinion = np.array([f.denominator == 1 for f in as_fraction])
    on_gear = np.array([(f / step).denominator == 1 for f in as_fraction])
    power = native_amplitude[np.rint(orders * record_revs).astype(np.int64)] ** 2
    pinion_only = on_pinion & ~on_gear
    gear_only = on_gear & ~on_pinion
    pinion = float(power[pinion_only].mean()) if pinion_only.any() else 0.0
    gear = float(power[gear_only].mean()) if gear_only.any() else 0.0
    return pinion, gear
