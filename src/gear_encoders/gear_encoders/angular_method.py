"""The angular method (paper Sec. 3.3, Eq. 6): gear angle sampled at the pinion edge times.

TE(i) = i dtheta1 - (Z2 / Z1) theta2(i), theta2 interpolated between the gear edges around
pinion edge i. Everything is computed per sample from integers (line numbers, unwrapped counts),
so the value of a sample does not depend on which other samples are computed with it: this is
what makes the streaming reconstruction bit-identical to the batch one. The per-sample loop is
compiled (numba), one pass over the pinion edges with a merge walk over the gear edges.

Exactness: with a / b = Z2 N1 / (Z1 N2) in lowest terms,
TE(i) = 2 pi / (N1 b) * (i b - a g_j - a frac), where g_j is the gear line before the pinion edge
and frac the interpolated fraction of the next gear interval; the integer part i b - a g_j is
formed in int64, so the large line counts cancel exactly and only frac carries rounding.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import gcd

import numpy as np
from numba import njit

from gear_encoders.edge_checks import FLAG_SUSPECT

LINEAR = 'linear'
CUBIC = 'cubic'
INTERPOLATIONS = (LINEAR, CUBIC)


@dataclass(frozen=True)
class LineRatio:
    """The Eq. 6 speed ratio in line units, a / b = (Z2 / Z1) (N1 / N2) in lowest terms.

    Attributes:
        a: numerator.
        b: denominator.
        rad_per_unit: 2 pi / (N1 b), the TE in rad of one unit of i b - a (g + frac).
    """

    a: int
    b: int
    rad_per_unit: float

    @classmethod
    def of(cls, pinion_teeth: int, gear_teeth: int, pinion_ppr: int, gear_ppr: int) -> LineRatio:
        """Build from tooth numbers and pulses per revolution.

        Args:
            pinion_teeth: Z1.
            gear_teeth: Z2.
            pinion_ppr: N1, pinion encoder pulses per revolution.
            gear_ppr: N2, gear encoder pulses per revolution.

        Returns:
            The ratio.
        """
        a = int(gear_teeth) * int(pinion_ppr)
        b = int(pinion_teeth) * int(gear_ppr)
        g = gcd(a, b)
        return cls(a // g, b // g, 2.0 * np.pi / (int(pinion_ppr) * (b // g)))


@njit(cache=True, inline='always')
def linear_fraction(
    tp: int, g_ticks: np.ndarray, g_lines: np.ndarray, g_flags: np.ndarray, j: int
) -> tuple[float, bool]:
    """Gear line count minus g_lines[j] at pinion count tp, linear (the paper's Eq. 6 choice).

    Returns (frac, valid): valid when the interval j, j+1 is one line and neither edge is suspect.
    """
    t0 = g_ticks[j]
    frac = (tp - t0) / (g_ticks[j + 1] - t0)
    flags = g_flags[j] | g_flags[j + 1]
    valid = (g_lines[j + 1] - g_lines[j] == 1) and (flags & FLAG_SUSPECT) == 0
    return frac, valid


@njit(cache=True, inline='always')
def cubic_weights(
    tp: int, g_ticks: np.ndarray, g_lines: np.ndarray, g_flags: np.ndarray, j: int
) -> tuple[float, float, float, float, bool]:
    """4-point Lagrange weights of the gear edges j-1 .. j+2 at pinion count tp (beyond the paper).

    The cubic through the gear edges j-1 .. j+2 (values -1, 0, 1, 2 lines at their times)
    follows the curvature that linear interpolation flattens, which is what attenuates the
    higher mesh harmonics. Returns (w_m1, w_0, w_1, w_2, valid): valid when the four edges are
    consecutive lines and none is suspect; the gear line count minus g_lines[j] is
    -w_m1 + w_1 + 2 w_2.
    """
    t0 = g_ticks[j]
    x = float(tp - t0)
    xm = float(g_ticks[j - 1] - t0)
    x1 = float(g_ticks[j + 1] - t0)
    x2 = float(g_ticks[j + 2] - t0)
    wm = x * (x - x1) * (x - x2) / (xm * (xm - x1) * (xm - x2))
    w0 = (x - xm) * (x - x1) * (x - x2) / (-xm * -x1 * -x2)
    w1 = x * (x - xm) * (x - x2) / (x1 * (x1 - xm) * (x1 - x2))
    w2 = x * (x - xm) * (x - x1) / (x2 * (x2 - xm) * (x2 - x1))
    flags = g_flags[j - 1] | g_flags[j] | g_flags[j + 1] | g_flags[j + 2]
    valid = (g_lines[j + 2] - g_lines[j - 1] == 3) and (flags & FLAG_SUSPECT) == 0
    return wm, w0, w1, w2, valid


@njit(cache=True)
def sample_pinion_edges(
    p_ticks: np.ndarray, p_lines: np.ndarray, p_flags: np.ndarray,
    g_ticks: np.ndarray, g_lines: np.ndarray, g_flags: np.ndarray,
    cubic: bool, a: int, b: int, rad_per_unit: float, first_tick: int, frequency_hz: float,
    reference: np.ndarray, reference_q: np.ndarray,
    calibrated: bool, p_error: np.ndarray, p_phase: int, g_error: np.ndarray, g_phase: int,
    out_index: np.ndarray, out_time: np.ndarray, out_te: np.ndarray, out_excluded: np.ndarray,
) -> tuple[int, int, int, int]:
    """Evaluate Eq. 6 at every pinion edge whose gear neighbourhood is known.

    Pinion edge i at count tp: j is the last gear edge at or before tp; the sample needs gear
    edges j .. j+1 (linear) or j-1 .. j+2 (cubic). Samples run in order and stop at the first
    one whose later gear edges have not arrived; a sample missing an earlier gear edge (stream
    start) or with an invalid neighbourhood or a suspect pinion edge is excluded.
    In line units TE = (i b - a g_j) - q, q = a frac - b eps1(i), where frac is the gear
    line count past g_j (calibrated: each gear line at its learnt position, eps in lines,
    line l of the stream being line (l + phase) mod N of the calibration). The first valid
    sample ever fixes the offset: reference = [set, units0], reference_q = [q0].

    Returns (samples consumed, valid samples written, excluded written, j of the last consumed).
    """
    behind = 1 if cubic else 0
    ahead = 2 if cubic else 1
    ng = g_ticks.size
    n1 = p_error.size
    n2 = g_error.size
    j = -1
    n_valid = 0
    n_excluded = 0
    consumed = 0
    j_last = -1
    for i in range(p_ticks.size):
        tp = p_ticks[i]
        while j + 1 < ng and g_ticks[j + 1] <= tp:
            j += 1
        if j + ahead >= ng:
            break
        consumed = i + 1
        j_last = j
        valid = False
        frac = 0.0
        if j >= behind and cubic:
            wm, w0, w1, w2, valid = cubic_weights(tp, g_ticks, g_lines, g_flags, j)
            frac = -wm + w1 + 2.0 * w2
            if calibrated:
                frac += (wm * g_error[(g_lines[j - 1] + g_phase) % n2]
                         + w0 * g_error[(g_lines[j] + g_phase) % n2]
                         + w1 * g_error[(g_lines[j + 1] + g_phase) % n2]
                         + w2 * g_error[(g_lines[j + 2] + g_phase) % n2])
        elif j >= behind:
            frac, valid = linear_fraction(tp, g_ticks, g_lines, g_flags, j)
            if calibrated:
                frac += ((1.0 - frac) * g_error[(g_lines[j] + g_phase) % n2]
                         + frac * g_error[(g_lines[j + 1] + g_phase) % n2])
        valid = valid and (p_flags[i] & FLAG_SUSPECT) == 0
        if not valid:
            out_excluded[n_excluded] = p_lines[i]
            n_excluded += 1
            continue
        units = p_lines[i] * b - a * g_lines[j]
        q = a * frac
        if calibrated:
            q -= b * p_error[(p_lines[i] + p_phase) % n1]
        if reference[0] == 0:
            reference[0] = 1
            reference[1] = units
            reference_q[0] = q
        out_index[n_valid] = p_lines[i]
        out_time[n_valid] = (tp - first_tick) / frequency_hz
        out_te[n_valid] = (float(units - reference[1]) - (q - reference_q[0])) * rad_per_unit
        n_valid += 1
    return consumed, n_valid, n_excluded, j_last
