"""Modal analysis of the averaged system: frequencies, shapes, strain-energy shares per element.

``modal_analysis`` solves the undamped problem at rest; ``spinning_modes`` the damped,
gyroscopic one at a pinion speed (state space), for Campbell diagrams.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import eig, eigh

from gear_twin_sim.dynamics.damping import modal_damping_matrix
from gear_twin_sim.dynamics.elements import DOFS_PER_NODE, PHI, PSI, V, W
from gear_twin_sim.dynamics.system import DynamicSystem

MESH_NAME = 'mesh'


@dataclass(frozen=True)
class Modes:
    """Modes of (K_bar, M), K_bar = K_c + <K_mesh>, in ascending frequency.

    Attributes:
        frequency_hz: natural frequencies (n).
        shapes: mass-normalised mode shapes (dofs x n).
        shares: element name -> modal strain-energy share per mode (n); 'mesh' is
            rho_p = Phi_p^T K_mesh Phi_p / Phi_p^T K_bar Phi_p (the modal strain-energy
            share the paper quotes in Sec. 4.2).
    """

    frequency_hz: np.ndarray
    shapes: np.ndarray
    shares: dict[str, np.ndarray]

    @property
    def mesh_share(self) -> np.ndarray:
        """Mesh strain-energy share of every mode."""
        return self.shares[MESH_NAME]

    def to_list(self, min_share: float = 0.0) -> list[dict[str, object]]:
        """Return the JSON-ready list {frequency_hz, mesh_strain_energy_share, shares}."""
        out = []
        for i, f in enumerate(self.frequency_hz):
            shares = {name: float(v[i]) for name, v in self.shares.items()
                      if v[i] >= min_share}
            out.append({'frequency_hz': float(f),
                        'mesh_strain_energy_share': float(self.mesh_share[i]),
                        'shares': shares})
        return out


def modal_analysis(system: DynamicSystem, mesh_moments: np.ndarray | None = None) -> Modes:
    """Return the modes of the system at rest with mesh stiffness averaged over a mesh period.

    Args:
        system: the assembled system (its torque sets the load of the averaged mesh).
        mesh_moments: the averaged G (default: ``system.mean_mesh_moments()``).

    Returns:
        Frequencies, shapes and the strain-energy share of every stiff element and the mesh;
        zero-frequency (rigid-body) modes get zero shares.
    """
    g = system.mean_mesh_moments() if mesh_moments is None else mesh_moments
    k_mesh = system.mesh_stiffness_matrix(g)
    k_bar = system.stiffness + k_mesh
    w2, phi = eigh(k_bar, system.mass)
    w2 = np.clip(w2, 0.0, None)
    total = np.einsum('ip,ij,jp->p', phi, k_bar, phi)
    scale = np.where(total > 1e-9 * max(float(total.max()), 1.0), 1.0 / np.where(
        total > 0, total, 1.0), 0.0)
    shares = {MESH_NAME: np.einsum('ip,ij,jp->p', phi, k_mesh, phi) * scale}
    assembly = system.assembly
    for name in assembly.stiff_element_names():
        k_e = assembly.element_stiffness(name)
        shares[name] = np.einsum('ip,ij,jp->p', phi, k_e, phi) * scale
    return Modes(np.sqrt(w2) / (2.0 * np.pi), phi, shares)


#: |whirl index| below which a mode is not labelled forward or backward (near-planar orbit)
WHIRL_MIN = 0.2


@dataclass(frozen=True)
class SpinningModes:
    """Modes of M x'' + (C + Omega1 G1) x' + K_bar x = 0 at one pinion speed, ascending.

    Attributes:
        pinion_speed_hz: the speed (Hz).
        frequency_hz: |lambda| / 2 pi (the undamped natural frequency at speed 0).
        damped_frequency_hz: Im lambda / 2 pi.
        damping_ratio: -Re lambda / |lambda|.
        whirl_index: +1 circular forward (with the shaft's own spin), -1 circular backward,
            0 planar or no lateral motion (see ``whirl_index``).
        mesh_share: modal strain-energy share of the mesh, Re(psi^H K_mesh psi) /
            Re(psi^H K_bar psi).
        shapes: complex displacement shapes (dofs x modes).
    """

    pinion_speed_hz: float
    frequency_hz: np.ndarray
    damped_frequency_hz: np.ndarray
    damping_ratio: np.ndarray
    whirl_index: np.ndarray
    mesh_share: np.ndarray
    shapes: np.ndarray

    def whirl(self) -> list[str | None]:
        """Return 'forward', 'backward' or None (planar, torsional or axial) per mode."""
        return [None if abs(h) < WHIRL_MIN else ('forward' if h > 0 else 'backward')
                for h in self.whirl_index]

    def to_list(self) -> list[dict[str, object]]:
        """Return the JSON-ready list of the modes."""
        return [{'frequency_hz': float(f), 'damped_frequency_hz': float(fd),
                 'damping_ratio': float(z), 'whirl': w, 'whirl_index': float(h),
                 'mesh_strain_energy_share': float(s)}
                for f, fd, z, w, h, s in zip(self.frequency_hz, self.damped_frequency_hz,
                                             self.damping_ratio, self.whirl(),
                                             self.whirl_index, self.mesh_share, strict=True)]


def whirl_index(shapes: np.ndarray, mass: np.ndarray, node_spin: dict[int, float]) -> np.ndarray:
    """Return the whirl direction of complex mode shapes relative to each shaft's spin.

    At a node, the orbit of (v, w) = Re({v, w} e^{i w t}) turns about +z when
    -2 Im(conj(v) w) / (|v|^2 + |w|^2) > 0 (+1 circular, 0 a line); the tilts (phi, psi) turn
    the same way. The index sums these with the mass-matrix diagonal as weight and the sign of
    each node's spin, so +1 is a circular forward whirl of every shaft.

    Args:
        shapes: complex shapes (dofs x modes) of eigenvalues with Im lambda > 0.
        mass: M (its diagonal weighs the nodes).
        node_spin: spin of each 1-based node per unit reference speed.
    """
    weight = np.diag(mass)
    num = np.zeros(shapes.shape[1])
    den = np.zeros(shapes.shape[1])
    for node, spin in node_spin.items():
        if spin == 0.0:
            continue
        base = DOFS_PER_NODE * (node - 1)
        for a, b in ((V, W), (PHI, PSI)):
            x, y = shapes[base + a], shapes[base + b]
            w = weight[base + a]
            num += w * np.sign(spin) * -2.0 * np.imag(np.conj(x) * y)
            den += w * (np.abs(x) ** 2 + np.abs(y) ** 2)
    total = np.real(np.einsum('ip,i,ip->p', np.conj(shapes), weight, shapes))
    # modes with little lateral motion (torsion, axial) get index 0
    lateral = den > 0.05 * total
    return np.where(lateral & (den > 0), num / np.where(den > 0, den, 1.0), 0.0)


def spinning_modes(system: DynamicSystem, pinion_speed_hz: float,
                   damping: np.ndarray | float | None = None,
                   mesh_moments: np.ndarray | None = None) -> SpinningModes:
    """Return the damped, gyroscopic modes of the averaged system at a pinion speed.

    Args:
        system: the assembled system.
        pinion_speed_hz: pinion speed F; the gyroscopic force is -2 pi F G1 x'.
        damping: C, a modal damping factor, or None for the rig's (as ``Simulation``); 0
            gives the undamped gyroscopic problem.
        mesh_moments: the averaged G (default: ``system.mean_mesh_moments()``).

    Returns:
        One mode per complex-conjugate pair (Im lambda > 0), ascending in |lambda|.
    """
    g = system.mean_mesh_moments() if mesh_moments is None else mesh_moments
    k_mesh = system.mesh_stiffness_matrix(g)
    k_bar = system.stiffness + k_mesh
    m = system.mass
    zeta = system.rig.modal_damping if damping is None else damping
    c = modal_damping_matrix(m, k_bar, float(zeta)) if np.ndim(zeta) == 0 else np.asarray(zeta)
    n = m.shape[0]
    m_inv = np.linalg.inv(m)
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -m_inv @ k_bar
    a[n:, n:] = -m_inv @ (c + 2.0 * np.pi * float(pinion_speed_hz) * system.gyroscopic)
    lam, vec = eig(a)
    keep = lam.imag > 1e-9 * np.maximum(np.abs(lam), 1.0)
    lam, shapes = lam[keep], vec[:n, keep]
    order = np.argsort(np.abs(lam))
    lam, shapes = lam[order], shapes[:, order]
    energy = np.real(np.einsum('ip,ij,jp->p', np.conj(shapes), k_bar, shapes))
    share = np.real(np.einsum('ip,ij,jp->p', np.conj(shapes), k_mesh, shapes)) / energy
    spin = system.assembly.node_spin or {i + 1: 1.0 for i in range(n // DOFS_PER_NODE)}
    return SpinningModes(float(pinion_speed_hz), np.abs(lam) / (2.0 * np.pi),
                         lam.imag / (2.0 * np.pi), -lam.real / np.abs(lam),
                         whirl_index(shapes, m, spin), share, shapes)
