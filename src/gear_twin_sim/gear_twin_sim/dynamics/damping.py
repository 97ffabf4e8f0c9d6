"""Pseudo-modal viscous damping (paper Sec. 2.4, Abousleiman & Velex 2006)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.linalg import eigh

from gear_twin_sim.dynamics.errors import ModelError


def modal_damping_matrix(
    mass: np.ndarray, stiffness: np.ndarray, zeta: float | Sequence[float] = 0.1,
) -> np.ndarray:
    """Return C = M Phi diag(2 zeta_p w_p) Phi^T M from the modes of (K_bar, M).

    K_bar is the system at rest with averaged mesh stiffness; Phi are its mass-normalised
    modes, so that Phi^T C Phi = diag(2 zeta_p w_p): every retained mode gets its factor.

    Args:
        mass: M.
        stiffness: K_bar = K_c + <K_mesh>.
        zeta: one modal damping factor for all modes (the paper's 0.1), or one per mode in
            ascending frequency.

    Returns:
        The damping matrix (symmetric).

    Raises:
        ModelError: a factor is negative or not finite, or the count does not match the modes.
    """
    w2, phi = eigh(stiffness, mass)
    omega = np.sqrt(np.clip(w2, 0.0, None))
    factors = np.broadcast_to(np.asarray(zeta, dtype=float), omega.shape) if np.ndim(zeta) == 0 \
        else np.asarray(zeta, dtype=float)
    if factors.shape != omega.shape:
        raise ModelError(f'need {omega.size} modal damping factors, got {factors.size}')
    if not np.all(np.isfinite(factors)) or np.any(factors < 0.0):
        raise ModelError('modal damping factors must be finite and >= 0')
    mp = mass @ phi
    c = (mp * (2.0 * factors * omega)) @ mp.T
    return 0.5 * (c + c.T)
