"""Property-based fuzzing (hypothesis) of every decoder, the config parser and the TE
reconstruction: arbitrary input gives a result or one of the documented error types, nothing
else, and never hangs (each example runs under hypothesis' deadline)."""

from __future__ import annotations

import contextlib
import json
import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gear_encoders.errors import EncoderDataError
from gear_encoders.stream import StreamingReconstructor
from gear_msgs_py import codecs
from gear_msgs_py.errors import CodecError, ConfigError, ContractError
from gear_msgs_py.messages import EdgeBatch, Spectrum, TeBatch, TrueTeBatch
from gear_msgs_py.rig_config import Encoder, GearPair, RigConfig, Timer

FUZZ = settings(max_examples=150, deadline=2000,
                suppress_health_check=[HealthCheck.too_slow])
CONFIG = RigConfig.fzg_default()
KINDS = sorted(codecs.DECODERS)


def _layout_message(kind_type: str, labels: list[str], sizes: list[int], strides: list[int],
                    offset: int, data: np.ndarray):
    types = codecs.typestore().types
    dims = [types['std_msgs/msg/MultiArrayDimension'](label=lab, size=size, stride=stride)
            for lab, size, stride in zip(labels, sizes, strides, strict=False)]
    layout = types['std_msgs/msg/MultiArrayLayout'](dim=dims, data_offset=offset)
    return types[kind_type](layout=layout, data=data)


@FUZZ
@given(kind=st.sampled_from(KINDS), data=st.binary(max_size=400))
def test_every_decoder_rejects_random_bytes_with_a_codec_error(kind, data):
    with contextlib.suppress(codecs.DECODE_ERRORS):
        codecs.decode(kind, data)


@FUZZ
@given(kind=st.sampled_from(KINDS), cut=st.integers(0, 2000), flip=st.integers(0, 2000),
       value=st.integers(0, 255))
def test_every_decoder_survives_truncated_and_corrupted_valid_messages(kind, cut, flip, value):
    valid = {
        'config': codecs.encode_config(CONFIG),
        'edges': codecs.encode_edges(EdgeBatch('pinion', 3, np.arange(10, dtype=np.uint32))),
        'te': codecs.encode_te(TeBatch(np.arange(5), np.arange(5) * 1e-3, np.zeros(5))),
        'true_te': codecs.encode_true_te(TrueTeBatch(*np.zeros((4, 3)))),
        'spectrum': codecs.encode_spectrum(Spectrum.of_window(np.arange(4.0), np.ones(4), 7)),
        'diagnostics': codecs.encode_diagnostics([], 5),
        'clock': codecs.encode_clock(12),
    }[kind]
    damaged = bytearray(valid[:cut % (len(valid) + 1)])
    if damaged:
        damaged[flip % len(damaged)] = value
    with contextlib.suppress(codecs.DECODE_ERRORS):
        codecs.decode(kind, bytes(damaged))


labels = st.one_of(
    st.text(max_size=60),
    st.builds(lambda e, f, b: f'edge_ticks;encoder={e};first_index={f};counter_bits={b}',
              st.sampled_from(['pinion', 'gear', 'x', '']),
              st.one_of(st.integers(-5, 2**70), st.text(max_size=5)),
              st.one_of(st.integers(-5, 100), st.text(max_size=5))),
)


@FUZZ
@given(label=labels, size=st.integers(0, 2**32 - 1), offset=st.integers(0, 3),
       ndims=st.integers(0, 3),
       ticks=st.lists(st.integers(0, 2**32 - 1), max_size=20))
def test_edge_decoder_rejects_any_wrong_layout_with_a_codec_error(label, size, offset, ndims,
                                                                   ticks):
    msg = _layout_message('std_msgs/msg/UInt32MultiArray', [label] * ndims, [size] * ndims,
                          [size] * ndims, offset, np.array(ticks, dtype=np.uint32))
    try:
        batch = codecs.decode_edges(codecs._serialize(msg))
    except CodecError:
        return
    assert len(batch) == size == len(ticks)  # accepted only when the layout is consistent
    assert int(batch.edge_ticks.max(initial=0)) < 2**batch.counter_bits


@FUZZ
@given(kind=st.sampled_from(['te', 'true_te', 'te_spectrum']),
       columns=st.text(max_size=40), size0=st.integers(0, 10), size1=st.integers(0, 10),
       values=st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=30))
def test_table_decoders_reject_any_wrong_layout_with_a_codec_error(kind, columns, size0, size1,
                                                                   values):
    msg = _layout_message('std_msgs/msg/Float64MultiArray',
                          [f'{kind};columns={columns}', 'sample'], [size0, size1],
                          [size0 * size1, size1], 0, np.array(values, dtype=np.float64))
    decoder = {'te': codecs.decode_te, 'true_te': codecs.decode_true_te,
               'te_spectrum': codecs.decode_spectrum}[kind]
    try:
        table = decoder(codecs._serialize(msg))
    except CodecError:
        return
    assert len(table) == size1 and len(values) == size0 * size1


json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-10**6, 10**6)
    | st.floats(allow_nan=False, allow_infinity=False) | st.text(max_size=8),
    lambda children: st.lists(children, max_size=4)
    | st.dictionaries(st.text(max_size=8), children, max_size=4),
    max_leaves=10,
)


def _paths(data, prefix=()):
    if isinstance(data, dict):
        for key, value in data.items():
            yield (*prefix, key)
            yield from _paths(value, (*prefix, key))
    elif isinstance(data, list):
        for i, value in enumerate(data):
            yield (*prefix, i)
            yield from _paths(value, (*prefix, i))


CONFIG_DICT = json.loads(CONFIG.to_json())
CONFIG_PATHS = [p for p in _paths(CONFIG_DICT) if p[0] != 'model']


@FUZZ
@given(path=st.sampled_from(CONFIG_PATHS), value=json_values, delete=st.booleans())
def test_config_parser_rejects_any_bad_field_with_a_config_error(path, value, delete):
    data = json.loads(CONFIG.to_json())
    parent = data
    for key in path[:-1]:
        parent = parent[key]
    if delete and isinstance(parent, dict):
        del parent[path[-1]]
    else:
        parent[path[-1]] = value
    try:
        config = RigConfig.from_json(json.dumps(data))
    except ConfigError:
        return
    # accepted: every validated number is finite and in its documented range
    assert config.gear_pair.pinion_teeth >= 5 and config.gear_pair.gear_teeth >= 5
    assert all(e.pulses_per_rev >= 1 for e in config.encoders)
    assert math.isfinite(config.operating_point.pinion_speed_hz)
    assert config.operating_point.pinion_speed_hz >= 0
    assert config.operating_point.pinion_torque_nm >= 0
    assert sorted(e.name for e in config.encoders) == ['gear', 'pinion']


@FUZZ
@given(text=st.one_of(st.text(max_size=200), st.binary(max_size=200)))
def test_config_parser_rejects_any_text_with_a_config_error(text):
    with contextlib.suppress(ConfigError):
        RigConfig.from_json(text)


small_configs = st.builds(
    lambda z1, z2, n1, n2, bits, f: RigConfig.fzg_default(
        gear_pair=GearPair(z1, z2, 4.5e-3, 0.349, 0.0, 0.014, (0.0, 0.0), 0.2, (0.05, 0.07)),
        encoders=(Encoder('pinion', 'pinion', n1, 3), Encoder('gear', 'gear', n2, 6)),
        timer=Timer(f, bits)),
    st.integers(5, 40), st.integers(5, 60), st.integers(1, 3000), st.integers(1, 3000),
    st.integers(8, 32), st.sampled_from([1e3, 1e6, 80e6]))

batches = st.lists(
    st.tuples(st.sampled_from(['pinion', 'gear']), st.integers(0, 5000),
              st.lists(st.integers(0, 2**32 - 1), max_size=60)),
    max_size=12)


@settings(max_examples=120, deadline=5000, suppress_health_check=[HealthCheck.too_slow])
@given(config=small_configs, messages=batches, interpolation=st.sampled_from(['linear', 'cubic']))
def test_te_reconstruction_takes_any_edge_stream_without_an_undocumented_error(
        config, messages, interpolation):
    stream = StreamingReconstructor(config, interpolation)
    mask = (1 << config.timer.counter_bits) - 1
    for encoder, first, ticks in messages:
        batch = EdgeBatch(encoder, first, np.array(ticks, dtype=np.uint64) & mask,
                          config.timer.counter_bits)
        try:
            update = (stream.push_pinion if encoder == 'pinion' else stream.push_gear)(batch)
        except (EncoderDataError, ContractError):
            continue
        assert np.all(np.isfinite(update.te.te_rad)) and np.all(np.isfinite(update.te.time_s))
        assert np.all(np.diff(update.te.edge_index) > 0)
