import itertools

import numpy as np
import pytest
from diag_signals import (
    CONFIG,
    MESH_AMPLITUDES,
    MESH_PHASES,
    N1,
    Z1,
    batch,
    edges,
    mesh_te,
    pinion_pulse_samples,
    pinion_tooth_defect,
    pulse_line,
)

from gear_diagnostics.analysis import analyze_te
from gear_diagnostics.esd import mean_esd_grid

TOOTH = 5


def closed_form_lines(depth: float) -> np.ndarray:
    """|line| at pinion orders 1..N1/2 - 1 of mesh harmonics plus a sampled one-tooth step."""
    n0, length = pinion_pulse_samples(TOOTH)
    lines = pulse_line(np.arange(1, N1 // 2), n0, length, N1, depth)
    lines[np.arange(1, 11) * Z1 - 1] += MESH_AMPLITUDES * np.exp(1j * MESH_PHASES)
    return np.abs(lines)


def analyse(depth: float):
    e = edges(30)
    return analyze_te(batch(mesh_te(e) + pinion_tooth_defect(e, TOOTH, depth), e), CONFIG)


@pytest.mark.parametrize('depth', [0.0, 1e-4, 3e-4])
def test_both_esd_variants_equal_their_closed_form_values_within_one_percent(depth):
    result = analyse(depth)
    lines = closed_form_lines(depth)
    band = lines[4 * Z1 - 1 : 6 * Z1]  # integer orders 64..96; the 64 third-order lines are 0
    grid_lines = 3 * (6 - 4) * Z1 + 1  # hunting grid f_r1 / 3 on [4 Fm, 6 Fm]: 97 lines
    top = lines.max()
    assert result.mean_esd_abs == pytest.approx(np.sum(band**2) / grid_lines, rel=1e-2)
    assert result.mean_esd == pytest.approx(np.sum(band**2) / grid_lines / top**2, rel=1e-2)
    present = band[band > 1e-9 * top]  # every non-zero line is a peak
    assert result.mean_esd_peaks == pytest.approx(np.mean(present**2) / top**2, rel=1e-2)
    assert len(result.esd_peaks) == len(present)


def test_fixed_grid_mean_esd_rises_monotonically_with_defect_depth():
    # Band mesh harmonics removed, so the defect's own lines at 4-6 Fm cannot beat against
    # them: every line of the band then grows with the depth, and so must the mean.
    amplitudes = MESH_AMPLITUDES.copy()
    amplitudes[3:6] = 0.0
    e = edges(30)
    values = []
    for depth in (0.0, 2e-5, 5e-5, 1e-4, 2e-4, 4e-4):
        te = mesh_te(e, amplitudes) + pinion_tooth_defect(e, TOOTH, depth)
        values.append(analyze_te(batch(te, e), CONFIG).mean_esd)
    assert values[0] < 1e-20  # rounding only
    assert all(b > a for a, b in itertools.pairwise(values))


def test_defect_lines_on_the_mesh_harmonics_add_as_complex_numbers_and_can_lower_the_esd():
    # The step's per-tooth mean lands on k Fm in antiphase with these mesh harmonics: the
    # band energy falls by more than the sidebands add (closed form), as the ESD reports.
    clean, pitted = analyse(0.0), analyse(1e-4)
    lines = closed_form_lines(1e-4)
    expected = np.sum(lines[4 * Z1 - 1 : 6 * Z1] ** 2) / 97
    assert expected < clean.mean_esd_abs
    assert pitted.mean_esd_abs == pytest.approx(expected, rel=1e-2)


def test_peak_mean_esd_falls_when_small_sidebands_appear_in_a_clean_band():
    # Eq. 7 taken literally: N jumps from 3 harmonics to 33 lines, the sum barely moves.
    clean, pitted = analyse(0.0), analyse(1e-4)
    assert len(clean.esd_peaks) == 3 and len(pitted.esd_peaks) == 33
    assert pitted.mean_esd_peaks < 0.2 * clean.mean_esd_peaks


def test_grid_esd_refuses_a_record_that_is_not_whole_hunting_periods():
    with pytest.raises(ValueError, match='hunting periods'):
        mean_esd_grid(np.ones(10_000), 10.0, (64.0, 96.0), 3)
