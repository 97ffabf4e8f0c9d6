import numpy as np
import pytest
from diag_signals import CONFIG, F_R1, MESH_AMPLITUDES, N1, Z1, batch, edges, mesh_te

from gear_diagnostics.analysis import analyze_te
from gear_diagnostics.errors import DiagnosticsError, RecordError
from gear_diagnostics.spectrum import te_spectrum


def test_harmonic_amplitudes_match_the_synthesis_within_half_a_percent_after_normalisation():
    e = edges(30)
    result = analyze_te(batch(mesh_te(e), e), CONFIG)
    expected = MESH_AMPLITUDES / MESH_AMPLITUDES.max()
    np.testing.assert_allclose(result.harmonic_amplitudes, expected, rtol=5e-3)
    assert result.dominant_harmonic == int(np.argmax(MESH_AMPLITUDES)) + 1


def test_dominant_harmonic_follows_the_largest_line():
    e = edges(30)
    amplitudes = MESH_AMPLITUDES.copy()
    amplitudes[4] = 5e-4  # H5 above H1, as the paper's resonance makes it
    result = analyze_te(batch(mesh_te(e, amplitudes), e), CONFIG)
    assert result.dominant_harmonic == 5
    assert result.harmonic_amplitudes[4] == pytest.approx(1.0, rel=1e-9)


def test_harmonic_between_bins_is_resolved_by_zero_padding():
    # A line half a native bin off the grid: unpadded Blackman reads it ~ 12 % low
    # (window transform at half a bin); padding x4 leaves at most a 1/8-bin error (< 1 %).
    e = edges(9)
    theta = e * 2 * np.pi / N1
    te = 1e-4 * np.cos((Z1 + 0.5 / 9) * theta)
    spectrum = te_spectrum(te, N1, F_R1, pad_factor=4)
    assert spectrum.amplitude_at(Z1)[0] == pytest.approx(1e-4, rel=1e-2)
    unpadded = te_spectrum(te, N1, F_R1, pad_factor=1)
    assert unpadded.amplitude_at(Z1)[0] < 0.92e-4


def test_frequency_axis_comes_from_the_measured_edge_rate_not_the_config():
    e = edges(30)
    result = analyze_te(batch(mesh_te(e), e, f_r1=27.5), CONFIG)  # config says 30 Hz
    assert result.pinion_rotation_hz == pytest.approx(27.5, rel=1e-12)
    assert result.mesh_frequency_hz == pytest.approx(16 * 27.5, rel=1e-12)
    assert result.gear_rotation_hz == pytest.approx(27.5 * 16 / 24, rel=1e-12)


def test_absolute_amplitude_of_an_on_bin_sinusoid_is_its_amplitude_and_orders_are_exact():
    e = edges(9)
    theta = e * 2 * np.pi / N1
    te = 2e-5 + 3e-5 * np.cos(37 * theta + 0.4)
    spectrum = te_spectrum(te, N1, F_R1)
    peak = int(np.argmax(spectrum.amplitude[1:])) + 1
    assert spectrum.order[peak] == pytest.approx(37.0, abs=1e-12)
    assert spectrum.frequency_hz[peak] == pytest.approx(37 * F_R1)
    assert spectrum.amplitude[peak] == pytest.approx(3e-5, rel=1e-9)
    assert spectrum.normalised[peak] == pytest.approx(1.0)


def test_record_is_cut_to_whole_hunting_periods():
    e = edges(31)  # 31 revolutions: 10 hunting periods and one revolution left over
    result = analyze_te(batch(mesh_te(e), e), CONFIG)
    assert result.record_revs == 30


def test_too_short_record_is_refused_with_a_sentence():
    e = edges(8)  # fewer than 3 hunting periods (9 revolutions)
    with pytest.raises(RecordError, match='at least 3 hunting periods'):
        analyze_te(batch(mesh_te(e), e), CONFIG)


def test_non_finite_samples_are_refused():
    e = edges(9)
    te = mesh_te(e)
    te[100] = np.nan
    with pytest.raises(RecordError, match='NaN'):
        analyze_te(batch(te, e), CONFIG)


def test_band_beyond_nyquist_is_refused():
    e = edges(9)
    with pytest.raises(DiagnosticsError, match='band'):
        analyze_te(batch(mesh_te(e), e), CONFIG, band_harmonics=(70, 90))
