"""Simulated optical encoder: edge times against independent root finding and closed forms."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from gear_encoders.counters import unwrap
from gear_msgs_py.rig_config import Encoder, Timer
from gear_twin_sim.encoder_imperfections import EncoderImperfectionError, EncoderImperfections
from gear_twin_sim.encoder_model import EncoderModel, EncoderModelError

PINION = Encoder('pinion', 'pinion', 2500, 3)
OMEGA = 2 * np.pi * 30.0
A, F = 1e-3, 480.0  # a large angle ripple so that the history is far from linear


def _history(t):
    theta = 0.25 + OMEGA * t + A * np.sin(2 * np.pi * F * t)
    return theta, OMEGA + A * 2 * np.pi * F * np.cos(2 * np.pi * F * t)


def _exact_times(lines, t_end):
    def crossing(k):
        return brentq(lambda x: _history(x)[0] - 2 * np.pi * k / 2500, 0.0, t_end, xtol=1e-15)
    return np.array([crossing(k) for k in lines])


def test_edges_sit_where_the_angle_crosses_the_lines_to_far_below_a_tick():
    # a 1 THz timer resolves 1 ps; solver samples every 20 us (about 1.5 lines per sample)
    timer = Timer(1e12, 32)
    t = np.arange(0.0, 0.004, 20e-6)
    batch = EncoderModel(PINION, timer).push(t, *_history(t))
    first = int(np.floor(0.25 * 2500 / (2 * np.pi))) + 1
    lines = np.arange(first, first + len(batch))
    exact_ps = np.floor(_exact_times(lines[:60], t[-1]) * 1e12)
    got_ps = unwrap(batch.edge_ticks, 32)[:60]
    assert np.max(np.abs(got_ps - exact_ps)) <= 2  # within 2 ps
    assert len(batch) == int(np.floor(_history(t[-1:])[0][0] * 2500 / (2 * np.pi))) - first + 1


def test_ticks_are_the_floor_of_time_times_frequency_wrapped_to_the_counter_width():
    timer = Timer(80e6, 16)
    t = np.arange(0.0, 0.01, 5e-6)
    theta = 0.25 + OMEGA * t
    batch = EncoderModel(PINION, timer).push(t, theta, np.full_like(t, OMEGA))
    first = int(np.floor(0.25 * 2500 / (2 * np.pi))) + 1
    exact = ((first + np.arange(len(batch))) * 2 * np.pi / 2500 - 0.25) / OMEGA
    expected = np.floor(exact * 80e6).astype(np.int64) % 2**16
    assert batch.counter_bits == 16
    assert np.count_nonzero(batch.edge_ticks.astype(np.int64) != expected) <= 1


@pytest.mark.parametrize('chunks', [[1, 2, 3], [997], [5000, 1, 1, 2]])
def test_chunked_pushes_give_the_same_edges_as_one_push(chunks):
    imperfect = EncoderImperfections(1e-5, 1e-4, 0.3, 2e-9, 0.01, 0.01)
    t = np.arange(0.0, 0.05, 7e-6)
    theta, omega = _history(t)
    whole = EncoderModel(PINION, Timer(), imperfect, seed=5).push(t, theta, omega)
    model = EncoderModel(PINION, Timer(), imperfect, seed=5)
    cuts = np.cumsum(chunks * (t.size // sum(chunks) + 1))
    cuts = cuts[cuts < t.size]
    pieces = [model.push(t[a:b], theta[a:b], omega[a:b])
              for a, b in zip(np.r_[0, cuts], np.r_[cuts, t.size], strict=True)]
    assert [p.first_index for p in pieces] == list(np.cumsum([0] + [len(p) for p in pieces[:-1]]))
    np.testing.assert_array_equal(np.concatenate([p.edge_ticks for p in pieces]), whole.edge_ticks)


def _angle_deviation(imperfections, duration=0.2, seed=0):
    """Shaft angle at each latched edge minus the nominal line angle, constant speed."""
    t = np.arange(0.0, duration, 10e-6)
    theta = OMEGA * t + 1e-3
    timer = Timer()
    model = EncoderModel(PINION, timer, imperfections, seed=seed)
    batch = model.push(t, theta, np.full_like(t, OMEGA))
    times = (unwrap(batch.edge_ticks, 32) + 0.5) / timer.frequency_hz
    lines = np.arange(1, len(batch) + 1)
    return OMEGA * times + 1e-3 - 2 * np.pi * lines / 2500, lines


def test_graduation_errors_are_fixed_to_the_disk_and_have_the_stated_rms():
    deviation, _ = _angle_deviation(EncoderImperfections(graduation_error_rms_rad=2e-5))
    tick = OMEGA / 80e6
    assert np.sqrt(np.mean(deviation**2)) == pytest.approx(2e-5, rel=0.05)
    # the same lines one revolution later are displaced the same way (within two ticks)
    assert np.max(np.abs(deviation[2500:5000] - deviation[:2500])) <= 2 * tick


def test_eccentricity_modulates_edges_once_per_revolution():
    deviation, lines = _angle_deviation(
        EncoderImperfections(eccentricity_rad=1e-4, eccentricity_phase_rad=0.7))
    theta = 2 * np.pi * lines / 2500
    # the head reads theta + e sin(theta + phase): lines pass e sin(theta + phase) early
    np.testing.assert_allclose(deviation, -1e-4 * np.sin(theta + 0.7), atol=OMEGA / 80e6)


def test_timer_jitter_has_the_stated_rms():
    deviation, _ = _angle_deviation(EncoderImperfections(timer_jitter_rms_s=50e-9))
    assert np.std(deviation) / OMEGA == pytest.approx(50e-9, rel=0.05)


def test_missing_and_spurious_edges_occur_at_the_stated_rates():
    t = np.arange(0.0, 0.5, 10e-6)
    theta = OMEGA * t
    ideal = len(EncoderModel(PINION, Timer()).push(t, theta, np.full_like(t, OMEGA)))
    lossy = EncoderModel(PINION, Timer(), EncoderImperfections(missing_edge_probability=0.01))
    noisy = EncoderModel(PINION, Timer(), EncoderImperfections(spurious_edge_probability=0.01))
    lost = ideal - len(lossy.push(t, theta, np.full_like(t, OMEGA)))
    added = len(noisy.push(t, theta, np.full_like(t, OMEGA))) - ideal
    sigma = np.sqrt(ideal * 0.01)  # binomial
    assert abs(lost - 0.01 * ideal) <= 4 * sigma
    assert abs(added - 0.01 * ideal) <= 4 * sigma


def test_bad_angle_histories_are_rejected_with_a_clear_error():
    model = EncoderModel(PINION, Timer())
    t = np.arange(5) * 1e-5
    with pytest.raises(EncoderModelError, match='decreases'):
        model.push(t, np.array([0.0, 1e-3, 5e-4, 2e-3, 3e-3]), np.ones(5))
    with pytest.raises(EncoderModelError, match='1-D arrays of one length'):
        model.push(t, t[:4], t)
    model.push(t, OMEGA * t, np.full(5, OMEGA))
    with pytest.raises(EncoderModelError, match='not after the previous chunk'):
        model.push(t, OMEGA * t, np.full(5, OMEGA))


def test_imperfections_from_a_scenario_dict_reject_unknown_keys_and_bad_values():
    assert EncoderImperfections.from_dict({}).is_ideal
    assert EncoderImperfections.from_dict({'eccentricity_rad': 1e-4}).eccentricity_rad == 1e-4
    with pytest.raises(EncoderImperfectionError, match='unknown encoder imperfection keys'):
        EncoderImperfections.from_dict({'wobble': 1.0})
    with pytest.raises(EncoderImperfectionError, match='missing_edge_probability'):
        EncoderImperfections(missing_edge_probability=0.7)


def test_an_empty_chunk_gives_an_empty_batch_and_changes_nothing():
    t = np.arange(0.0, 0.002, 1e-5)
    theta, omega = _history(t)
    whole = EncoderModel(PINION, Timer()).push(t, theta, omega)
    model = EncoderModel(PINION, Timer())
    assert len(model.push(np.empty(0), np.empty(0), np.empty(0))) == 0
    first = model.push(t[:100], theta[:100], omega[:100])
    assert len(model.push(np.empty(0), np.empty(0), np.empty(0))) == 0
    rest = model.push(t[100:], theta[100:], omega[100:])
    np.testing.assert_array_equal(np.concatenate([first.edge_ticks, rest.edge_ticks]),
                                  whole.edge_ticks)


def test_imperfections_that_reorder_the_lines_are_rejected():
    with pytest.raises(EncoderModelError, match='out of order'):
        EncoderModel(PINION, Timer(), EncoderImperfections(graduation_error_rms_rad=2e-3))
