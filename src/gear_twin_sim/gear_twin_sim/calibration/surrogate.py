"""Frequency-domain surrogate of the TE features: quasi-static harmonics times the mesh FRF.

For a parameter set the rig is rebuilt (`parameters.apply_parameters`) and, per load:

- the quasi-static TE over one mesh period (``DynamicSystem.quasi_static``, Eq. 4-5 without
  inertia) gives the harmonic amplitudes H_k,qs (k = 1..10) and the mean TE;
- the averaged-mesh linearised model gives the dynamic amplification H(f) of encoder TE over
  quasi-static TE (``gear_twin_sim.dynamics.frf``, pseudo-modal damping as the time-domain
  model builds it, gyroscopic terms left out), so the k-th mesh harmonic at pinion speed f1 is
  predicted as H_k(f1) = H_k,qs |H(k Z1 f1)|;
- the peaks of |H| in a band are the TE-visible resonances, with their half-power damping.

It ignores the parametric (time-varying mesh) coupling between harmonics and the contact
non-linearity beyond the quasi-static load; docs/calibration.md gives its agreement with the
time-domain model.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from gear_twin_sim.calibration.parameters import apply_parameters
from gear_twin_sim.dynamics.frf import frf_peaks, te_frf_model
from gear_twin_sim.dynamics.rig_model import RigModel, rig_model_from_dict
from gear_twin_sim.dynamics.system import DynamicSystem
from gear_twin_sim.mesh.model import MeshModel

HARMONIC_COUNT = 10
QS_POSITIONS = 64  # quasi-static positions per mesh period (harmonic 10 well resolved)


def build_system(rig: RigModel, mesh: MeshModel, pinion_torque_nm: float) -> DynamicSystem:
    """The system of a rig (DynamicSystem honours the rig's ``[mesh] stiffness_scale``)."""
    return DynamicSystem(rig, mesh, pinion_torque_nm)


@dataclass(frozen=True)
class LoadResponse:
    """What the surrogate knows at one load for one parameter set.

    Attributes:
        pinion_torque_nm: the load.
        harmonics_qs_um: quasi-static mesh harmonics k = 1..10 (um on the pinion base circle).
        mean_te_um: quasi-static mean TE (um).
        poles: eigenvalues (rad/s) of the averaged-mesh model (``dynamics.frf``, at rest).
        residues: encoder-TE residues of the poles, per unit quasi-static TE.
    """

    pinion_torque_nm: float
    harmonics_qs_um: np.ndarray
    mean_te_um: float
    poles: np.ndarray
    residues: np.ndarray

    def response(self, frequencies_hz: np.ndarray | Sequence[float]) -> np.ndarray:
        """Complex encoder TE per unit quasi-static TE at these frequencies (1 at 0 Hz)."""
        f = np.asarray(frequencies_hz, dtype=float)
        s = 2j * np.pi * f.reshape(-1)
        return ((1.0 / (s[:, None] - self.poles[None, :])) @ self.residues).reshape(f.shape)

    def harmonics_um(self, pinion_speed_hz: float, pinion_teeth: int) -> np.ndarray:
        """Predicted dynamic mesh harmonics H_k = H_k,qs |H(k Z1 f1)| (um)."""
        k = np.arange(1, self.harmonics_qs_um.size + 1)
        return self.harmonics_qs_um * np.abs(self.response(k * pinion_teeth * pinion_speed_hz))

    def peaks(self, low_hz: float, high_hz: float, points: int = 1500) -> list[dict[str, Any]]:
        """Resonance peaks of |H| between two frequencies, with half-power damping ratios."""
        freqs = np.geomspace(max(low_hz, 1.0), high_hz, points)
        return list(frf_peaks(freqs, np.abs(self.response(freqs))))


def quasi_static_te(system: DynamicSystem, positions: int = QS_POSITIONS,
                    count: int = HARMONIC_COUNT) -> tuple[np.ndarray, float, np.ndarray]:
    """Quasi-static harmonics (um), mean TE (um) and mean mesh moments over one mesh period."""
    angles = np.arange(positions) * system.mesh.mesh_period_rad / positions
    qs = system.quasi_static(angles)
    rb1 = float(system.mesh.geometry.base_radius_m[0])
    te_um = qs.te_rad * rb1 * 1e6
    spectrum = 2.0 * np.abs(np.fft.rfft(te_um - te_um.mean())) / positions
    return spectrum[1:count + 1].copy(), float(te_um.mean()), qs.mesh_moments.mean(axis=0)


class TeSurrogate:
    """Predicts TE features of a rig document changed by named parameters (cached per set).

    Args:
        base_doc: the rig document the parameters change (``RigModel.source``).
        mesh: the gear pair's mesh model.
    """

    def __init__(self, base_doc: Mapping[str, Any], mesh: MeshModel) -> None:
        self.base_doc = dict(base_doc)
        self.mesh = mesh
        self.pinion_teeth = int(mesh.geometry.teeth[0])
        self._cache: dict[tuple, LoadResponse] = {}

    def rig(self, values: Mapping[str, float]) -> RigModel:
        """The rig model of a parameter set."""
        return rig_model_from_dict(apply_parameters(self.base_doc, values), 'calibration')

    def at_load(self, values: Mapping[str, float], pinion_torque_nm: float) -> LoadResponse:
        """The quasi-static harmonics and the FRF of one parameter set at one load."""
        key = (tuple(sorted((k, round(float(v), 12)) for k, v in values.items())),
               round(float(pinion_torque_nm), 9))
        if key not in self._cache:
            rig = self.rig(values)
            system = build_system(rig, self.mesh, pinion_torque_nm)
            h_qs, mean_te, moments = quasi_static_te(system)
            poles, residues = te_frf_model(system, rig.modal_damping, moments).poles(0.0)
            if len(self._cache) > 256:
                self._cache.clear()
            self._cache[key] = LoadResponse(float(pinion_torque_nm), h_qs, mean_te, poles,
                                            residues[1])
        return self._cache[key]
