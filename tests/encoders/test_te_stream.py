"""Streaming reconstruction equals the whole-record one, bit for bit, for any chunking."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from te_analytic import CONFIG, Harmonics, analytic_run, split

from gear_encoders.reconstruct import reconstruct
from gear_encoders.stream import StreamingReconstructor
from gear_twin_sim.encoder_imperfections import EncoderImperfections

FAULTY = EncoderImperfections(
    graduation_error_rms_rad=2e-5,
    eccentricity_rad=5e-5,
    timer_jitter_rms_s=3e-9,
    missing_edge_probability=3e-3,
    spurious_edge_probability=3e-3,
)
RUN = analytic_run(30.0, 0.03, Harmonics(480.0, (4e-5, 1e-5), (0.0, 2.0)),
                   imperfections={'pinion': FAULTY, 'gear': FAULTY}, seed=11)
# a dropped pinion message and a dropped gear message as well
_PINION_MESSAGES = split(RUN.pinion, [300, 1200, 80])
_GEAR_MESSAGES = split(RUN.gear, [600, 40])
PINION = _PINION_MESSAGES[:1] + _PINION_MESSAGES[2:]
GEAR = _GEAR_MESSAGES[:1] + _GEAR_MESSAGES[2:]


def _stream(interpolation, pinion_sizes, gear_sizes, order):
    stream = StreamingReconstructor(CONFIG, interpolation=interpolation)
    pinion = [piece for batch in PINION for piece in split(batch, pinion_sizes)]
    gear = [piece for batch in GEAR for piece in split(batch, gear_sizes)]
    updates = []
    choices = iter(order)
    while pinion or gear:
        take_pinion = bool(pinion) and (not gear or next(choices, True))
        updates.append(stream.push_pinion(pinion.pop(0)) if take_pinion
                       else stream.push_gear(gear.pop(0)))
    return updates


BATCH = {name: reconstruct(PINION, GEAR, CONFIG, interpolation=name)
         for name in ('linear', 'cubic')}


@settings(max_examples=25, deadline=None, derandomize=True)
@given(
    interpolation=st.sampled_from(['linear', 'cubic']),
    pinion_sizes=st.lists(st.integers(1, 700), min_size=1, max_size=12),
    gear_sizes=st.lists(st.integers(1, 700), min_size=1, max_size=12),
    order=st.lists(st.booleans(), max_size=60),
)
def test_streaming_equals_batch_for_any_chunking(interpolation, pinion_sizes, gear_sizes, order):
    updates = _stream(interpolation, pinion_sizes, gear_sizes, order)
    batch = BATCH[interpolation]
    for column in ('edge_index', 'time_s', 'te_rad'):
        streamed = np.concatenate([getattr(u.te, column) for u in updates])
        assert np.array_equal(streamed, getattr(batch, column)), column
    streamed_events = [e for u in updates for e in u.events]
    for encoder in ('pinion', 'gear'):
        assert ([e for e in streamed_events if e.encoder == encoder]
                == [e for e in batch.events if e.encoder == encoder])
    excluded = np.concatenate([u.excluded_edge_index for u in updates])
    assert np.array_equal(excluded, batch.excluded_edge_index)


def test_the_property_data_holds_every_fault_kind():
    kinds = {(e.encoder, e.kind) for e in BATCH['linear'].events}
    assert {('pinion', 'gap'), ('gear', 'gap'), ('pinion', 'missing'), ('gear', 'missing'),
            ('pinion', 'spurious'), ('gear', 'spurious')} <= kinds
    # all but the 1200 dropped pinion edges, 40 x 1.5 samples of the gear gap and a few faults
    assert BATCH['linear'].te_rad.size >= len(RUN.pinion) - 1200 - 60 - 30


def test_events_are_plain_data():
    event = BATCH['linear'].events[0]
    assert set(event.to_dict()) == {'kind', 'encoder', 'first_edge_index', 'last_edge_index',
                                    'count', 'message'}
    assert all(isinstance(v, (str, int)) for v in event.to_dict().values())


def test_a_stalled_gear_stream_shows_as_pending_pinion_edges():
    stream = StreamingReconstructor(CONFIG)
    first, rest = split(RUN.gear, [300])
    stream.push_gear(first)
    stream.push_pinion(RUN.pinion)
    waiting, _ = stream.pending_edges
    # 300 gear edges cover about 450 of the pinion edges: the others wait for the gear
    assert len(RUN.pinion) - 500 < waiting < len(RUN.pinion) - 400
    stream.push_gear(rest)
    assert stream.pending_edges[0] <= 3


def test_a_reconstructor_joining_a_running_stream_numbers_samples_as_from_edge_0():
    # a te_node restarted mid-run: its samples keep the pinion edge numbering of the stream, so
    # tooth indices stay right, and its TE equals the whole-record TE up to the fixed offset
    clean = analytic_run(30.0, 0.1, Harmonics(480.0, (4e-5, 1e-5), (0.0, 2.0)))
    whole = reconstruct(clean.pinion, clean.gear, CONFIG)
    late = StreamingReconstructor(CONFIG)
    pinion_join, gear_join = 3001, 2003
    te = []
    for part in split(clean.pinion, [pinion_join])[1:]:
        te.append(late.push_pinion(part).te)
    for part in split(clean.gear, [gear_join])[1:]:
        te.append(late.push_gear(part).te)
    joined = [t for t in te if len(t)]
    index = np.concatenate([t.edge_index for t in joined])
    values = np.concatenate([t.te_rad for t in joined])
    assert index[0] >= pinion_join
    at = np.searchsorted(whole.edge_index, index)
    assert np.array_equal(whole.edge_index[at], index)
    difference = values - whole.te_rad[at]
    assert np.ptp(difference) < 1e-12  # a constant: the offset fixed at the first sample
