"""The peak criterion's noise floor in a record too short for bins off the hunting grid.

A synthetic native spectrum of R = 9 pinion revolutions of 16/24 (3 hunting periods): Rayleigh
noise of known scale plus gear-order lines (every z1 / z2 = 2/3 order, 6 native bins) with the
line shape of the periodic Blackman window (0.42 - 0.5 cos + 0.08 cos 2: the DFT of a sinusoid
on a bin is 0.42 there, 0.25 one bin away, 0.04 two bins away and 0 beyond).
"""

from __future__ import annotations

import numpy as np
import pytest

from gear_diagnostics.peaks import find_peaks, noise_floor

R, H = 9, 3  # pinion revolutions in the record, per hunting period (16/24)
TEETH = (16, 24)
#: periodic Blackman line shape, bins -2..2, relative to the line's own bin
SHAPE = np.array([0.04, 0.25, 0.42, 0.25, 0.04]) / 0.42


def _spectrum(line: float, sigma: float, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    a = rng.rayleigh(sigma, 6 * 16 * R)
    for centre in range(0, a.size, 6):  # gear-order lines: every 6 native bins
        for offset, weight in zip(range(-2, 3), SHAPE, strict=True):
            if 0 <= centre + offset < a.size:
                a[centre + offset] += weight * line
    return a


def test_a_short_record_takes_its_floor_off_the_shaft_order_lines():
    sigma, line = 1e-3, 0.05
    a = _spectrum(line, sigma)
    band = (4 * 16 * R, 5 * 16 * R)  # mesh harmonics 4..5 in native bins
    off = noise_floor(a, R, band, H, reference=0.0, teeth=TEETH)
    # the median of Rayleigh(sigma) is sigma sqrt(2 ln 2) = 1.1774 sigma
    assert off == pytest.approx(1.1774 * sigma, rel=0.35)
    # over all bins the skirts lift the median to a sizeable fraction of the line itself
    every = noise_floor(a, R, band, H, reference=0.0)
    assert every > 0.1 * line
    # the 23 gear lines between two mesh harmonics (one every 2/3 order) are found with the
    # floor off the lines, and none with the floor over all bins
    found = find_peaks(a, R, (4 * 16, 5 * 16), H, reference=line, teeth=TEETH)
    assert len(found.between(4 * 16, 5 * 16)) == 23
    assert len(find_peaks(a, R, (4 * 16, 5 * 16), H, reference=line).between(64, 80)) == 0
