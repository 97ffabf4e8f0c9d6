"""Time-synchronous averages of TE over the pinion and the gear revolution, in the angle domain.

TE is sampled at pinion edges, so pinion edge index i sits at pinion angle i 2 pi / N1 from the
pinion encoder's zero, and (TE being microradians) at gear angle i 2 pi Z1 / (Z2 N1) from the
gear encoder's zero, taking both zeros at the stream's edge 0. The average over pinion
revolutions keeps what repeats once per pinion revolution (pinion teeth, pinion encoder) and
averages away what the gear does; the gear average does the converse.

From each average (M points per revolution, shaft orders 0..M/2) we derive, as in McFadden's
and MATLAB's gear condition metrics:
- regular: the mesh harmonics only (orders k Z);
- residual: average minus DC, mesh harmonics and shaft orders 1-2 (eccentricity, misalignment);
- difference: residual minus the first-order sidebands k Z +- 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gear_diagnostics.errors import RecordError
from gear_diagnostics.rig import GearFacts

LOW_SHAFT_ORDERS = 2


@dataclass(frozen=True, eq=False)
class SynchronousSignals:
    """TSA of one wheel and its regular, residual and difference signals.

    Attributes:
        wheel: 'pinion' or 'gear'.
        teeth: tooth count of that wheel (mesh harmonic = order ``teeth`` of the shaft).
        average: the TSA, M points over one revolution from the encoder zero, rad of the pinion.
        regular: mesh harmonics of the TSA.
        residual: TSA without DC, mesh harmonics and shaft orders 1-2.
        difference: residual without first-order mesh sidebands.
        revolutions: number of shaft revolutions averaged (may be fractional).
    """

    wheel: str
    teeth: int
    average: np.ndarray
    regular: np.ndarray
    residual: np.ndarray
    difference: np.ndarray
    revolutions: float

    @property
    def angle_rad(self) -> np.ndarray:
        """Shaft angle of each point from the encoder zero, rad."""
        return np.arange(len(self.average)) * (2.0 * np.pi / len(self.average))


def synchronous_average(positions: np.ndarray, values: np.ndarray, points: int) -> np.ndarray:
    """Mean of the values falling on each of ``points`` positions of a revolution.

    Raises:
        RecordError: some position of the revolution received no sample.
    """
    counts = np.bincount(positions, minlength=points)
    if np.any(counts == 0):
        raise RecordError(
            f'TE record does not cover a whole revolution ({np.count_nonzero(counts == 0)} of '
            f'{points} positions empty)'
        )
    return np.bincount(positions, weights=values, minlength=points) / counts


def gear_points_per_rev(facts: GearFacts) -> int:
    """Points of the gear TSA: N1 Z2 / Z1 when whole (pinion edges per gear rev), else N2."""
    whole, rest = divmod(facts.pinion_pulses_per_rev * facts.gear_teeth, facts.pinion_teeth)
    return whole if rest == 0 else facts.gear_pulses_per_rev


def decompose(
    average: np.ndarray, teeth: int, wheel: str, revolutions: float
) -> SynchronousSignals:
    """Split a TSA into regular, residual and difference signals (module docstring)."""
    spectrum = np.fft.rfft(average)
    orders = np.arange(spectrum.size)
    mesh = (orders % teeth == 0) & (orders > 0)
    low = orders <= LOW_SHAFT_ORDERS
    first_sidebands = ((orders % teeth == 1) | (orders % teeth == teeth - 1)) & (orders > 1)
    n = len(average)
    regular = np.fft.irfft(np.where(mesh, spectrum, 0), n)
    residual = np.fft.irfft(np.where(mesh | low, 0, spectrum), n)
    difference = np.fft.irfft(np.where(mesh | low | first_sidebands, 0, spectrum), n)
    return SynchronousSignals(wheel, teeth, average, regular, residual, difference, revolutions)


def pinion_signals(
    edge_index: np.ndarray, te_rad: np.ndarray, facts: GearFacts
) -> SynchronousSignals:
    """TSA over pinion revolutions (N1 points) and its derived signals."""
    n1 = facts.pinion_pulses_per_rev
    average = synchronous_average(np.mod(edge_index, n1), te_rad, n1)
    return decompose(average, facts.pinion_teeth, 'pinion', len(te_rad) / n1)


def gear_signals(
    edge_index: np.ndarray, te_rad: np.ndarray, facts: GearFacts
) -> SynchronousSignals:
    """TSA over gear revolutions and its derived signals."""
    points = gear_points_per_rev(facts)
    period = facts.gear_teeth * facts.pinion_pulses_per_rev  # pinion edges per gear rev, x Z1
    phase = np.mod(np.asarray(edge_index, dtype=np.int64) * facts.pinion_teeth, period)
    positions = (phase * points) // period
    average = synchronous_average(positions, te_rad, points)
    revs = len(te_rad) * facts.pinion_teeth / period
    return decompose(average, facts.gear_teeth, 'gear', revs)
