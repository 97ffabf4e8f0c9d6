"""A simulated run-up: the order-analysis resonances lie on the model's frf peaks."""

from __future__ import annotations

import pytest

from gear_twin_sim.numba_cache import prepare_kernels

prepare_kernels()


@pytest.mark.slow
def test_runup_resonances_coincide_with_frf_peaks(tmp_path) -> None:
    # 12 -> 42 Hz in 2.5 s, stage 7, default rig, no fault: harmonics 2 and 3 cross the
    # 0.9 kHz peak, 8 and 10 the 4.1 kHz one (f = k Z1 f1, Z1 = 16)
    from gear_diagnostics.records import load_record
    from gear_twin_sim.cli import main as sim_main
    from gear_twin_validation.runup_frf import AGREEMENT, compare_runup

    bag = tmp_path / 'runup'
    assert sim_main(['simulate', '--load-stage', '7', '--speed-profile', '0:12,2.5:42',
                     '--duration', '2.5', '--out', str(bag), '--no-progress']) == 0
    record = load_record(bag)
    te = record.te
    result = compare_runup(te.te_rad, te.edge_index, te.time_s, record.config)
    found = result['resonances']
    assert len(found) >= 2
    for r in found:
        assert r['relative_difference'] is not None
        assert abs(r['relative_difference']) <= AGREEMENT
    near = [r for r in found if 850 < r['frequency_hz'] < 960]
    assert near and near[0]['harmonics'][:2] == [2, 3]
    # the strong tracks follow A_k,qs |H(k Z1 f1)| (H1: the dynamics barely amplify it)
    ratios = {t['harmonic']: t['median_ratio'] for t in result['tracks']}
    for k in (1, 3, 8, 10):
        assert 0.8 < ratios[k] < 1.2
