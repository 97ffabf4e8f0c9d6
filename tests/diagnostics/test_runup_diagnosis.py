"""Diagnosis during a run-up: simulated 10 -> 50 Hz in 1 s, stage 7, healthy and with the pit.

TE is sampled once per pinion edge, so its spectrum is in pinion orders, its synchronous
averages are per revolution of each wheel and its windows are whole revolutions: none of them
depends on the speed, and the verdict must stay that of the steady runs (the paper's pit on
pinion tooth 0: fault, pinion, tooth 0; no fault: healthy) in every window while the speed
rises five-fold. The windows of the live node (``WindowedAnalyzer`` with the node's config check,
fed the TE batches te_node's core publishes) are checked as well as the offline ones.
"""

from __future__ import annotations

import dataclasses
import json

import pytest

from gear_diagnostics import cli as diagnostics_cli
from gear_diagnostics.analysis import analyze_te, baseline_mismatch
from gear_diagnostics.node import _config_contradicts
from gear_diagnostics.records import load_record
from gear_diagnostics.windowed import WindowedAnalyzer
from gear_encoders.stream_guard import StreamGuard
from gear_msgs_py.bag import load_run
from gear_twin_sim import cli as sim_cli

PROFILE = '0:10,1:50'
pytestmark = pytest.mark.slow


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    """The healthy and the pitted run-up, simulated once for the module."""
    out = {}
    for pit in ('none', 'paper'):
        bag = tmp_path_factory.mktemp('runup') / pit
        status = sim_cli.main(['simulate', '--speed-profile', PROFILE, '--duration', '1',
                               '--load-stage', '7', '--pit', pit, '--out', str(bag),
                               '--no-progress', '--json'])
        assert status == 0
        out[pit] = bag
    return out


def analyze(capsys, *args: str) -> dict:
    capsys.readouterr()
    status = diagnostics_cli.main(['analyze', *args, '--json'])
    out, err = capsys.readouterr()
    assert status == 0, err
    return json.loads(out)


def diagnosis(result: dict) -> tuple:
    return result['verdict'], result['faulty_wheel'], result['faulty_tooth']


EXPECTED = {'paper': ('fault', 'pinion', 0), 'none': ('healthy', None, None)}


@pytest.mark.parametrize('pit', ['paper', 'none'])
def test_the_whole_runup_reads_as_the_steady_run(bags, capsys, pit):
    result = analyze(capsys, str(bags[pit]))
    assert diagnosis(result) == EXPECTED[pit]
    measured = result['consistency']['measured']
    assert result['consistency']['consistent'] is True
    # the record did run up: its slowest and fastest revolution (the first and the last)
    assert measured['pinion_speed_min_hz'] < 12.0 and measured['pinion_speed_max_hz'] > 48.0
    # Hz values are at the mean speed, 30 revolutions in 1 s (orders x 30 Hz)
    assert result['pinion_rotation_hz'] == pytest.approx(30.0, rel=0.05)


@pytest.mark.parametrize('pit', ['paper', 'none'])
def test_every_window_of_nine_revolutions_reads_as_the_steady_run(bags, capsys, pit):
    result = analyze(capsys, str(bags[pit]), '--window-revs', '9')
    windows = result['windows']
    assert len(windows) == 3  # 30 revolutions: three windows of 9
    assert [diagnosis(w) for w in windows] == [EXPECTED[pit]] * 3
    # windows are revolutions, not seconds: the later ones are at a higher mean speed
    speeds = [w['pinion_rotation_hz'] for w in windows]
    assert speeds == sorted(speeds) and speeds[-1] > 2 * speeds[0]


@pytest.mark.parametrize('pit', ['paper', 'none'])
def test_every_live_window_reads_as_the_steady_run(bags, pit):
    run = load_run(bags[pit])
    guard = StreamGuard(run.config, check_config=True)  # te_node's core
    analyzer = WindowedAnalyzer.of_hunting_periods(run.config, 3, check=_config_contradicts)
    results = []
    for p, g in zip(run.edge_batches['pinion'], run.edge_batches['gear'], strict=True):
        for batch in (p, g):
            update = guard.push(batch)
            assert update.check.contradiction == '' and update.check.speed_off == ''
            results += analyzer.push(update.te)
    assert len(results) == 3
    assert [r.problem for r in results] == [''] * 3
    assert [(r.analysis.verdict, r.analysis.faulty_wheel, r.analysis.faulty_tooth)
            for r in results] == [EXPECTED[pit]] * 3
    low, high = results[-1].analysis.speed_range_hz
    assert results[-1].analysis.speed_varies and high > low


def test_each_runup_window_is_judged_by_the_same_revolutions_of_the_healthy_runup(bags, capsys):
    # Same profile from the same start: window i of both records covers the same revolutions at
    # the same speeds (10 -> ~24, ~24 -> ~37, ~37 -> 50 Hz), so the baseline fits every window,
    # not only the one at the whole baseline's mean speed (30 Hz).
    result = analyze(capsys, str(bags['paper']), '--baseline', str(bags['none']),
                     '--window-revs', '9')
    assert [w['baseline_used'] for w in result['windows']] == [True] * 3
    assert [diagnosis(w) for w in result['windows']] == [EXPECTED['paper']] * 3
    assert result['notes'] == []


def test_the_note_on_an_unused_baseline_counts_the_windows(bags, capsys):
    # A pitted run-up is no baseline (its own verdict is fault) in any of the three windows.
    capsys.readouterr()
    status = diagnostics_cli.main(['analyze', str(bags['paper']), '--baseline',
                                   str(bags['paper']), '--window-revs', '9'])
    err = capsys.readouterr().err
    assert status == 0
    assert 'not used in 3 of 3 windows' in err and 'verdict is fault' in err


def test_a_healthy_runup_is_the_baseline_of_the_same_runup_only(bags, capsys):
    result = analyze(capsys, str(bags['paper']), '--baseline', str(bags['none']))
    assert result['baseline_used'] is True
    assert diagnosis(result) == EXPECTED['paper']
    # the first 9 revolutions of the pitted run-up (10 -> ~24 Hz, mean ~17 Hz) are not judged
    # by the whole healthy run-up (30 Hz mean): another speed
    pit, healthy = load_record(bags['paper']), load_record(bags['none'])
    base = analyze_te(healthy.te, healthy.config)
    n = 9 * 2500
    part = type(pit.te)(pit.te.edge_index[:n], pit.te.time_s[:n], pit.te.te_rad[:n])
    window = analyze_te(part, pit.config, baseline=base)
    assert window.baseline_used is False
    assert 'Hz' in window.baseline_reason
    # and a steady record is not judged by a run-up of the same mean speed
    steady = dataclasses.replace(healthy.config.operating_point, pinion_speed_hz=30.0,
                                 speed_profile=())
    reason = baseline_mismatch(base.facts, base.pinion_rotation_hz, steady, base)
    assert reason is not None and 'a constant 30 Hz' in reason and 'speed_profile' in reason


GEAR_PIT = '''[operating_point]
load_stage = 7
speed_profile = [[0, 10], [1, 50]]

[[faults]]
kind = "pit"
wheel = "gear"
tooth = 5
name = "gear_dedendum"
vertices_roll_axial_m = [[16.9e-3, -3.5e-3], [16.9e-3, 3.5e-3], [20.7e-3, 0.0]]
max_depth_m = 380.0e-6
bezier_control = [0.0, 1.0, 1.0, 0.0]
'''


def test_a_gear_pit_is_found_in_every_window_of_nine_revolutions(tmp_path, capsys):
    # 9 pinion revolutions of 16/24 are 3 hunting periods: the gear-order lines are 6 native
    # bins apart and their Blackman skirts (+-2 bins) cover 5 of every 6, so a noise floor taken
    # over all bins sits at the sidebands' own level; the bins off the shaft-order lines are free
    scenario = tmp_path / 'gear_pit.toml'
    scenario.write_text(GEAR_PIT)
    bag = tmp_path / 'gear_pit'
    assert sim_cli.main(['simulate', '--scenario', str(scenario), '--duration', '1',
                         '--out', str(bag), '--no-progress', '--json']) == 0
    windows = analyze(capsys, str(bag), '--window-revs', '9')['windows']
    assert [diagnosis(w) for w in windows] == [('fault', 'gear', 5)] * 3
