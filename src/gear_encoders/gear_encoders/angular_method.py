"""The angular method (paper Sec. 3.3, Eq. 6): gear angle sampled at the pinion edge times.

TE(i) = i dtheta1 - (Z2 / Z1) theta2(i), theta2 interpolated between the gear edges around
pinion edge i. Everything is computed per sample from integers (line numbers, unwrapped counts),
so the value of a sample does not depend on which other samples are computed with it: this is
what makes the streaming reconstruction bit-identical to the batch one.

Exactness: with a / b = Z2 N1 / (Z1 N2) in lowest terms,
TE(i) = 2 pi / (N1 b) * (i b - a g_j - a frac), where g_j is the gear line before the pinion edge
and frac the interpolated fraction of the next gear interval; the integer part i b - a g_j is
formed in int64, so the large line counts cancel exactly and only frac carries rounding.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import gcd

import numpy as np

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


def bracket(pinion_ticks: np.ndarray, gear_ticks: np.ndarray) -> np.ndarray:
    """Index j of the last gear edge at or before each pinion edge (-1 if none).

    Args:
        pinion_ticks: unwrapped pinion edge counts (int64, increasing).
        gear_ticks: unwrapped gear edge counts on the same time base (int64, increasing).

    Returns:
        int64 indices into gear_ticks.
    """
    return np.searchsorted(gear_ticks, pinion_ticks, side='right').astype(np.int64) - 1


def linear_fraction(
    pinion_ticks: np.ndarray,
    gear_ticks: np.ndarray,
    gear_lines: np.ndarray,
    gear_flags: np.ndarray,
    j: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Linear interpolation of the gear line count at pinion edge times (the paper's Eq. 6 choice).

    Args:
        pinion_ticks: pinion edge counts.
        gear_ticks: gear edge counts.
        gear_lines: gear line numbers.
        gear_flags: gear edge flags.
        j: bracket indices, with 0 <= j and j + 1 < len(gear_ticks).

    Returns:
        (frac in [0, 1) of the gear interval j, valid: the interval is one line and unsuspected).
    """
    t0 = gear_ticks[j]
    frac = (pinion_ticks - t0) / (gear_ticks[j + 1] - t0)
    valid = ((gear_lines[j + 1] - gear_lines[j]) == 1) & (
        ((gear_flags[j] | gear_flags[j + 1]) & FLAG_SUSPECT) == 0
    )
    return frac, valid


def cubic_fraction(
    pinion_ticks: np.ndarray,
    gear_ticks: np.ndarray,
    gear_lines: np.ndarray,
    gear_flags: np.ndarray,
    j: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Cubic (4-point Lagrange) interpolation of the gear line count (beyond the paper).

    The gear angle is known at its edges j-1 .. j+2 as line numbers at their times; the cubic
    through them follows the curvature that linear interpolation flattens, which is what
    attenuates the higher mesh harmonics.

    Args:
        pinion_ticks: pinion edge counts.
        gear_ticks: gear edge counts.
        gear_lines: gear line numbers.
        gear_flags: gear edge flags.
        j: bracket indices, with 1 <= j and j + 2 < len(gear_ticks).

    Returns:
        (frac: gear line count minus gear_lines[j] at the pinion edge, valid: the four edges are
        consecutive lines and unsuspected).
    """
    t0 = gear_ticks[j]
    x = (pinion_ticks - t0).astype(np.float64)
    xm = (gear_ticks[j - 1] - t0).astype(np.float64)
    x1 = (gear_ticks[j + 1] - t0).astype(np.float64)
    x2 = (gear_ticks[j + 2] - t0).astype(np.float64)
    # Lagrange basis at nodes xm, 0, x1, x2 with values -1, 0, 1, 2 (consecutive lines).
    lm = x * (x - x1) * (x - x2) / (xm * (xm - x1) * (xm - x2))
    l1 = x * (x - xm) * (x - x2) / (x1 * (x1 - xm) * (x1 - x2))
    l2 = x * (x - xm) * (x - x1) / (x2 * (x2 - xm) * (x2 - x1))
    frac = -lm + l1 + 2.0 * l2
    lines_ok = (gear_lines[j + 2] - gear_lines[j - 1]) == 3
    flags = gear_flags[j - 1] | gear_flags[j] | gear_flags[j + 1] | gear_flags[j + 2]
    return frac, lines_ok & ((flags & FLAG_SUSPECT) == 0)


def te_units(pinion_lines: np.ndarray, gear_lines_at: np.ndarray, ratio: LineRatio) -> np.ndarray:
    """Integer part of Eq. 6 in line units, i b - a g_j (int64, exact).

    Args:
        pinion_lines: pinion line numbers i.
        gear_lines_at: gear line number g_j of the bracketing gear edge.
        ratio: the Eq. 6 line ratio.

    Returns:
        int64 array.
    """
    return pinion_lines * ratio.b - ratio.a * gear_lines_at


def te_rad(
    units: np.ndarray, frac: np.ndarray, units0: int, frac0: float, ratio: LineRatio
) -> np.ndarray:
    """Eq. 6 TE in pinion rad with the offset of a reference sample removed.

    Args:
        units: te_units of each sample.
        frac: interpolated gear fraction of each sample.
        units0: te_units of the reference sample.
        frac0: frac of the reference sample.
        ratio: the Eq. 6 line ratio.

    Returns:
        TE (rad), zero at the reference sample.
    """
    return ((units - units0).astype(np.float64) - ratio.a * (frac - frac0)) * ratio.rad_per_unit
