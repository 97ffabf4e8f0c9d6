"""Config-against-data checks on edge streams built from first principles.

Each stream is the latched count floor(t_k f_timer) mod 2**bits of line k of an N-line disk
turning at f, t_k = k / (N f): the expected speeds and ratios follow from the numbers alone.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from gear_encoders.consistency import (
    MAX_PINION_SPEED_HZ,
    LiveChecks,
    check_edges,
    check_te,
    check_te_stream,
    edge_rate,
    te_limit_m,
)
from gear_msgs_py.messages import EdgeBatch
from gear_msgs_py.rig_config import RigConfig

F_TIMER = 80e6
Z1, Z2, N = 16, 24, 2500
CONFIG = RigConfig.fzg_default()


def ticks(lines: int, speed_hz: float, seconds: float, bits: int = 32) -> np.ndarray:
    """Latched counts of an ideal disk of `lines` lines at `speed_hz` for `seconds`."""
    k = np.arange(int(lines * speed_hz * seconds))
    return (np.floor(k / (lines * speed_hz) * F_TIMER).astype(np.int64) + 12345) % (1 << bits)


def streams(speed_hz: float = 30.0, seconds: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Pinion and gear streams of the 16/24 pair with 2500-line disks."""
    return ticks(N, speed_hz, seconds), ticks(N, speed_hz * Z1 / Z2, seconds)


def with_lines(config: RigConfig, name: str, lines: int) -> RigConfig:
    encoders = tuple(dataclasses.replace(e, pulses_per_rev=lines) if e.name == name else e
                     for e in config.encoders)
    return dataclasses.replace(config, encoders=encoders)


def with_speed(config: RigConfig, speed_hz: float) -> RigConfig:
    return dataclasses.replace(config, operating_point=dataclasses.replace(
        config.operating_point, pinion_speed_hz=speed_hz))


def checks(report) -> list[str]:
    return [m.check for m in report.mismatches]


def test_consistent_streams_pass_and_the_speeds_are_measured():
    report = check_edges(CONFIG, *streams())
    assert report.ok, report.line()
    assert report.measured['pinion_speed_hz'] == pytest.approx(30.0, rel=1e-5)
    assert report.measured['gear_speed_hz'] == pytest.approx(20.0, rel=1e-5)
    assert report.measured['edge_rate_ratio'] == pytest.approx(2 / 3, rel=1e-5)


def test_a_pinion_line_count_of_2000_is_caught_with_both_speeds_named():
    report = check_edges(with_lines(CONFIG, 'pinion', 2000), *streams())
    assert checks(report) == ['pinion_speed', 'edge_rate_ratio']
    speed = report.mismatches[0]
    # 75000 edges/s over 2000 lines: 37.5 Hz, where the config says 30 Hz
    assert (speed.measured, speed.expected) == (pytest.approx(37.5, rel=1e-5), 30.0)
    assert '37.5 Hz' in speed.message and '30 Hz' in speed.message
    assert '2500 edges per revolution' in speed.message
    ratio = report.mismatches[1]
    assert ratio.expected == pytest.approx(16 * 2500 / (24 * 2000))


def test_a_gear_line_count_of_2400_is_caught_by_the_ratio_alone():
    report = check_edges(with_lines(CONFIG, 'gear', 2400), *streams())
    # the gear speed reads 50000 / 2400 = 20.83 Hz against 20 Hz: 4.2 %, inside the 5 % of a
    # drive's slip; the ratio 2/3 against 16 * 2400 / (24 * 2500) = 0.64 is 4 % off
    assert checks(report) == ['edge_rate_ratio']
    assert report.mismatches[0].measured == pytest.approx(2 / 3, rel=1e-5)
    assert report.mismatches[0].expected == pytest.approx(0.64)
    assert '0.64' in report.mismatches[0].message and '0.66667' in report.mismatches[0].message


def test_swapped_tooth_counts_are_caught():
    pair = dataclasses.replace(CONFIG.gear_pair, pinion_teeth=Z2, gear_teeth=Z1)
    report = check_edges(dataclasses.replace(CONFIG, gear_pair=pair), *streams())
    assert checks(report) == ['gear_speed', 'edge_rate_ratio']
    assert report.mismatches[0].expected == pytest.approx(30.0 * 24 / 16)
    assert report.mismatches[0].measured == pytest.approx(20.0, rel=1e-5)
    assert report.mismatches[1].expected == pytest.approx(1.5)


@pytest.mark.parametrize('config_hz, ok', [(30.9, True), (29.1, True), (31.8, False),
                                           (28.2, False)])
def test_speed_tolerance_is_5_percent(config_hz, ok):
    report = check_edges(with_speed(CONFIG, config_hz), *streams())
    assert report.ok is ok
    if not ok:
        assert checks(report) == ['pinion_speed', 'gear_speed']  # the ratio still holds


def test_missing_and_spurious_edges_do_not_bias_the_rate():
    pinion, gear = streams(seconds=1.0)
    rng = np.random.default_rng(7)
    kept = np.sort(rng.choice(pinion.size, int(0.98 * pinion.size), replace=False))
    lossy = pinion[kept]  # 2 % of the edges missing
    extra = rng.choice(gear.size - 1, gear.size // 100, replace=False)
    bounced = np.sort(np.concatenate([gear, gear[extra] + 200]))  # 1 % spurious, 200 counts late
    rate = edge_rate(lossy, 32, F_TIMER)
    assert rate.edges_per_s == pytest.approx(75000, rel=1e-4)
    report = check_edges(CONFIG, lossy, bounced)
    assert report.ok, report.line()
    assert report.measured['edge_rate_ratio'] == pytest.approx(2 / 3, rel=1e-4)


def test_batches_are_read_in_order_and_a_dropped_batch_does_not_count():
    pinion, gear = streams()
    batches = [EdgeBatch('pinion', i, pinion[i:i + 750]) for i in range(0, pinion.size, 750)]
    del batches[5]  # a lost message: one long interval, left out with its time
    report = check_edges(CONFIG, batches, [EdgeBatch('gear', 0, gear)])
    assert report.ok, report.line()
    assert report.measured['pinion_speed_hz'] == pytest.approx(30.0, rel=1e-5)


def test_a_counter_narrower_than_the_config_says_is_caught():
    # a 16-bit counter wraps every 65536 counts (0.82 ms): each wrap reads as a step of about
    # 2**32 counts on the configured 32-bit counter
    pinion, gear = ticks(N, 30.0, 0.5, bits=16), ticks(N, 20.0, 0.5, bits=16)
    report = check_edges(CONFIG, pinion, gear)
    wraps = [m for m in report.mismatches if m.check == 'counter_wrap']
    assert [m.measured for m in wraps] == [16.0, 16.0] and wraps[0].expected == 32.0


def test_a_count_going_backwards_is_no_narrow_counter():
    pinion, gear = streams()
    glitch = pinion.copy()
    glitch[1000] = glitch[999] - 50  # one count latched before its predecessor
    assert check_edges(CONFIG, glitch, gear).ok
    wrapped = (pinion + (1 << 32) - int(pinion[3000])) % (1 << 32)  # a real 32-bit wrap
    assert check_edges(CONFIG, wrapped, gear).ok


def test_batches_latched_by_another_counter_width_are_caught():
    pinion, gear = streams()
    report = check_edges(CONFIG, [EdgeBatch('pinion', 0, pinion % (1 << 24), 24)],
                         [EdgeBatch('gear', 0, gear)])
    assert 'counter_bits' in checks(report)


def test_a_counter_that_wraps_between_two_edges_is_refused():
    # 8 bits at 80 MHz wrap every 3.2 us; a 2500-line pinion at 30 Hz gives an edge every 13.3 us
    config = dataclasses.replace(CONFIG, timer=dataclasses.replace(CONFIG.timer, counter_bits=8))
    report = check_edges(config, np.empty(0, np.int64), np.empty(0, np.int64))
    period = [m for m in report.mismatches if m.check == 'counter_period']
    assert period and period[0].measured == pytest.approx(1 / 75000)
    assert period[0].expected == pytest.approx(0.5 * 256 / 80e6)


def test_a_speed_the_rig_cannot_run_is_refused():
    # 500 lines configured for a 2500-line pinion: 75000 edges/s read as 150 Hz, beyond the
    # rig's 100 Hz
    report = check_edges(with_lines(CONFIG, 'pinion', 500), *streams())
    assert checks(report) == ['pinion_speed', 'edge_rate_ratio', 'rig_speed']
    assert report.mismatches[-1].measured == pytest.approx(150.0, rel=1e-5)
    assert report.mismatches[-1].expected == MAX_PINION_SPEED_HZ == 100.0


def test_a_stream_at_the_top_speed_passes_within_the_speed_tolerance():
    # The rig's top speed measured a few parts in 1e5 high (one-revolution windows of the twin's
    # 100 Hz bags read 100.003 Hz): within the 5 % of every other speed check, so not refused.
    report = check_edges(with_speed(CONFIG, 100.0), *streams(100.003, 0.2))
    assert report.ok, report.line()
    index = np.arange(50_000, dtype=np.int64)
    time_s = index / (N * 100.003)
    te = 1e-5 * np.cos(2 * np.pi * Z1 * index / N)
    assert check_te_stream(with_speed(CONFIG, 100.0), index, time_s, te).ok


def test_a_stream_well_above_the_top_speed_is_still_refused():
    # 2273 lines configured for a 2500-line pinion at 100 Hz: read as 110 Hz, 10 % above the rig.
    report = check_edges(with_lines(with_speed(CONFIG, 100.0), 'pinion', 2273),
                         *streams(100.0, 0.2))
    limit = [m for m in report.mismatches if m.check == 'rig_speed']
    assert limit and limit[0].measured == pytest.approx(100.0 * 2500 / 2273, rel=1e-4)
    assert '109.98' in limit[0].message  # enough digits to tell it from the limit


def test_te_limit_is_a_tenth_of_the_base_pitch():
    rb1 = 0.036 * math.cos(math.radians(20.0))  # FZG C: r = 72 mm / 2, alpha 20 deg
    assert te_limit_m(CONFIG) == pytest.approx(0.1 * 2 * math.pi * rb1 / 16)
    t = np.linspace(0, 1, 1000)
    fine = 50e-6 / rb1 * np.sin(2 * np.pi * 10 * t)  # 100 um peak-to-peak
    assert check_te(CONFIG, fine).ok
    assert check_te(CONFIG, fine).measured['te_peak_to_peak_m'] == pytest.approx(100e-6, rel=1e-3)
    ramp = 1.6 / rb1 * t  # the 1.6 m "TE" of a wrong line count
    report = check_te(CONFIG, ramp)
    assert checks(report) == ['te_peak_to_peak']
    assert report.mismatches[0].measured == pytest.approx(1.6)
    # NaN samples are no contradiction of the config (the analysis refuses them by name)
    assert check_te(CONFIG, np.array([0.0, np.nan, 1e-6])).ok


def test_te_stream_speed_is_checked_from_its_sample_rate():
    index = np.arange(75000)
    time_s = index / 75000.0  # one sample per edge of a 2500-line pinion at 30 Hz
    te = np.zeros(index.size)
    assert check_te_stream(CONFIG, index, time_s, te).ok
    report = check_te_stream(with_lines(CONFIG, 'pinion', 2000), index, time_s, te)
    assert checks(report) == ['pinion_speed']
    assert report.mismatches[0].measured == pytest.approx(37.5)


def _batches(name: str, ticks_: np.ndarray, size: int) -> list[EdgeBatch]:
    return [EdgeBatch(name, i, ticks_[i:i + size]) for i in range(0, ticks_.size, size)]


def test_live_checks_judge_each_batch_and_catch_a_lying_config():
    pinion, gear = streams()
    honest, lying = LiveChecks(CONFIG), LiveChecks(with_lines(CONFIG, 'pinion', 2000))
    for p, g in zip(_batches('pinion', pinion, 750), _batches('gear', gear, 500), strict=False):
        for batch in (p, g):
            assert honest.push(batch).ok
            found = checks(lying.push(batch))
    assert found == ['pinion_speed', 'edge_rate_ratio']


def test_a_batch_with_no_span_shared_with_the_other_stream_is_not_judged():
    # the first batch of a stream, or one after the other stream fell silent, has no edges of
    # the other shaft over its counts: no edge-rate ratio, so no verdict on the config either
    pinion, gear = streams()
    live = LiveChecks(with_lines(CONFIG, 'pinion', 2000))
    first = live.push(EdgeBatch('pinion', 0, pinion[:750]))
    assert not first.ratio_judged and 'edge_rate_ratio' not in checks(first)
    later = live.push(EdgeBatch('gear', 0, gear[:500]))  # over the pinion's counts: judged
    assert later.ratio_judged and 'edge_rate_ratio' in checks(later)


@pytest.mark.parametrize('pinion_batch', [750, 30])
def test_live_checks_do_not_judge_the_ratio_of_a_stopping_shaft(pinion_batch):
    # uniform deceleration from 30 Hz to rest in 0.2 s: line k at t_k = T (1 - sqrt(1 - k / K)),
    # K = 30 x 0.2 / 2 revolutions of lines; both disks see the same motion. In windows of a
    # few tens of edges the two streams' end edges sample a changing speed up to an interval
    # apart (ratio off by up to 4 %): such windows are not judged
    def stopping(lines: int, rev_hz: float) -> np.ndarray:
        total = rev_hz * 0.2 / 2 * lines
        k = np.arange(int(total) - 1)
        return np.floor(0.2 * (1 - np.sqrt(1 - k / total)) * F_TIMER).astype(np.int64)

    live = LiveChecks(CONFIG)
    pinion, gear = stopping(N, 30.0), stopping(N, 20.0)
    found = set()
    for p, g in zip(_batches('pinion', pinion, pinion_batch),
                    _batches('gear', gear, pinion_batch * 2 // 3), strict=False):
        for batch in (p, g):
            found |= set(checks(live.push(batch)))
    assert 'pinion_speed' in found  # the stop is seen (a WARN in te_node)
    assert found <= {'pinion_speed', 'gear_speed'}  # never a contradiction of the config
