"""Against a healthy baseline, a healthy record whose mesh harmonics are a little stronger (other
load, other speed) has no sidebands and stays healthy; a pinion-tooth defect still shows 15."""

from __future__ import annotations

from diag_signals import CONFIG, MESH_AMPLITUDES, batch, edges, mesh_te, pinion_tooth_defect

from gear_diagnostics.analysis import analyze_te

REVS = 30


def record(h5_scale: float, defect_rad: float = 0.0):
    index = edges(REVS)
    amplitudes = MESH_AMPLITUDES.copy()
    amplitudes[4] *= h5_scale
    te = mesh_te(index, amplitudes)
    if defect_rad:
        te = te + pinion_tooth_defect(index, 3, defect_rad)
    return batch(te, index)


def test_slightly_stronger_harmonics_are_no_sidebands_against_a_baseline():
    baseline = analyze_te(record(1.0), CONFIG)
    stronger = analyze_te(record(1.03), CONFIG, baseline=baseline)
    assert stronger.verdict == 'healthy'
    assert all(interval.count == 0 for interval in stronger.sidebands.values())


def test_a_tooth_defect_still_shows_its_15_sidebands_against_the_baseline():
    baseline = analyze_te(record(1.0), CONFIG)
    faulty = analyze_te(record(1.03, defect_rad=3e-4), CONFIG, baseline=baseline)
    assert faulty.verdict == 'fault' and faulty.faulty_wheel == 'pinion'
    assert faulty.faulty_tooth == 3
    assert faulty.sidebands['4-5'].count == 15
    assert faulty.sidebands['5-6'].count == 15
