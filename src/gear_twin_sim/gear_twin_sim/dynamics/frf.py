"""Dynamic amplification of TE: the averaged-mesh, linearised model against frequency.

The model of Eq. 3 with the mesh stiffness averaged over a mesh period (K_bar = K_c + U G_bar
U^T, as the modal damping and ``modal.modal_analysis`` use it), the pseudo-modal damping C and
the gyroscopic matrix at the pinion speed Omega1:

    M x'' + (C + Omega1 G1) x' + K_bar x = U G_bar e0 e(t)

The right-hand side is the mesh force of a displacement excitation: each cell's force is
k_ij l_ij (c_ij . p - e) for a separation e uniform over the contact (Eq. 1 and 5 with
e_ij = e), i.e. U sum_ij k_ij l_ij c_ij e = U G_bar e0 e with e0 = {1, 0, 0}. The excitation
is scaled so that its static response has a gear-body TE (theta2 + Z2/Z1 theta5) of one: a
quasi-static TE of unit amplitude. ``te_frf`` returns the encoder TE
(theta3 + Z2/Z1 theta6) per unit quasi-static TE, which is 1 at 0 Hz (the free shaft ends
carry no static torque). docs/dynamic_model.md, "Frequency response (frf)".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import eig

from gear_twin_sim.dynamics.damping import modal_damping_matrix
from gear_twin_sim.dynamics.errors import ModelError
from gear_twin_sim.dynamics.modal import spinning_modes
from gear_twin_sim.dynamics.system import DynamicSystem

GEAR_BODY = 0
ENCODER = 1


@dataclass(frozen=True)
class TeFrfModel:
    """The linearised averaged-mesh model with its TE excitation and outputs.

    Attributes:
        mass: M (n x n).
        stiffness: K_bar = K_c + U G_bar U^T.
        damping: C.
        gyroscopic: G1 (force -Omega1 G1 x').
        load: nodal force per unit quasi-static TE (n).
        outputs: rows giving the gear-body TE and the encoder TE of x (2 x n), pinion rad.
    """

    mass: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    gyroscopic: np.ndarray
    load: np.ndarray
    outputs: np.ndarray

    def poles(self, pinion_speed_hz: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Return the eigenvalues (rad/s) and the residues of both outputs at one speed.

        The state-space form z' = A z + B e, y = D z with z = {x, x'} gives
        H(s) = sum_j r_j / (s - lambda_j), r_j = (D X)_j (X^-1 B)_j.

        Returns:
            (lambda (2n), residues (2, 2n)).
        """
        n = self.mass.shape[0]
        omega1 = 2.0 * np.pi * float(pinion_speed_hz)
        m_inv = np.linalg.inv(self.mass)
        a = np.zeros((2 * n, 2 * n))
        a[:n, n:] = np.eye(n)
        a[n:, :n] = -m_inv @ self.stiffness
        a[n:, n:] = -m_inv @ (self.damping + omega1 * self.gyroscopic)
        lam, vec = eig(a)
        b = np.concatenate([np.zeros(n), m_inv @ self.load])
        right = np.linalg.solve(vec, b)
        left = self.outputs @ vec[:n]
        return lam, left * right

    def response(self, frequencies_hz: np.ndarray, pinion_speed_hz: float = 0.0) -> np.ndarray:
        """Return the complex TE per unit quasi-static TE at each frequency (nf x 2).

        Column 0 is the gear-body TE, column 1 the encoder TE.
        """
        f = np.asarray(frequencies_hz, dtype=float)
        lam, res = self.poles(pinion_speed_hz)
        s = 2j * np.pi * f.reshape(-1)
        # einsum, not a complex matmul: zgemm's threads cost more than the sum on a busy machine
        h = np.einsum('fj,oj->fo', 1.0 / (s[:, None] - lam[None, :]), res)
        return h.reshape(*f.shape, 2)

    def direct_response(self, frequencies_hz: np.ndarray,
                        pinion_speed_hz: float = 0.0) -> np.ndarray:
        """Return ``response`` by solving (K_bar - w^2 M + i w (C + Omega1 G1)) x = load."""
        f = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
        w = 2.0 * np.pi * f[:, None, None]
        d = self.damping + 2.0 * np.pi * float(pinion_speed_hz) * self.gyroscopic
        z = self.stiffness[None] - w**2 * self.mass[None] + 1j * w * d[None]
        x = np.linalg.solve(z, np.broadcast_to(self.load, (f.size, self.load.size))[..., None])
        return x[..., 0] @ self.outputs.T


def te_frf_model(system: DynamicSystem, damping: np.ndarray | float | None = None,
                 mesh_moments: np.ndarray | None = None) -> TeFrfModel:
    """Return the linearised averaged-mesh model of ``system`` with its unit-TE excitation.

    Args:
        system: the assembled system (its load sets the averaged mesh stiffness).
        damping: C (n x n), or one modal damping factor, or None for the rig's
            ``modal_damping`` (C built as ``Simulation`` builds it).
        mesh_moments: the averaged G (default: ``system.mean_mesh_moments()``, the costly
            part: pass it when calling repeatedly at the same load).

    Raises:
        ModelError: the averaged mesh carries no load (no static TE to normalise by).
    """
    g = system.mean_mesh_moments() if mesh_moments is None else np.asarray(mesh_moments)
    k_bar = system.stiffness + system.mesh_stiffness_matrix(g)
    if damping is None:
        damping = system.rig.modal_damping
    if np.ndim(damping) == 0:
        c = modal_damping_matrix(system.mass, k_bar, float(damping))
    else:
        c = np.asarray(damping, dtype=float)
        if c.shape != k_bar.shape:
            raise ModelError(f'damping matrix must be {k_bar.shape}, got {c.shape}')
    n = k_bar.shape[0]
    outputs = np.zeros((2, n))
    dofs = system.output_dofs
    outputs[GEAR_BODY, dofs[0]] = 1.0
    outputs[GEAR_BODY, dofs[1]] = system.ratio
    outputs[ENCODER, dofs[2]] = 1.0
    outputs[ENCODER, dofs[3]] = system.ratio
    gyro = getattr(system, 'gyroscopic', None)
    gyro = np.zeros_like(k_bar) if gyro is None else np.asarray(gyro)
    return linearised_model(system.mass, k_bar, c, gyro, system.basis @ g[:, 0], outputs)


def linearised_model(mass: np.ndarray, stiffness: np.ndarray, damping: np.ndarray,
                     gyroscopic: np.ndarray, mesh_load: np.ndarray,
                     outputs: np.ndarray) -> TeFrfModel:
    """Return the model with its excitation scaled to a unit static TE of ``outputs[0]``.

    Args:
        mass: M.
        stiffness: K_bar.
        damping: C.
        gyroscopic: G1.
        mesh_load: nodal force per unit mesh displacement excitation, U G_bar e0.
        outputs: rows of the gear-body TE and the encoder TE.

    Raises:
        ModelError: the excitation has no static gear-body TE (an unloaded mesh).
    """
    static_te = float(outputs[GEAR_BODY] @ np.linalg.solve(stiffness, mesh_load))
    if not np.isfinite(static_te) or abs(static_te) < 1e-300:
        raise ModelError('the averaged mesh has no stiffness: no TE response (load stage 0?)')
    return TeFrfModel(mass, stiffness, damping, gyroscopic, mesh_load / static_te, outputs)


def te_frf(system: DynamicSystem, damping: np.ndarray | float | None,
           frequencies_hz: np.ndarray, pinion_speed_hz: float | None = None,
           mesh_moments: np.ndarray | None = None) -> np.ndarray:
    """Return the dynamic amplification of TE at the encoder nodes (complex, per frequency).

    Encoder TE / quasi-static TE of the averaged-mesh linearised model excited by a
    quasi-static TE of unit amplitude (module docstring); 1 at 0 Hz.

    Args:
        system: the assembled system.
        damping: C, a modal damping factor, or None for the rig's.
        frequencies_hz: frequencies (Hz), any shape.
        pinion_speed_hz: pinion speed for the gyroscopic terms (None or 0: at rest).
        mesh_moments: the averaged G (default: computed from ``system``).

    Returns:
        Complex amplification, the shape of ``frequencies_hz``.
    """
    model = te_frf_model(system, damping, mesh_moments)
    return model.response(frequencies_hz, pinion_speed_hz or 0.0)[..., ENCODER]


def _half_power_side(f: np.ndarray, a: np.ndarray, i: int, level: float,
                     step: int) -> float | None:
    """Return the frequency where ``a`` first falls to ``level`` walking from peak ``i``."""
    j = i
    while 0 <= j + step < a.size:
        if a[j + step] > a[j]:
            return None  # the next peak rises before the half-power level is reached
        if a[j + step] <= level:
            fa, fb, aa, ab = f[j], f[j + step], a[j], a[j + step]
            return float(fa + (level - aa) * (fb - fa) / (ab - aa))
        j += step
    return None


def frf_peaks(frequencies_hz: np.ndarray, amplitude: np.ndarray,
              min_prominence: float = 0.02) -> list[dict[str, float | None]]:
    """Return the peaks of an amplitude curve with their half-power damping estimates.

    A peak is an interior local maximum; its frequency and amplitude are refined by a parabola
    through the three samples around it. The half-power damping is
    zeta = (f2 - f1) / (2 f_peak) with f1, f2 where the amplitude falls to peak / sqrt(2)
    (linear interpolation); where a neighbouring peak rises first on one side, that side is
    mirrored (zeta = |f_side - f_peak| / f_peak); where neither side falls, None.

    Args:
        frequencies_hz: ascending frequencies (Hz).
        amplitude: |H| at them.
        min_prominence: drop peaks whose amplitude exceeds the higher of the two minima
            separating them from their neighbours by less than this fraction.

    Returns:
        [{frequency_hz, amplification, damping_ratio}] in ascending frequency.
    """
    f = np.asarray(frequencies_hz, dtype=float)
    a = np.asarray(amplitude, dtype=float)
    if f.ndim != 1 or f.shape != a.shape or f.size < 3:
        raise ModelError('frf_peaks needs two equal 1-D arrays of at least 3 values')
    if np.any(np.diff(f) <= 0):
        raise ModelError('frf_peaks needs ascending frequencies')
    inner = np.flatnonzero((a[1:-1] > a[:-2]) & (a[1:-1] >= a[2:])) + 1
    peaks = []
    for i in inner:
        before, after = inner[inner < i], inner[inner > i]
        left = a[(before[-1] if before.size else 0):i + 1].min()
        right = a[i:(after[0] if after.size else a.size - 1) + 1].min()
        if a[i] < (1.0 + min_prominence) * max(left, right):
            continue
        y0, y1, y2 = a[i - 1], a[i], a[i + 1]
        denom = y0 - 2.0 * y1 + y2
        shift = 0.5 * (y0 - y2) / denom if denom < 0 else 0.0
        step = f[i + 1] - f[i] if shift >= 0 else f[i] - f[i - 1]
        fp = float(f[i] + shift * step)
        ap = float(y1 - 0.25 * (y0 - y2) * shift)
        level = ap / np.sqrt(2.0)
        f1 = _half_power_side(f, a, i, level, -1)
        f2 = _half_power_side(f, a, i, level, +1)
        if f1 is not None and f2 is not None:
            zeta = (f2 - f1) / (2.0 * fp)
        elif f1 is not None or f2 is not None:
            zeta = abs((f1 if f1 is not None else f2) - fp) / fp
        else:
            zeta = None
        peaks.append({'frequency_hz': fp, 'amplification': ap, 'damping_ratio': zeta})
    return peaks



#: A peak names the mode dominating the response there only when that mode lies this close
#: (relative); farther, the peak is a shoulder between modes, no mode's own peak (null).
MODE_MATCH_TOLERANCE = 0.05
#: Relative step of the local grid each peak is refined on (the user's grid may be coarse);
#: much finer would resolve nothing more and let rounding make false maxima on a flat top.
REFINE_STEP = 2e-4
_REFINE_MAX_POINTS = 2001


def _refined_grid(f: np.ndarray, amplitude: np.ndarray) -> np.ndarray:
    """The grid ``f`` with a REFINE_STEP log grid added within two steps of each peak.

    The curve is exact at any frequency (pole expansion), so peaks found on a coarse grid are
    located and their half-power bands measured on the fine local grid, whatever the user's grid.
    Points closer than REFINE_STEP / 10 to the previous one are dropped.
    """
    inner = np.flatnonzero((amplitude[1:-1] > amplitude[:-2])
                           & (amplitude[1:-1] >= amplitude[2:])) + 1
    parts = [f]
    for i in inner:
        lo, hi = f[max(i - 2, 0)], f[min(i + 2, f.size - 1)]
        if lo <= 0:
            continue
        count = int(np.clip(np.ceil(np.log(hi / lo) / REFINE_STEP), 2, _REFINE_MAX_POINTS))
        parts.append(np.geomspace(lo, hi, count + 1))
    grid = np.unique(np.concatenate(parts))
    keep = np.concatenate(([True], np.diff(grid) > 0.1 * REFINE_STEP * grid[1:]))
    return grid[keep]


def frf_report(system: DynamicSystem, pinion_speed_hz: float, frequencies_hz: np.ndarray,
               damping: np.ndarray | float | None = None,
               mesh_moments: np.ndarray | None = None) -> dict[str, object]:
    """Return the encoder-TE amplification curve and its peaks, JSON-ready (`frf` command).

    The peaks are found on ``frequencies_hz`` and refined on a fine local grid around each
    (``_refined_grid``): their frequency, amplification and damping do not depend on the
    grid's density. Each peak also names the mode that dominates the response there (largest
    |r_j / (i w - lambda_j)| of the pole expansion): its frequency, eigenvalue damping ratio,
    mesh strain-energy share and whirl, all None when that mode is more than
    MODE_MATCH_TOLERANCE from the peak (a shoulder between modes). ``notes`` says when the
    grid is too coarse to show a peak's shape in the curve itself.

    Args:
        system: the assembled system.
        pinion_speed_hz: speed of the gyroscopic terms (Hz).
        frequencies_hz: ascending frequencies (Hz).
        damping: as ``te_frf_model``.
        mesh_moments: the averaged G (default: computed).
    """
    f = np.asarray(frequencies_hz, dtype=float)
    moments = system.mean_mesh_moments() if mesh_moments is None else mesh_moments
    model = te_frf_model(system, damping, moments)
    h = model.response(f, pinion_speed_hz)
    lam, residues = model.poles(pinion_speed_hz)
    modes = spinning_modes(system, pinion_speed_hz, damping=model.damping,
                           mesh_moments=moments)
    mode_lam = 2.0 * np.pi * (-modes.damping_ratio * modes.frequency_hz
                              + 1j * modes.damped_frequency_hz)
    whirl = modes.whirl()
    fine = _refined_grid(f, np.abs(h[:, ENCODER]))
    peaks = frf_peaks(fine, np.abs(model.response(fine, pinion_speed_hz)[:, ENCODER]))
    notes = []
    coarse = [p['frequency_hz'] for p in peaks if p['damping_ratio'] is not None
              and _local_step(f, p['frequency_hz']) > p['damping_ratio'] * p['frequency_hz']]
    if coarse:
        notes.append('the grid is coarser than half the half-power band at the peaks near '
                     + ', '.join(f'{x:.1f}' for x in coarse) + ' Hz: the curve does not show '
                     'their shape (the peaks are refined on a local grid; more --points)')
    for peak in peaks:
        s = 2j * np.pi * peak['frequency_hz']
        j = int(np.argmax(np.abs(residues[ENCODER] / (s - lam))))
        pole = lam[j] if lam[j].imag >= 0 else np.conj(lam[j])
        i = int(np.argmin(np.abs(mode_lam - pole)))
        near = abs(modes.frequency_hz[i] / peak['frequency_hz'] - 1.0) <= MODE_MATCH_TOLERANCE
        peak.update({'mode_frequency_hz': float(modes.frequency_hz[i]) if near else None,
                     'mode_damping_ratio': float(modes.damping_ratio[i]) if near else None,
                     'mesh_strain_energy_share': float(modes.mesh_share[i]) if near else None,
                     'whirl': whirl[i] if near else None})
    return {
        'pinion_speed_hz': float(pinion_speed_hz),
        'modal_damping': system.rig.modal_damping,
        'output': 'encoder TE (theta3 + Z2/Z1 theta6) / quasi-static gear-body TE',
        'frequency_hz': f.tolist(),
        'amplification': np.abs(h[:, ENCODER]).tolist(),
        'phase_rad': np.angle(h[:, ENCODER]).tolist(),
        'gear_body_amplification': np.abs(h[:, GEAR_BODY]).tolist(),
        'peaks': peaks,
        'notes': notes,
    }


def _local_step(f: np.ndarray, frequency_hz: float) -> float:
    """Spacing of the grid ``f`` at ``frequency_hz`` (the interval holding it)."""
    j = int(np.clip(np.searchsorted(f, frequency_hz), 1, f.size - 1))
    return float(f[j] - f[j - 1])
