"""Synthetic TE records whose spectra are known in closed form (no simulator involved)."""

from __future__ import annotations

import numpy as np

from gear_msgs_py.messages import TeBatch
from gear_msgs_py.rig_config import RigConfig

CONFIG = RigConfig.fzg_default()
Z1, Z2 = 16, 24
N1 = 2500
F_R1 = 30.0
HUNT = 3
# Mesh harmonic amplitudes, rad: a quasi-static-like TE with H5 standing out (paper Sec. 4.2).
MESH_AMPLITUDES = np.array([3.0, 1.2, 0.6, 0.35, 1.1, 0.3, 0.15, 0.1, 0.06, 0.04]) * 1e-4
MESH_PHASES = np.linspace(0.3, 2.9, 10)


def edges(revs: int, first_index: int = 0) -> np.ndarray:
    """Pinion edge indices of ``revs`` pinion revolutions from ``first_index``."""
    return np.arange(first_index, first_index + revs * N1, dtype=np.int64)


def mesh_te(edge_index: np.ndarray, amplitudes=MESH_AMPLITUDES, phases=MESH_PHASES) -> np.ndarray:
    """Sum of mesh harmonics A_k cos(k Z1 theta + phi_k), theta the pinion angle."""
    theta = edge_index * (2 * np.pi / N1)
    k = np.arange(1, len(amplitudes) + 1)
    return np.cos(np.outer(theta, k * Z1) + phases) @ amplitudes


# Tooth k of a wheel is at the pitch point when that shaft is at k x 2 pi / Z (simulator's
# numbering); a defect step starts ``start`` pitches after that angle (negative: before).
DEFECT_START, DEFECT_WIDTH = -0.15, 0.3


def pinion_pulse_samples(tooth: int, start=DEFECT_START, width=DEFECT_WIDTH) -> tuple[int, int]:
    """First sample (mod N1) and length of a pulse on pinion tooth ``tooth`` (pitch fractions)."""
    pitch = N1 / Z1
    return round((tooth + start) * pitch) % N1, round(width * pitch)


def pinion_tooth_defect(edge_index, tooth, depth, start=DEFECT_START, width=DEFECT_WIDTH):
    """TE step of ``depth`` rad during part of one pinion tooth's mesh, once per pinion rev."""
    n0, length = pinion_pulse_samples(tooth, start, width)
    return np.where(np.mod(edge_index - n0, N1) < length, depth, 0.0)


def gear_tooth_defect(edge_index, tooth, depth, start=DEFECT_START, width=DEFECT_WIDTH):
    """TE step during part of one gear tooth's mesh, once per gear revolution."""
    per_gear_rev = N1 * Z2 // Z1  # pinion edges per gear revolution
    pitch = per_gear_rev / Z2
    n0, length = round((tooth + start) * pitch) % per_gear_rev, round(width * pitch)
    return np.where(np.mod(edge_index - n0, per_gear_rev) < length, depth, 0.0)


def pulse_line(order_bins: np.ndarray, n0: int, length: int, period: int, depth: float):
    """One-sided complex line amplitude (2/P) sum_n x_n e^{-2 pi i m n / P} of a sampled pulse.

    Closed-form geometric series over the pulse's ``length`` samples starting at ``n0`` of a
    ``period``-sample revolution; ``order_bins`` = m, the harmonic number of that revolution.
    """
    m = np.asarray(order_bins, dtype=float)
    z = np.exp(-2j * np.pi * m / period)
    with np.errstate(invalid='ignore', divide='ignore'):
        series = np.where(np.isclose(z, 1.0), length, (1 - z**length) / (1 - z))
    return (2 * depth / period) * z**n0 * series


def batch(te_rad: np.ndarray, edge_index: np.ndarray, f_r1: float = F_R1) -> TeBatch:
    """TeBatch at constant speed f_r1 (time from the first edge)."""
    time_s = (edge_index - edge_index[0]) / (N1 * f_r1)
    return TeBatch(edge_index=edge_index, time_s=time_s, te_rad=te_rad)


def encoder_eccentricity(edge_index, pinion_rad=3e-4, gear_rad=3e-4, phases=(0.7, 2.1)):
    """TE of disk eccentricity on both encoders: e/R once per revolution of each shaft (Eq. 6).

    The gear's angle error enters Eq. 6 multiplied by Z2 / Z1.
    """
    theta = edge_index * (2 * np.pi / N1)
    psi = theta * Z1 / Z2
    return pinion_rad * np.sin(theta + phases[0]) - (Z2 / Z1) * gear_rad * np.sin(psi + phases[1])


def graduation_errors(edge_index, sigma_rad=1e-5, seed=7):
    """TE of random line-position errors fixed to each disk (N1 pinion, 2500 gear lines).

    The pinion error of line i mod N1 enters directly; the gear's, linearly interpolated at the
    pinion edge's gear angle as Eq. 6 does, enters times Z2 / Z1.
    """
    rng = np.random.default_rng(seed)
    pinion_lines = rng.normal(0.0, sigma_rad, N1)
    gear_lines = rng.normal(0.0, sigma_rad, 2500)
    gear_position = np.mod(edge_index * (Z1 / Z2) * 2500 / N1, 2500)  # in gear line pitches
    lower = np.floor(gear_position).astype(np.int64)
    frac = gear_position - lower
    gear_error = (1 - frac) * gear_lines[lower % 2500] + frac * gear_lines[(lower + 1) % 2500]
    return pinion_lines[np.mod(edge_index, N1)] - (Z2 / Z1) * gear_error


def white_noise(size, rms_signal, snr_db, seed=0):
    """Gaussian noise whose rms is rms_signal / 10^(snr_db / 20)."""
    return np.random.default_rng(seed).normal(0.0, rms_signal / 10 ** (snr_db / 20), size)
