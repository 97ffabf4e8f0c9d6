"""Frequency-domain surrogate of the TE features: quasi-static harmonics times the mesh FRF.

For a parameter set the rig is rebuilt (`parameters.apply_parameters`) and, per load:

- the quasi-static TE over one mesh period (``DynamicSystem.quasi_static``, Eq. 4-5 without
  inertia) gives the harmonic amplitudes H_k,qs (k = 1..10) and the mean TE;
- the averaged-mesh linearised model gives the dynamic amplification H(f) of encoder TE over
  quasi-static TE (``gear_twin_sim.dynamics.frf``), so the k-th mesh harmonic at pinion speed
  f1 is predicted as H_k(f1) = H_k,qs |H(k Z1 f1)|;
- the peaks of |H| in a band are the TE-visible resonances, with their half-power damping.

It ignores the parametric (time-varying mesh) coupling between harmonics and the contact
non-linearity beyond the quasi-static load; docs/calibration.md gives its agreement with the
time-domain model.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.linalg import eigh

from gear_twin_sim.calibration.parameters import apply_parameters
from gear_twin_sim.dynamics.elements import THETA, node_dofs
from gear_twin_sim.dynamics.rig_model import RigModel, rig_model_from_dict
from gear_twin_sim.dynamics.system import DynamicSystem
from gear_twin_sim.mesh.model import MeshModel

HARMONIC_COUNT = 10
QS_POSITIONS = 64  # quasi-static positions per mesh period (harmonic 10 well resolved)


class ScaledMeshSystem(DynamicSystem):
    """A DynamicSystem whose mesh cells are ``rig.mesh_stiffness_scale`` times stiffer.

    The cells' linear compliance and the Lundberg coefficient are divided by the factor, so a
    cell carries about ``scale`` times the load at the same approach.
    """

    @property
    def coefficient(self) -> float:
        """Lundberg coefficient of the cell law, divided by the mesh stiffness scale."""
        return self._coefficient

    @coefficient.setter
    def coefficient(self, value: float) -> None:
        self._coefficient = float(value) / self.rig.mesh_stiffness_scale

    def cells(self, angles_rad: np.ndarray, out: Any = None) -> Any:
        """The packed cells with their compliance divided by the mesh stiffness scale."""
        history = super().cells(angles_rad, out)
        history.compliance[...] /= self.rig.mesh_stiffness_scale
        return history


def build_system(rig: RigModel, mesh: MeshModel, pinion_torque_nm: float) -> DynamicSystem:
    """The system of a rig, with the mesh stiffness scale honoured when it is not 1."""
    cls = ScaledMeshSystem if rig.mesh_stiffness_scale != 1.0 else DynamicSystem
    return cls(rig, mesh, pinion_torque_nm)


@dataclass(frozen=True)
class LoadResponse:
    """What the surrogate knows at one load for one parameter set.

    Attributes:
        pinion_torque_nm: the load.
        harmonics_qs_um: quasi-static mesh harmonics k = 1..10 (um on the pinion base circle).
        mean_te_um: quasi-static mean TE (um).
        modal: (frequency_hz, participation) of the encoder-TE response, see `response`.
    """

    pinion_torque_nm: float
    harmonics_qs_um: np.ndarray
    mean_te_um: float
    omega: np.ndarray
    zeta: np.ndarray
    participation: np.ndarray
    static: float
    extra: dict[str, Any] = field(default_factory=dict)

    def response(self, frequencies_hz: np.ndarray | Sequence[float]) -> np.ndarray:
        """Complex encoder TE per unit quasi-static TE at these frequencies (1 at 0 Hz)."""
        w = 2.0 * np.pi * np.asarray(frequencies_hz, dtype=float)[..., None]
        den = self.omega**2 - w**2 + 2j * self.zeta * self.omega * w
        return (self.participation / den).sum(axis=-1) / self.static

    def harmonics_um(self, pinion_speed_hz: float, pinion_teeth: int) -> np.ndarray:
        """Predicted dynamic mesh harmonics H_k = H_k,qs |H(k Z1 f1)| (um)."""
        k = np.arange(1, self.harmonics_qs_um.size + 1)
        return self.harmonics_qs_um * np.abs(self.response(k * pinion_teeth * pinion_speed_hz))

    def peaks(self, low_hz: float, high_hz: float, points: int = 1500) -> list[dict[str, Any]]:
        """Resonance peaks of |H| between two frequencies, with half-power damping ratios."""
        freqs = np.geomspace(max(low_hz, 1.0), high_hz, points)
        return frf_peaks(freqs, np.abs(self.response(freqs)))


def frf_peaks(frequencies_hz: np.ndarray, amplitude: np.ndarray) -> list[dict[str, Any]]:
    """Interior peaks of an FRF magnitude with half-power damping (``dynamics.frf`` if present)."""
    try:
        from gear_twin_sim.dynamics.frf import frf_peaks as peaks
    except ImportError:  # the module lands with the frequency-response command
        peaks = _half_power_peaks
    return list(peaks(np.asarray(frequencies_hz), np.asarray(amplitude)))


def _half_power_peaks(f: np.ndarray, a: np.ndarray) -> list[dict[str, Any]]:
    out = []
    for i in np.flatnonzero((a[1:-1] > a[:-2]) & (a[1:-1] >= a[2:])) + 1:
        half = a[i] / np.sqrt(2.0)
        lo = i
        while lo > 0 and a[lo] > half:
            lo -= 1
        hi = i
        while hi < a.size - 1 and a[hi] > half:
            hi += 1
        zeta = None
        if a[lo] <= half and a[hi] <= half:
            zeta = float((f[hi] - f[lo]) / (2.0 * f[i]))
        out.append({'frequency_hz': float(f[i]), 'amplification': float(a[i]),
                    'damping_ratio': zeta})
    return out


def quasi_static_te(system: DynamicSystem, positions: int = QS_POSITIONS,
                    count: int = HARMONIC_COUNT) -> tuple[np.ndarray, float, np.ndarray]:
    """Quasi-static harmonics (um), mean TE (um) and mean mesh moments over one mesh period."""
    angles = np.arange(positions) * system.mesh.mesh_period_rad / positions
    qs = system.quasi_static(angles)
    rb1 = float(system.mesh.geometry.base_radius_m[0])
    te_um = qs.te_rad * rb1 * 1e6
    spectrum = 2.0 * np.abs(np.fft.rfft(te_um - te_um.mean())) / positions
    return spectrum[1:count + 1].copy(), float(te_um.mean()), qs.mesh_moments.mean(axis=0)


def modal_response(system: DynamicSystem, moments: np.ndarray,
                   zeta: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Modal form of the encoder-TE response of the averaged-mesh model.

    M x'' + C x' + K_bar x = U G e0 e(t), K_bar = K_c + U G U^T, C the pseudo-modal damping of
    (K_bar, M) with one factor (as the time-domain model builds it): with mass-normalised
    modes phi_p the encoder TE c^T x is sum_p (c^T phi_p)(phi_p^T b) / (w_p^2 - w^2 + 2 i
    zeta w_p w); it is divided by the gear-body TE at 0 Hz.

    Returns:
        omega (rad/s), zeta per mode, participation (c^T phi)(phi^T b) per mode, static TE.
    """
    k_mesh = system.mesh_stiffness_matrix(moments)
    k_bar = system.stiffness + k_mesh
    w2, phi = eigh(k_bar, system.mass)
    omega = np.sqrt(np.clip(w2, 0.0, None))
    load = system.basis @ moments[:, 0]
    c_enc = np.zeros(system.assembly.n_dofs)
    c_enc[node_dofs(system.rig.pinion_encoder_node)[THETA]] = 1.0
    c_enc[node_dofs(system.rig.gear_encoder_node)[THETA]] = system.ratio
    c_body = np.zeros_like(c_enc)
    c_body[system.output_dofs[0]] = 1.0
    c_body[system.output_dofs[1]] = system.ratio
    static = float(c_body @ np.linalg.solve(k_bar, load))
    participation = (c_enc @ phi) * (phi.T @ load)
    return omega, np.full(omega.shape, float(zeta)), participation, static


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
            omega, zeta, part, static = modal_response(system, moments, rig.modal_damping)
            if len(self._cache) > 256:
                self._cache.clear()
            self._cache[key] = LoadResponse(float(pinion_torque_nm), h_qs, mean_te, omega,
                                            zeta, part, static)
        return self._cache[key]
