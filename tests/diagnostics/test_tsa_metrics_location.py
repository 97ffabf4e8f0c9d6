import numpy as np
import pytest
from diag_signals import (
    CONFIG,
    N1,
    Z1,
    Z2,
    batch,
    edges,
    gear_tooth_defect,
    mesh_te,
    pinion_tooth_defect,
)

from gear_diagnostics.analysis import analyze_te
from gear_diagnostics.demodulation import demodulate
from gear_diagnostics.errors import RecordError
from gear_diagnostics.metrics import condition_metrics
from gear_diagnostics.rig import GearFacts
from gear_diagnostics.tsa import decompose, gear_signals, pinion_signals

FACTS = GearFacts.from_config(CONFIG)


def test_pinion_average_keeps_pinion_synchronous_te_and_removes_gear_synchronous_te():
    e = edges(9)
    theta = e * 2 * np.pi / N1
    pinion_part = 2e-5 * np.cos(3 * theta + 0.2)
    gear_part = 5e-5 * np.cos(5 * theta * Z1 / Z2)  # gear order 5: 10/3 pinion orders
    signals = pinion_signals(e, pinion_part + gear_part, FACTS)
    np.testing.assert_allclose(signals.average, pinion_part[:N1], atol=1e-12)
    gear_avg = gear_signals(e, pinion_part + gear_part, FACTS).average
    np.testing.assert_allclose(gear_avg, gear_part[: N1 * Z2 // Z1], atol=1e-12)


def test_residual_removes_mesh_harmonics_and_difference_removes_first_sidebands():
    n = N1
    theta = np.arange(n) * 2 * np.pi / n
    mesh = np.cos(Z1 * theta) + 0.5 * np.cos(2 * Z1 * theta)
    sideband = 0.1 * np.cos((Z1 + 1) * theta)
    local = 0.05 * np.cos(40 * theta)
    eccentric = 0.3 * np.cos(theta)
    s = decompose(mesh + sideband + local + eccentric + 2.0, Z1, 'pinion', 1.0)
    np.testing.assert_allclose(s.regular, mesh, atol=1e-12)
    np.testing.assert_allclose(s.residual, sideband + local, atol=1e-12)
    np.testing.assert_allclose(s.difference, local, atol=1e-12)


def test_metrics_of_known_signals():
    n = N1
    theta = np.arange(n) * 2 * np.pi / n
    # TSA = mesh sinusoid + one-sample spike in the difference signal.
    spike = np.zeros(n)
    spike[100] = 1e-3
    average = 1e-2 * np.cos(Z1 * theta) + spike
    s = decompose(average, Z1, 'pinion', 1.0)
    m = condition_metrics(s)
    d = s.difference
    assert m.fm4 == pytest.approx(n * np.sum(d**4) / np.sum(d**2) ** 2)
    assert m.fm4 > 0.5 * n  # an isolated spike: FM4 close to N
    x = average - average.mean()
    mesh_amplitude = np.abs(np.fft.rfft(x))[Z1::Z1][:10].sum() * 2 / n
    assert m.fm0 == pytest.approx(np.ptp(x) / mesh_amplitude)
    pure = condition_metrics(decompose(np.cos(7 * theta), Z1, 'pinion', 1.0))
    assert pure.kurtosis == pytest.approx(1.5, rel=1e-9)  # sinusoid: 3/2
    assert pure.crest_factor == pytest.approx(np.sqrt(2), rel=1e-9)
    assert pure.fm4 == pytest.approx(1.5, rel=1e-9)  # order 7 stays in the difference signal
    mesh_only = condition_metrics(decompose(np.cos(Z1 * theta), Z1, 'pinion', 1.0))
    assert np.isnan(mesh_only.fm4) and np.isnan(mesh_only.na4)  # nothing left: undefined


def test_na4_normalises_by_the_mean_residual_energy_of_the_run_so_far():
    theta = np.arange(N1) * 2 * np.pi / N1
    s = decompose(1e-3 * np.cos(40 * theta) + np.cos(Z1 * theta), Z1, 'pinion', 1.0)
    earlier = [0.5, 2.0]
    m = condition_metrics(s, earlier)
    r = s.residual
    expected = N1 * np.sum(r**4) / np.mean([*earlier, np.sum(r**2)]) ** 2
    assert m.na4 == pytest.approx(expected, rel=1e-12)
    assert condition_metrics(s).na4 == pytest.approx(N1 * np.sum(r**4) / np.sum(r**2) ** 2)


def test_fault_location_extent_matches_the_defect_and_severity_grows_with_pit_size():
    e = edges(30)
    results = {}
    for depth, width in [(5e-5, 0.3), (1e-4, 0.3), (1e-4, 0.5)]:
        te = mesh_te(e) + pinion_tooth_defect(e, 11, depth, start=-0.2, width=width)
        results[depth, width] = analyze_te(batch(te, e), CONFIG).location
    pitch_rad = 2 * np.pi / Z1
    for (_, width), loc in results.items():
        assert loc.tooth == 11
        assert loc.extent_rad == pytest.approx(width * pitch_rad, abs=0.2 * pitch_rad)
        centre = (11 - 0.2 + width / 2) * pitch_rad
        assert loc.centre_rad == pytest.approx(centre, abs=0.05 * pitch_rad)
    assert results[5e-5, 0.3].severity_m < results[1e-4, 0.3].severity_m
    assert results[1e-4, 0.3].severity_m == pytest.approx(
        2 * results[5e-5, 0.3].severity_m, rel=1e-6
    )
    assert results[1e-4, 0.3].localisation > 10


def test_gear_defect_is_located_on_the_gear_in_its_own_tooth_numbering():
    e = edges(30)
    te = mesh_te(e) + gear_tooth_defect(e, 17, 1e-4)
    loc = analyze_te(batch(te, e), CONFIG).location
    assert (loc.wheel, loc.tooth) == ('gear', 17)
    assert loc.centre_rad == pytest.approx(17 * 2 * np.pi / Z2, abs=0.05 * 2 * np.pi / Z2)


def test_demodulation_recovers_amplitude_and_phase_modulation_of_a_harmonic():
    e = edges(9)
    theta = e * 2 * np.pi / N1
    am = 1 + 0.3 * np.cos(theta + 0.5)
    pm = 0.2 * np.sin(2 * theta)
    te = 1e-4 * am * np.cos(5 * Z1 * theta + pm)
    result = demodulate(te, N1, Z1, 5)
    np.testing.assert_allclose(result.amplitude, 1e-4 * am, rtol=1e-3, atol=1e-8)
    np.testing.assert_allclose(result.phase_rad, pm, atol=2e-3)


def test_history_feeds_na4_across_records():
    e = edges(30)
    first = analyze_te(batch(mesh_te(e) + pinion_tooth_defect(e, 2, 5e-5), e), CONFIG)
    second = analyze_te(
        batch(mesh_te(e) + pinion_tooth_defect(e, 2, 1e-4), e), CONFIG, history=[first]
    )
    alone = analyze_te(batch(mesh_te(e) + pinion_tooth_defect(e, 2, 1e-4), e), CONFIG)
    # residual energy quadruples: mean over the run = (1 + 4) / 2 of the first -> NA4 x (4/2.5)^2
    ratio = second.metrics['pinion'].na4 / alone.metrics['pinion'].na4
    assert ratio == pytest.approx((4 / 2.5) ** 2, rel=1e-6)
    light = analyze_te(
        batch(mesh_te(e) + pinion_tooth_defect(e, 2, 1e-4), e), CONFIG,
        history=[first.history_entry()],
    )
    assert light.metrics['pinion'].na4 == second.metrics['pinion'].na4


def test_record_with_a_missing_position_of_the_revolution_is_refused():
    e = np.arange(N1 - 1)
    with pytest.raises(RecordError, match='whole revolution'):
        pinion_signals(e, np.zeros(e.size), FACTS)
