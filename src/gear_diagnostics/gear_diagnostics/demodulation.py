"""Narrow-band amplitude and phase demodulation of the TE around one mesh harmonic.

The band [k Fm - Fm / 2, k Fm + Fm / 2) of the record's spectrum is shifted to zero and
transformed back: the complex envelope z(theta) gives the amplitude modulation |z| and the phase
modulation arg z (unwrapped, mean removed: on a record of whole revolutions the carrier sits
on a bin, so there is no linear phase trend) along the pinion angle (McFadden 1986).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gear_diagnostics.errors import DiagnosticsError


@dataclass(frozen=True, eq=False)
class Demodulation:
    """Envelope of one mesh harmonic along the record.

    Attributes:
        pinion_angle_rad: pinion angle of each sample from the record's first sample, rad.
        amplitude: amplitude envelope, rad of the pinion.
        phase_rad: phase modulation, rad (of the carrier), mean removed.
    """

    pinion_angle_rad: np.ndarray
    amplitude: np.ndarray
    phase_rad: np.ndarray


def demodulate(
    te_rad: np.ndarray, pinion_pulses_per_rev: int, pinion_teeth: int, harmonic: int
) -> Demodulation:
    """Demodulate the TE record around mesh harmonic ``harmonic``.

    Raises:
        DiagnosticsError: the harmonic's band exceeds the Nyquist order.
    """
    x = np.asarray(te_rad, dtype=float)
    n = x.size
    revs = n / pinion_pulses_per_rev
    order = np.fft.fftfreq(n, d=1.0 / pinion_pulses_per_rev)
    carrier = harmonic * pinion_teeth
    if carrier + pinion_teeth / 2 >= pinion_pulses_per_rev / 2 or harmonic < 1:
        raise DiagnosticsError(f'mesh harmonic {harmonic} is not below the Nyquist order')
    spectrum = np.fft.fft(x - x.mean())
    keep = (order >= carrier - pinion_teeth / 2) & (order < carrier + pinion_teeth / 2)
    shift = round(carrier * revs)
    envelope = np.fft.ifft(np.roll(np.where(keep, spectrum, 0), -shift)) * 2.0
    angle = np.arange(n) * (2.0 * np.pi / pinion_pulses_per_rev)
    phase = np.unwrap(np.angle(envelope))
    phase = phase - phase.mean()  # the carrier k Z1 R is a whole bin: no frequency offset
    return Demodulation(angle, np.abs(envelope), phase)
