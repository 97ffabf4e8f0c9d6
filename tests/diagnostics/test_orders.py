"""Order analysis: tracks and resonances of TE records whose dynamics are known in closed form.

The synthetic run-ups are sampled analytically in the angle domain: one sample per pinion
edge, each at the time the pinion reaches that edge's angle on a linear speed ramp, and each
mesh harmonic k is A_k H(k Z1 f1(t)) with H the receptance of a single-degree-of-freedom
oscillator (f0, zeta) normalised to 1 at 0 Hz. The resonance and its half-power damping are
therefore known independently of the code under test.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from diag_signals import CONFIG, N1, Z1

from gear_diagnostics.cli import main
from gear_diagnostics.errors import RecordError
from gear_diagnostics.orders import order_analysis
from gear_msgs_py.bag import BagWriter
from gear_msgs_py.messages import TeBatch

RB1 = CONFIG.gear_pair.base_radius_m[0]
# Quasi-static mesh harmonic amplitudes, rad of the pinion (a few um on the base circle).
A_K = np.array([3.0, 1.2, 0.6, 0.35, 1.1, 0.3, 0.15, 0.1, 0.06, 0.04]) * 1e-5
K = np.arange(1, 11)


def sdof(freq_hz: np.ndarray, f0: float, zeta: float) -> np.ndarray:
    """Receptance of one mode normalised to 1 at 0 Hz: 1 / (1 - r^2 + 2 i zeta r)."""
    r = np.asarray(freq_hz) / f0
    return 1.0 / (1.0 - r**2 + 2j * zeta * r)


def ramp_run(f_start, f_end, duration, response, noise_rad=0.0):
    """TE per pinion edge of a linear speed ramp; harmonic k is A_k response(k Z1 f1).

    The pinion angle is theta(t) = 2 pi (f_start t + rate t^2 / 2), solved for the time of
    each edge angle 2 pi n / N1.
    """
    rate = (f_end - f_start) / duration
    revs = f_start * duration + 0.5 * rate * duration**2
    n = np.arange(int(revs * N1))
    u = n / N1
    t = 2.0 * u / (f_start + np.sqrt(f_start**2 + 2.0 * rate * u))  # the root stable at rate 0
    f1 = f_start + rate * t
    lines = A_K * response(np.outer(f1, K * Z1)) * np.exp(1j * np.outer(2 * np.pi * u, K * Z1))
    te = lines.real.sum(axis=1)
    if noise_rad:
        te = te + noise_rad * np.random.default_rng(7).standard_normal(te.size)
    return TeBatch(edge_index=n.astype(np.int64), time_s=t, te_rad=te)


def analyse(te: TeBatch, **kwargs):
    return order_analysis(te.te_rad, te.edge_index, te.time_s, CONFIG, **kwargs)


F0, ZETA = 1200.0, 0.04
# The mode is swept by harmonic k at f1 = F0 / (k Z1): 37.5, 25, 18.75, 15, 12.5, 10.7 Hz for
# k = 2..7 on a 10 -> 50 Hz ramp; H1 reaches only 800 Hz, H8 starts at 1280 Hz.
SWEPT = set(range(2, 8))


@pytest.mark.parametrize(('f_start', 'f_end'), [(10.0, 50.0), (50.0, 10.0)],
                         ids=['run-up', 'coast-down'])
def test_one_mode_is_found_with_its_frequency_damping_and_harmonics(f_start, f_end):
    result = analyse(ramp_run(f_start, f_end, 5.0, lambda f: sdof(f, F0, ZETA)))
    assert len(result.resonances) == 1
    found = result.resonances[0]
    assert found['frequency_hz'] == pytest.approx(F0, rel=0.01)
    assert found['damping_ratio'] == pytest.approx(ZETA, rel=0.2)
    assert {2, 3, 4} <= set(found['harmonics']) <= SWEPT
    # SDOF amplification at resonance is 1 / (2 zeta) = 12.5 over the quasi-static level.
    assert found['quality_factor'] == pytest.approx(1 / (2 * ZETA), rel=0.2)


def test_a_run_up_then_coast_down_in_noise_is_one_resonance():
    up = ramp_run(10.0, 50.0, 2.5, lambda f: sdof(f, F0, ZETA))
    down = ramp_run(50.0, 10.0, 2.5, lambda f: sdof(f, F0, ZETA))
    rng = np.random.default_rng(3)
    te = TeBatch(np.concatenate([up.edge_index, down.edge_index + up.edge_index.size]),
                 np.concatenate([up.time_s, down.time_s + up.time_s[-1] + 1 / (N1 * 50.0)]),
                 np.concatenate([up.te_rad, down.te_rad]) + 3e-7 * rng.standard_normal(
                     2 * up.te_rad.size))
    result = analyse(te)
    [found] = result.resonances
    assert found['frequency_hz'] == pytest.approx(F0, rel=0.01)
    assert found['damping_ratio'] == pytest.approx(ZETA, rel=0.2)
    assert {2, 3, 4} <= set(found['harmonics']) <= SWEPT


def test_tracks_follow_the_known_amplification():
    result = analyse(ramp_run(10.0, 50.0, 5.0, lambda f: sdof(f, F0, ZETA)))
    expected = A_K * RB1 * 1e6 * np.abs(sdof(result.frequency_hz, F0, ZETA))
    # H1 (160-800 Hz, below the mode) and H2 away from the mode (window smear is small there).
    np.testing.assert_allclose(result.amplitude_um[:, 0], expected[:, 0], rtol=0.01)
    far = np.abs(result.frequency_hz[:, 1] / F0 - 1.0) > 0.2
    np.testing.assert_allclose(result.amplitude_um[far, 1], expected[far, 1], rtol=0.02)
    # The speed of each window is the ramp's mean over the window's time span.
    np.testing.assert_allclose(result.speed_hz, 10.0 + 8.0 * result.time_s, rtol=2e-3)


def test_two_modes_are_two_resonances():
    def two_modes(f):
        return 0.6 * sdof(f, 900.0, 0.03) + 0.4 * sdof(f, 2500.0, 0.05)

    result = analyse(ramp_run(10.0, 50.0, 5.0, two_modes))
    found = sorted(r['frequency_hz'] for r in result.resonances)
    assert len(found) == 2
    # Peaks of the sum of two well separated modes lie within a fraction of a % of each f0.
    assert found[0] == pytest.approx(900.0, rel=0.01)
    assert found[1] == pytest.approx(2500.0, rel=0.015)


def test_a_harmonic_lifted_by_its_neighbours_crossing_is_not_a_mode():
    # The mesh's varying stiffness passes part of harmonic k's response on to k + 1: line k + 1
    # carries eps (H(k Z1 f1) - 1) besides its own H((k + 1) Z1 f1), so its track peaks near
    # where k crosses F0, at about (k + 1) / k F0. On a 5 -> 50 Hz ramp the lifted H6 and H7
    # (1.2 and 1.17 F0, within the cluster tolerance) look like a mode at ~1.19 F0.
    eps, f_start, rate, duration = 1.0, 5.0, 9.0, 5.0
    revs = f_start * duration + 0.5 * rate * duration**2
    u = np.arange(int(revs * N1)) / N1
    t = 2.0 * u / (f_start + np.sqrt(f_start**2 + 2.0 * rate * u))
    f1 = f_start + rate * t
    own = sdof(np.outer(f1, K * Z1), F0, ZETA)
    lifted = np.concatenate([np.zeros((f1.size, 1)), eps * (own[:, :-1] - 1.0)], axis=1)
    lines = A_K * (own + lifted) * np.exp(1j * np.outer(2 * np.pi * u, K * Z1))
    te = TeBatch(edge_index=np.arange(u.size, dtype=np.int64), time_s=t,
                 te_rad=lines.real.sum(axis=1))
    result = analyse(te)
    # the lifted peaks are there, off F0 and near the speeds where harmonic k - 1 crosses F0
    lifted_peaks = {p.harmonic for p in result.peaks
                    if p.frequency_hz > 1.1 * F0 and p.harmonic in (6, 7)
                    and abs(p.speed_hz * (p.harmonic - 1) * Z1 / F0 - 1.0) < 0.1}
    assert lifted_peaks == {6, 7}
    # but the only resonance is the mode, and a note says why the other is not one
    assert len(result.resonances) == 1
    assert result.resonances[0]['frequency_hz'] == pytest.approx(F0, rel=0.015)
    assert any('not reported' in n and 'lifted' in n for n in result.notes)


def test_a_weaker_mode_whose_crossings_fall_among_a_stronger_ones_is_still_a_mode():
    # Two modes as on the FZG A rig (3.8 and 5.2 kHz): H7..H10 cross the weaker one at speeds
    # where other harmonics cross the stronger (H9 of 5.2 kHz at 36 Hz, H7 of 3.8 kHz at 34 Hz),
    # but never the neighbouring harmonic: no mesh mixing puts it there, so it stays a mode.
    def two_modes(f):
        return 0.6 * sdof(f, 3800.0, 0.12) + 0.4 * sdof(f, 5200.0, 0.12)

    result = analyse(ramp_run(10.0, 50.0, 5.0, two_modes))
    found = sorted(r['frequency_hz'] for r in result.resonances)
    assert len(found) == 2, result.notes
    # the maxima of |response|: the two modes' sum moves them off 3800 and 5200 Hz
    f = np.linspace(3000.0, 6000.0, 30001)
    a = np.abs(two_modes(f))
    maxima = f[1:-1][(a[1:-1] > a[:-2]) & (a[1:-1] >= a[2:])]
    assert found == pytest.approx(list(maxima), rel=0.015)


def test_a_flat_response_in_noise_has_no_resonance():
    result = analyse(ramp_run(10.0, 50.0, 5.0, lambda f: np.ones_like(f), noise_rad=2e-6))
    assert result.resonances == [] and result.peaks == []
    assert any('no track has a half-power peak' in note for note in result.notes)


def test_constant_speed_has_one_point_per_track_and_no_resonance():
    result = analyse(ramp_run(30.0, 30.0, 1.0, lambda f: sdof(f, F0, ZETA)))
    assert result.resonances == []
    assert any('too narrow' in note for note in result.notes)
    np.testing.assert_allclose(result.speed_hz, 30.0, rtol=1e-9)
    expected = A_K * RB1 * 1e6 * np.abs(sdof(K * Z1 * 30.0, F0, ZETA))
    np.testing.assert_allclose(result.amplitude_um, np.broadcast_to(expected,
                                                                    result.amplitude_um.shape),
                               rtol=1e-6)


@pytest.mark.slow
def test_constant_speed_figures_are_written(tmp_path):
    from gear_diagnostics.order_plots import plot_orders

    result = analyse(ramp_run(30.0, 30.0, 1.0, lambda f: sdof(f, F0, ZETA)))
    written = plot_orders(result, tmp_path)
    assert sorted(p.name for p in written) == ['campbell.png', 'frequency_map.png',
                                               'order_map.png', 'order_tracks.png']
    assert all(p.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' for p in written)


def test_windows_never_span_a_gap():
    te = ramp_run(30.0, 30.0, 1.0, lambda f: np.ones_like(f))  # 30 revolutions
    keep = (te.edge_index < 10 * N1) | (te.edge_index >= 12 * N1)  # 10 + 18 revolutions
    cut = TeBatch(te.edge_index[keep], te.time_s[keep], te.te_rad[keep])
    result = analyse(cut, window_revs=4, overlap=0.5)
    # Windows of 4 revolutions every 2: (10 - 4) / 2 + 1 = 4 before the gap, 8 after it.
    assert result.speed_hz.size == 4 + 8


def test_a_record_shorter_than_one_window_is_refused():
    te = ramp_run(30.0, 30.0, 0.1, lambda f: np.ones_like(f))  # 3 revolutions
    with pytest.raises(RecordError, match='at least one window of 4 revolutions'):
        analyse(te)


def write_te_bag(path, te: TeBatch, config, chunk=50_000):
    with BagWriter(path) as bag:
        bag.write_config(config, 0)
        for start in range(0, len(te), chunk):
            part = TeBatch(te.edge_index[start:start + chunk], te.time_s[start:start + chunk],
                           te.te_rad[start:start + chunk])
            bag.write_te(part, int(1e9 * part.time_s[0]) + 1)
    return path


def run_up_config(modes):
    op = dataclasses.replace(CONFIG.operating_point, pinion_speed_hz=10.0,
                             speed_profile=((0.0, 10.0), (5.0, 50.0)))
    return dataclasses.replace(CONFIG, operating_point=op, model={'modes': modes})


@pytest.mark.slow
def test_cli_prints_the_resonances_and_writes_the_figures(tmp_path, capsys):
    modes = [{'frequency_hz': 1190.0, 'mesh_strain_energy_share': 0.8}]
    bag = write_te_bag(tmp_path / 'run', ramp_run(10.0, 50.0, 5.0, lambda f: sdof(f, F0, ZETA)),
                       run_up_config(modes))
    status = main(['orders', str(bag), '--json', '--plot', str(tmp_path / 'fig')])
    out, err = capsys.readouterr()
    assert status == 0, err
    result = json.loads(out)
    assert {'resonances', 'tracks', 'speed_hz', 'time_s', 'model_modes', 'notes'} <= set(result)
    assert result['consistency']['consistent']  # a run-up against its own speed_profile
    [found] = result['resonances']
    assert found['frequency_hz'] == pytest.approx(F0, rel=0.01)
    assert {'frequency_hz', 'damping_ratio', 'harmonics'} <= set(found)
    assert found['model_mode_hz'] == pytest.approx(1190.0)
    assert [t['order'] for t in result['tracks']] == list(K * Z1)
    # First and last windows: 4 revolutions centred 2 revolutions from each end of the ramp.
    low, high = result['speed_range_hz']
    assert low == pytest.approx(np.sqrt(10.0**2 + 2 * 8.0 * 2.0), rel=0.01)
    assert high == pytest.approx(np.sqrt(50.0**2 - 2 * 8.0 * 2.0), rel=0.01)
    for name in ('campbell', 'order_tracks', 'order_map', 'frequency_map'):
        png = (tmp_path / 'fig' / f'{name}.png').read_bytes()
        assert png[:8] == b'\x89PNG\r\n\x1a\n' and len(png) > 20_000


def test_cli_refuses_a_too_short_bag_in_one_line(tmp_path, capsys):
    bag = write_te_bag(tmp_path / 'short', ramp_run(30.0, 30.0, 0.1, lambda f: np.ones_like(f)),
                       CONFIG)
    status = main(['orders', str(bag), '--json', '--force'])
    out, err = capsys.readouterr()
    assert status == 2 and out == ''
    assert err.count('\n') == 1 and err.startswith('gear-diagnostics orders: error:')


def test_cli_refuses_a_plot_folder_that_is_a_file_in_one_line(tmp_path, capsys):
    bag = write_te_bag(tmp_path / 'run', ramp_run(30.0, 30.0, 0.5, lambda f: np.ones_like(f)),
                       CONFIG)
    (tmp_path / 'figures').write_text('not a folder')
    status = main(['orders', str(bag), '--force', '--plot', str(tmp_path / 'figures')])
    err = capsys.readouterr().err
    assert status == 2 and err.count('\n') == 1
    assert 'exists and is not a directory' in err and 'Errno' not in err


def test_cli_refuses_bad_window_arguments(tmp_path, capsys):
    bag = write_te_bag(tmp_path / 'run', ramp_run(30.0, 30.0, 0.5, lambda f: np.ones_like(f)),
                       CONFIG)
    assert main(['orders', str(bag), '--overlap', '1.0']) == 2
    assert main(['orders', str(bag), '--window-revs', '1']) == 2
    _, err = capsys.readouterr()
    assert 'overlap' in err and 'window_revs' in err


def slow_ramp_te(f_start: float, f_end: float, duration: float) -> TeBatch:
    """TE of a linear ramp through the SDOF mode, summed one harmonic at a time (long records)."""
    rate = (f_end - f_start) / duration
    revs = f_start * duration + 0.5 * rate * duration**2
    u = np.arange(int(revs * N1)) / N1
    t = 2.0 * u / (f_start + np.sqrt(f_start**2 + 2.0 * rate * u))
    f1 = f_start + rate * t
    te = np.zeros(u.size)
    for k, a_k in zip(K, A_K, strict=True):
        te += (a_k * sdof(f1 * k * Z1, F0, ZETA) * np.exp(2j * np.pi * k * Z1 * u)).real
    return TeBatch(edge_index=np.arange(u.size, dtype=np.int64), time_s=t, te_rad=te)


@pytest.mark.slow
@pytest.mark.parametrize(('duration', 'overlap'), [(60.0, 0.75), (240.0, 0.75), (5.0, 0.99)],
                         ids=['60s', '240s', '5s-overlap0.99'])
def test_dense_windows_keep_the_resonance(duration, overlap):
    # Windows close in speed (a slow ramp, or a high overlap) are more data of the same track:
    # every harmonic that sweeps F0 (k = 2..7 on 10 -> 50 Hz) must still show it.
    result = analyse(slow_ramp_te(10.0, 50.0, duration), overlap=overlap)
    assert len(result.resonances) == 1
    found = result.resonances[0]
    assert found['frequency_hz'] == pytest.approx(F0, rel=0.01)
    assert {2, 3, 4} <= set(found['harmonics']) <= SWEPT


def test_harmonics_that_disagree_on_the_damping_make_it_uncertain():
    # The same 1200 Hz mode seen with zeta 0.08 by H2 and 0.04 by H3..H7 (as when one band is
    # widened by a neighbouring peak or the sweep): the estimate must not read as reliable.
    rate, duration = 8.0, 5.0
    revs = 10.0 * duration + 0.5 * rate * duration**2
    u = np.arange(int(revs * N1)) / N1
    t = 2.0 * u / (10.0 + np.sqrt(100.0 + 2.0 * rate * u))
    f1 = 10.0 + rate * t
    te = np.zeros(u.size)
    for k, a_k in zip(K, A_K, strict=True):
        zeta = 2 * ZETA if k == 2 else ZETA
        te += (a_k * sdof(f1 * k * Z1, F0, zeta) * np.exp(2j * np.pi * k * Z1 * u)).real
    result = analyse(TeBatch(edge_index=np.arange(u.size, dtype=np.int64), time_s=t, te_rad=te))
    assert len(result.resonances) == 1
    found = result.resonances[0]
    assert 2 in found['damping_harmonics']
    assert 'uncertain' in found['damping_note']
    lowest = float(found['damping_note'].split('the lowest, ')[1].split(' ')[0])
    assert lowest == pytest.approx(ZETA, rel=0.2)


def test_harmonics_that_agree_on_the_damping_are_not_called_uncertain():
    found = analyse(ramp_run(10.0, 50.0, 5.0, lambda f: sdof(f, F0, ZETA))).resonances[0]
    assert 'uncertain' not in found['damping_note']
