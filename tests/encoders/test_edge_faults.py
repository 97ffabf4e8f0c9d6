"""Missing, duplicated, spurious and backwards edges and dropped messages: detected, reported, and
TE outside the affected samples unchanged."""

from __future__ import annotations

import numpy as np
import pytest
from te_analytic import CONFIG, RB1, Harmonics, analytic_run, split, tick_bound_rad

from gear_encoders.counters import unwrap
from gear_encoders.errors import EncoderDataError
from gear_encoders.reconstruct import reconstruct
from gear_msgs_py.messages import EdgeBatch
from gear_twin_sim.encoder_imperfections import EncoderImperfections

TE = Harmonics(480.0, (4e-5, 2e-5), (0.3, 1.1))


@pytest.fixture(scope='module')
def run():
    return analytic_run(30.0, 0.05, TE)


@pytest.fixture(scope='module')
def clean(run):
    return reconstruct(run.pinion, run.gear, CONFIG)


def _with_ticks(batch: EdgeBatch, ticks: np.ndarray) -> EdgeBatch:
    return EdgeBatch(batch.encoder, batch.first_index, ticks, batch.counter_bits)


def _assert_unchanged_outside(clean, faulty, allowed: int) -> None:
    common, i_clean, i_faulty = np.intersect1d(clean.edge_index, faulty.edge_index,
                                               return_indices=True)
    assert clean.edge_index.size - common.size <= allowed
    np.testing.assert_array_equal(faulty.te_rad[i_faulty], clean.te_rad[i_clean])
    np.testing.assert_array_equal(faulty.time_s[i_faulty], clean.time_s[i_clean])


@pytest.mark.parametrize('encoder', ['pinion', 'gear'])
def test_a_deleted_edge_is_reported_as_missing_and_te_elsewhere_is_unchanged(run, clean, encoder):
    batch = getattr(run, encoder)
    ticks = np.delete(batch.edge_ticks, 1000)
    faulty = reconstruct(_with_ticks(run.pinion, ticks) if encoder == 'pinion' else run.pinion,
                         _with_ticks(run.gear, ticks) if encoder == 'gear' else run.gear, CONFIG)
    assert [(e.kind, e.encoder, e.count) for e in faulty.events] == [('missing', encoder, 1)]
    assert faulty.events[0].first_edge_index == 999
    # a lost pinion edge loses its own sample; a lost gear edge spoils the pinion samples in
    # the doubled gear interval (2 x 1.5 pinion edges per gear edge)
    _assert_unchanged_outside(clean, faulty, allowed=1 if encoder == 'pinion' else 3)


@pytest.mark.parametrize('encoder', ['pinion', 'gear'])
def test_a_duplicated_edge_is_dropped_as_spurious_and_te_elsewhere_is_unchanged(
    run, clean, encoder
):
    batch = getattr(run, encoder)
    ticks = np.insert(batch.edge_ticks, 700, batch.edge_ticks[700])
    faulty = reconstruct(_with_ticks(run.pinion, ticks) if encoder == 'pinion' else run.pinion,
                         _with_ticks(run.gear, ticks) if encoder == 'gear' else run.gear, CONFIG)
    assert [(e.kind, e.encoder, e.count) for e in faulty.events] == [('spurious', encoder, 1)]
    _assert_unchanged_outside(clean, faulty, allowed=1 if encoder == 'pinion' else 4)


def test_a_dropped_message_is_reported_as_a_gap_and_te_after_it_is_unchanged(run, clean):
    messages = split(run.pinion, [500] * 10)
    dropped = messages[:3] + messages[4:]
    faulty = reconstruct(dropped, run.gear, CONFIG)
    assert [(e.kind, e.first_edge_index, e.last_edge_index, e.count) for e in faulty.events] == [
        ('gap', 1500, 1999, 500)
    ]
    assert not np.any((faulty.edge_index >= 1500) & (faulty.edge_index < 2000))
    _assert_unchanged_outside(clean, faulty, allowed=500)


def test_a_dropped_gear_message_withholds_the_samples_it_spans(run, clean):
    messages = split(run.gear, [400] * 10)
    faulty = reconstruct(run.pinion, messages[:2] + messages[3:], CONFIG)
    assert [(e.kind, e.encoder, e.count) for e in faulty.events] == [('gap', 'gear', 400)]
    lost = clean.edge_index.size - faulty.edge_index.size
    assert 400 * 1.5 - 3 <= lost <= 400 * 1.5 + 3  # 1.5 pinion edges per gear edge
    _assert_unchanged_outside(clean, faulty, allowed=int(400 * 1.5 + 3))


def test_a_counter_going_backwards_is_reported_and_dropped(run, clean):
    ticks = run.pinion.edge_ticks.copy()
    ticks[900] = ticks[899] - 5
    faulty = reconstruct(_with_ticks(run.pinion, ticks), run.gear, CONFIG)
    kinds = [(e.kind, e.first_edge_index) for e in faulty.events]
    assert ('non_monotonic', 900) in kinds
    assert ('missing', 899) in kinds  # line 900 gave no usable edge
    _assert_unchanged_outside(clean, faulty, allowed=1)


def test_offline_unwrap_rejects_a_backwards_counter():
    with pytest.raises(EncoderDataError, match='backwards'):
        unwrap(np.array([10, 20, 15, 30], dtype=np.uint32), 32)
    np.testing.assert_array_equal(unwrap(np.array([250, 10, 30], dtype=np.uint32), 8),
                                  [250, 266, 286])


def test_simulated_missing_and_spurious_edges_are_all_found():
    imperfect = EncoderImperfections(missing_edge_probability=2e-3, spurious_edge_probability=2e-3)
    ideal = analytic_run(30.0, 0.1, TE)
    faulty = analytic_run(30.0, 0.1, TE, imperfections={'pinion': imperfect, 'gear': imperfect},
                          seed=7)
    missing = EncoderImperfections(missing_edge_probability=2e-3)
    spurious = EncoderImperfections(spurious_edge_probability=2e-3)
    only_missing = analytic_run(30.0, 0.1, TE, imperfections={'pinion': missing}, seed=7)
    only_spurious = analytic_run(30.0, 0.1, TE, imperfections={'pinion': spurious}, seed=7)
    lost = len(ideal.pinion) - len(only_missing.pinion)
    added = len(only_spurious.pinion) - len(ideal.pinion)
    assert lost > 5 and added > 5
    assert reconstruct(only_missing.pinion, ideal.gear, CONFIG).count('missing') == lost
    assert reconstruct(only_spurious.pinion, ideal.gear, CONFIG).count('spurious') == added
    result = reconstruct(faulty.pinion, faulty.gear, CONFIG)
    clean = reconstruct(ideal.pinion, ideal.gear, CONFIG)
    assert result.count('missing') > 5 and result.count('spurious') > 5
    common, i_clean, i_faulty = np.intersect1d(clean.edge_index, result.edge_index,
                                               return_indices=True)
    assert common.size >= 0.98 * clean.edge_index.size
    # the offsets differ (first samples differ), the dynamics must not
    difference = result.te_rad[i_faulty] - clean.te_rad[i_clean]
    assert np.ptp(difference) <= 2.0 * tick_bound_rad(30.0)


def test_a_long_signal_dropout_is_counted_over_the_speed_ripple_and_te_after_it_is_unchanged():
    # 10 um of TE at the mesh frequency makes the gear speed ripple by 0.7 %: the last interval
    # alone would miscount a 1000-line dropout by several lines; the revolution mean does not.
    te = Harmonics(480.0, (10e-6 / RB1,), (0.5,))
    run = analytic_run(30.0, 0.2, te)
    clean = reconstruct(run.pinion, run.gear, CONFIG)
    ticks = np.delete(run.gear.edge_ticks, np.arange(5000, 6000))  # same message: no index jump
    faulty = reconstruct(run.pinion, _with_ticks(run.gear, ticks), CONFIG)
    assert [(e.kind, e.encoder, e.count) for e in faulty.events] == [('gap', 'gear', 1000)]
    _assert_unchanged_outside(clean, faulty, allowed=1500 + 3)
