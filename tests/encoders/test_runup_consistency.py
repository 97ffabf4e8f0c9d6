"""Config-against-data checks at a varying speed: streams of a uniformly accelerating disk.

A disk whose speed rises uniformly from f0 to f1 in T seconds has turned r(t) = f0 t + a t^2 / 2
revolutions at t (a = (f1 - f0) / T), so its line k passes the head at
t_k = 2 (k / N) / (f0 + sqrt(f0^2 + 2 a k / N)); the latched count is floor(t_k f_timer) plus
an arbitrary counter offset. Every expected speed follows from these numbers alone.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gear_encoders.consistency import LiveChecks, check_edges, check_mesh_order, check_te_stream
from gear_encoders.speed_profile import SpeedSchedule
from gear_msgs_py.messages import EdgeBatch
from gear_msgs_py.rig_config import RigConfig

F_TIMER = 80e6
Z1, Z2, N = 16, 24, 2500
RAMP = ((0.0, 10.0), (1.0, 50.0))  # 10 -> 50 Hz in 1 s, then held


def ramp_times(lines: int, f0: float, f1: float, seconds: float) -> np.ndarray:
    """Times of the lines of a disk ramping uniformly from f0 to f1 Hz over ``seconds``."""
    a = (f1 - f0) / seconds
    revs = np.arange(int(lines * (f0 + f1) / 2 * seconds)) / lines
    return 2.0 * revs / (f0 + np.sqrt(f0 * f0 + 2.0 * a * revs))


def ramp_ticks(lines: int, f0: float, f1: float, seconds: float) -> np.ndarray:
    """Latched 32-bit counts of such a disk, the counter started at an arbitrary count."""
    t = ramp_times(lines, f0, f1, seconds)
    return (np.floor(t * F_TIMER).astype(np.int64) + 987_654_321) % (1 << 32)


def runup_streams(f0: float = 10.0, f1: float = 50.0, seconds: float = 1.0
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Pinion and gear streams of the 16/24 pair (2500-line disks) in a run-up."""
    ratio = Z1 / Z2
    return ramp_ticks(N, f0, f1, seconds), ramp_ticks(N, f0 * ratio, f1 * ratio, seconds)


def steady_ticks(lines: int, speed_hz: float, seconds: float) -> np.ndarray:
    k = np.arange(int(lines * speed_hz * seconds))
    return np.floor(k / (lines * speed_hz) * F_TIMER).astype(np.int64) + 12345


def config_with(profile: tuple[tuple[float, float], ...] = (), speed_hz: float = 10.0
                ) -> RigConfig:
    config = RigConfig.fzg_default()
    point = dataclasses.replace(config.operating_point, pinion_speed_hz=speed_hz,
                                speed_profile=profile)
    return dataclasses.replace(config, operating_point=point)


def checks(report) -> list[str]:
    return [m.check for m in report.mismatches]


def test_time_of_revs_inverts_the_integral_of_a_piecewise_linear_profile():
    schedule = SpeedSchedule.of(config_with(((0.0, 10.0), (1.0, 50.0), (2.0, 20.0))
                                            ).operating_point)
    # 10 -> 50 Hz in 1 s turns 30 revolutions; 50 -> 20 Hz in the next second 35 more
    revs = np.array([0.0, 5.0, 30.0, 50.0, 65.0, 85.0])
    a = 40.0
    first = (-10.0 + np.sqrt(100.0 + 2 * a * 5.0)) / a
    second = 1.0 + (50.0 - np.sqrt(2500.0 - 2 * 30.0 * 20.0)) / 30.0  # decelerating at 30 Hz/s
    expected = [0.0, first, 1.0, second, 2.0, 3.0]  # held at 20 Hz after 2 s: 20 revs in 1 s
    assert schedule.time_of_revs(revs) == pytest.approx(expected, rel=1e-12, abs=1e-12)
    assert schedule.mean_speed_hz(0.0, 30.0) == pytest.approx(30.0, rel=1e-12)


def test_a_runup_that_follows_its_profile_passes_and_its_speed_range_is_measured():
    report = check_edges(config_with(RAMP), *runup_streams())
    assert report.ok, report.line()
    # the first and last one-revolution windows (revolutions 0..1 and 29..30) take
    # t(1) - t(0) and t(30) - t(29) seconds, t(r) = (-10 + sqrt(100 + 80 r)) / 40
    def t_of(r: float) -> float:
        return (-10.0 + np.sqrt(100.0 + 80.0 * r)) / 40.0

    assert report.measured['pinion_speed_min_hz'] == pytest.approx(1.0 / t_of(1.0), rel=1e-3)
    assert report.measured['pinion_speed_max_hz'] == pytest.approx(
        1.0 / (t_of(30.0) - t_of(29.0)), rel=1e-3)
    assert report.measured['edge_rate_ratio'] == pytest.approx(Z1 / Z2, rel=1e-3)
    # the whole-record mean: 30 revolutions in 1 s
    assert report.measured['pinion_speed_hz'] == pytest.approx(30.0, rel=1e-3)


def test_a_runup_against_a_constant_speed_config_is_refused_naming_both():
    report = check_edges(config_with((), 10.0), *runup_streams())
    assert checks(report)[:2] == ['pinion_speed', 'gear_speed']
    line = report.line()
    assert 'change speed from 11.7' in line and 'a constant 10 Hz' in line
    assert '\n' not in line


def test_steady_edges_against_a_runup_config_are_refused_naming_both():
    pinion, gear = steady_ticks(N, 30.0, 1.0), steady_ticks(N, 20.0, 1.0)
    report = check_edges(config_with(RAMP), pinion, gear)
    assert 'pinion_speed' in checks(report)
    line = report.line()
    assert 'steady 30' in line and 'speed_profile of 10 -> 50 Hz' in line


def test_a_runup_faster_than_its_profile_is_caught_where_it_departs():
    # data 10 -> 50 Hz, config 10 -> 40 Hz: 12 % apart at the end, 5 % near 0.35 s
    report = check_edges(config_with(((0.0, 10.0), (1.0, 40.0))), *runup_streams())
    assert checks(report)[0] == 'pinion_speed'
    mismatch = report.mismatches[0]
    assert mismatch.measured / mismatch.expected - 1.0 > 0.05
    # the same data within 5 % of a 10 -> 52 Hz profile passes
    assert check_edges(config_with(((0.0, 10.0), (1.0, 52.0))), *runup_streams()).ok


def test_the_te_stream_of_a_runup_is_checked_against_the_profile():
    t = ramp_times(N, 10.0, 50.0, 1.0)
    index = np.arange(t.size)
    te = 1e-5 * np.sin(2 * np.pi * Z1 * index / N)  # the mesh order, as a gear pair's TE
    assert check_te_stream(config_with(RAMP), index, t - t[0], te).ok
    refused = check_te_stream(config_with((), 10.0), index, t - t[0], te)
    assert checks(refused)[0] == 'pinion_speed'
    assert 'a constant 10 Hz' in refused.line()
    # a window from the middle of the run (0.5 .. 0.6 s, 20.0 .. 26.4 revolutions): its
    # indices place it on the profile, whatever its time origin
    middle = (t >= 0.5) & (t < 0.6)
    assert check_te_stream(config_with(RAMP), index[middle], t[middle] - t[middle][0],
                           te[middle]).ok


def _batches(name: str, ticks: np.ndarray, size: int) -> list[EdgeBatch]:
    return [EdgeBatch(name, i, ticks[i:i + size]) for i in range(0, ticks.size, size)]


@pytest.mark.parametrize(('profile', 'speed_hz', 'speed_off'),
                         [(RAMP, 10.0, False), ((), 10.0, True)])
def test_live_checks_follow_the_profile_batch_by_batch(profile, speed_hz, speed_off):
    pinion, gear = runup_streams()
    live = LiveChecks(config_with(profile, speed_hz))
    found: set[str] = set()
    # 10 ms batches at 30 Hz (the twin's default), both streams interleaved
    for p, g in zip(_batches('pinion', pinion, 750), _batches('gear', gear, 500), strict=False):
        for batch in (p, g):
            found |= set(checks(live.push(batch)))
    assert found <= {'pinion_speed', 'gear_speed'}  # never a contradiction of the rig
    assert ('pinion_speed' in found) == speed_off


def test_a_harmonic_whose_phase_turns_through_a_resonance_keeps_its_mesh_order():
    # in a run-up a harmonic crossing a resonance turns its phase by pi (the receptance's):
    # over 150 revolutions that splits its line, and the strongest bin lies one bin (1/150
    # order) beside 2 z1 = 32. A profile config accepts it; a steady config does not.
    revs, n = 150, 150 * N
    i = np.arange(n)
    phase = np.pi * (1 + np.tanh((i - n / 2) / (n / 20))) / 2
    te = 1e-5 * np.sin(2 * np.pi * 2 * Z1 * i / N + phase) + 3e-6 * np.sin(2 * np.pi * Z1 * i / N)
    runup = check_mesh_order(config_with(RAMP), te)
    assert runup.ok
    assert abs(runup.measured['te_strongest_order'] - 2 * Z1) == pytest.approx(1 / revs)
    assert checks(check_mesh_order(config_with((), 30.0), te)) == ['mesh_order']
    # a wrong tooth count is still caught with the profile: z1 = 20 (20/30) puts 32 off 40
    pair = dataclasses.replace(RigConfig.fzg_default().gear_pair, pinion_teeth=20,
                               gear_teeth=30)
    wrong = dataclasses.replace(config_with(RAMP), gear_pair=pair)
    assert checks(check_mesh_order(wrong, te)) == ['mesh_order']


def test_a_coast_down_that_follows_its_profile_passes_and_a_runup_config_refuses_it():
    pinion, gear = runup_streams(50.0, 10.0, 1.0)  # 50 -> 10 Hz in 1 s
    assert check_edges(config_with(((0.0, 50.0), (1.0, 10.0)), 50.0), pinion, gear).ok
    refused = check_edges(config_with(RAMP), pinion, gear)
    assert checks(refused)[0] == 'pinion_speed'
    # its first revolution turns at ~49 Hz where the run-up's profile says ~11.7 Hz
    assert refused.mismatches[0].measured > 3 * refused.mismatches[0].expected
