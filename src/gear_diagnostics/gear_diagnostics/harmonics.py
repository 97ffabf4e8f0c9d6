"""Mesh harmonics k Fm, k = 1..10: absolute and normalised amplitudes, the dominant one."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gear_diagnostics.errors import DiagnosticsError
from gear_diagnostics.spectrum import TeSpectrum

HARMONIC_COUNT = 10


@dataclass(frozen=True, eq=False)
class MeshHarmonics:
    """Amplitudes of the first mesh harmonics.

    Attributes:
        order: pinion order of each harmonic, k Z1.
        amplitude: absolute amplitude, rad of the pinion.
        normalised: amplitude / spectrum maximum (paper's normalisation).
    """

    order: np.ndarray
    amplitude: np.ndarray
    normalised: np.ndarray

    @property
    def dominant(self) -> int:
        """Number k (1-based) of the largest harmonic."""
        return int(np.argmax(self.amplitude)) + 1


def mesh_harmonics(
    spectrum: TeSpectrum, pinion_teeth: int, count: int = HARMONIC_COUNT
) -> MeshHarmonics:
    """Read the mesh harmonics k Z1 (k = 1..count) off a spectrum, zero padding resolving peaks.

    Raises:
        DiagnosticsError: a harmonic lies above the spectrum's highest order.
    """
    orders = pinion_teeth * np.arange(1, count + 1, dtype=float)
    if orders[-1] >= spectrum.order[-1]:
        raise DiagnosticsError(
            f'mesh harmonic {count} at order {orders[-1]:g} exceeds the Nyquist order '
            f'{spectrum.order[-1]:g}: the encoder has too few pulses per revolution'
        )
    amplitude = spectrum.amplitude_at(orders)
    peak = spectrum.maximum
    normalised = amplitude / peak if peak > 0 else np.zeros_like(amplitude)
    return MeshHarmonics(orders, amplitude, normalised)
