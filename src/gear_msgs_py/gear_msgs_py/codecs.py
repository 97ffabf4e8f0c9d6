"""Codecs: stream messages <-> CDR bytes of standard common_interfaces messages.

Every ``encode_<kind>`` returns the CDR bytes that rclpy publishes as they are
(``publisher.publish(bytes)``) and that bags store; every ``decode_<kind>`` accepts those bytes,
an rclpy message object or a rosbags-deserialised message. Arrays cross as whole buffers
(rosbags' CDR serialiser on numpy arrays, ``np.frombuffer`` on the way back), never element by
element.

Array layouts (also in docs/topics.md):

- edges, ``std_msgs/UInt32MultiArray``: one dimension whose label is
  ``edge_ticks;encoder=<pinion|gear>;first_index=<int>;counter_bits=<int>`` and size n; data are the
  n raw counts.
- tables (te, true_te, spectrum), ``std_msgs/Float64MultiArray``: two dimensions,
  ``<kind>;columns=<c1>,<c2>,...`` (size = number of columns, stride = columns x n) and
  ``sample`` (size n, stride n); data are the columns one after the other (row-major
  columns x samples). Integer columns (edge indices) are exact in float64 below 2**53.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from functools import cache
from typing import Any

import numpy as np

from gear_msgs_py.errors import CodecError, ConfigError
from gear_msgs_py.messages import (
    DiagnosticStatusData,
    EdgeBatch,
    Spectrum,
    TeBatch,
    TrueTeBatch,
    _Columns,
)
from gear_msgs_py.rig_config import RigConfig

_MAX_EXACT_INT = 2**53


@cache
def typestore() -> Any:
    """Return the rosbags type store of ROS 2 Jazzy (built once)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def _serialize(msg: Any) -> bytes:
    return bytes(typestore().serialize_cdr(msg, msg.__msgtype__))


def _deserialize(data: bytes | bytearray | memoryview, msgtype: str) -> Any:
    try:
        return typestore().deserialize_cdr(bytes(data), msgtype)
    except Exception as exc:  # rosbags raises assorted errors on corrupt CDR
        raise CodecError(f'bytes are not a valid {msgtype} CDR message: {exc}') from None


def _message(msg: Any, msgtype: str) -> Any:
    """Return a message-like object from CDR bytes, or ``msg`` itself if it already is one."""
    if isinstance(msg, bytes | bytearray | memoryview):
        return _deserialize(msg, msgtype)
    if not hasattr(msg, 'data'):
        raise CodecError(f'expected {msgtype} bytes or message, got {type(msg).__name__}')
    return msg


def _data_array(msg: Any, dtype: type) -> np.ndarray:
    """View a message's ``data`` sequence as a numpy array without per-element conversion."""
    data = msg.data
    if isinstance(data, np.ndarray):
        return np.ascontiguousarray(data, dtype=dtype)
    try:
        view = memoryview(data)  # rclpy gives array.array
    except TypeError:
        return np.asarray(data, dtype=dtype)
    return np.frombuffer(view, dtype=dtype) if view.nbytes else np.zeros(0, dtype=dtype)


def _parse_label(label: str, kind: str) -> dict[str, str]:
    head, *pairs = label.split(';')
    if head != kind:
        raise CodecError(f'array label {label!r} is not a {kind!r} layout')
    fields: dict[str, str] = {}
    for pair in pairs:
        key, sep, value = pair.partition('=')
        if not sep:
            raise CodecError(f'array label {label!r} has a malformed field {pair!r}')
        fields[key] = value
    return fields


def _int_field(fields: dict[str, str], key: str, label: str) -> int:
    try:
        return int(fields[key])
    except (KeyError, ValueError):
        raise CodecError(f'array label {label!r} lacks an integer {key!r}') from None


# --- rig configuration -------------------------------------------------------------------------


def encode_config(config: RigConfig) -> bytes:
    """Encode a rig configuration as ``std_msgs/String`` holding its JSON."""
    types = typestore().types
    return _serialize(types['std_msgs/msg/String'](data=config.to_json()))


def decode_config(msg: Any) -> RigConfig:
    """Decode a ``std_msgs/String`` rig configuration.

    Raises:
        CodecError: not a String message.
        ConfigError: the JSON is not a valid rig config of a known schema version.
    """
    text = _message(msg, 'std_msgs/msg/String').data
    if not isinstance(text, str):
        raise CodecError(f'rig config data must be a string, got {type(text).__name__}')
    return RigConfig.from_json(text)


# --- encoder edges -----------------------------------------------------------------------------


def encode_edges(batch: EdgeBatch) -> bytes:
    """Encode one encoder's edge batch as ``std_msgs/UInt32MultiArray``."""
    types = typestore().types
    n = len(batch.edge_ticks)
    label = (
        f'edge_ticks;encoder={batch.encoder};first_index={batch.first_index};'
        f'counter_bits={batch.counter_bits}'
    )
    dim = types['std_msgs/msg/MultiArrayDimension'](label=label, size=n, stride=n)
    layout = types['std_msgs/msg/MultiArrayLayout'](dim=[dim], data_offset=0)
    return _serialize(types['std_msgs/msg/UInt32MultiArray'](layout=layout, data=batch.edge_ticks))


def decode_edges(msg: Any) -> EdgeBatch:
    """Decode an edge batch.

    Raises:
        CodecError: wrong type, layout or size.
    """
    msg = _message(msg, 'std_msgs/msg/UInt32MultiArray')
    dims = msg.layout.dim
    if len(dims) != 1 or msg.layout.data_offset != 0:
        raise CodecError('edge message must have exactly one dimension and data_offset 0')
    label = dims[0].label
    fields = _parse_label(label, 'edge_ticks')
    ticks = _data_array(msg, np.uint32)
    if dims[0].size != len(ticks):
        raise CodecError(f'edge message declares {dims[0].size} edges but carries {len(ticks)}')
    return EdgeBatch(
        encoder=fields.get('encoder', ''),
        first_index=_int_field(fields, 'first_index', label),
        edge_ticks=ticks,
        counter_bits=_int_field(fields, 'counter_bits', label),
    )


# --- tables: TE, ground truth, spectrum --------------------------------------------------------


def _encode_table(table: _Columns, kind: str) -> bytes:
    types = typestore().types
    names = [name for name, _ in table.COLUMNS]
    n = len(table)
    columns = [np.asarray(getattr(table, name), dtype=np.float64) for name in names]
    for name, (_, dtype) in zip(names, table.COLUMNS, strict=True):
        integer = np.issubdtype(dtype, np.integer)
        if integer and n and np.abs(getattr(table, name)).max() >= _MAX_EXACT_INT:
            raise CodecError(f'{kind} column {name} exceeds 2**53 and cannot travel as float64')
    data = np.concatenate(columns) if columns else np.zeros(0)
    dim_type = types['std_msgs/msg/MultiArrayDimension']
    dims = [
        dim_type(label=f'{kind};columns={",".join(names)}', size=len(names), stride=len(names) * n),
        dim_type(label='sample', size=n, stride=n),
    ]
    layout = types['std_msgs/msg/MultiArrayLayout'](dim=dims, data_offset=0)
    return _serialize(types['std_msgs/msg/Float64MultiArray'](layout=layout, data=data))


def _decode_table(msg: Any, kind: str, cls: type[_Columns]) -> Any:
    msg = _message(msg, 'std_msgs/msg/Float64MultiArray')
    dims = msg.layout.dim
    if len(dims) != 2 or msg.layout.data_offset != 0:
        raise CodecError(f'{kind} message must have two dimensions and data_offset 0')
    label = dims[0].label
    fields = _parse_label(label, kind)
    expected = [name for name, _ in cls.COLUMNS]
    if fields.get('columns', '').split(',') != expected:
        raise CodecError(f'{kind} message columns {fields.get("columns")!r}, expected {expected}')
    n = dims[1].size
    data = _data_array(msg, np.float64)
    if dims[0].size != len(expected) or len(data) != len(expected) * n:
        raise CodecError(
            f'{kind} message declares {dims[0].size} x {n} values but carries {len(data)}'
        )
    columns = []
    for i, (name, dtype) in enumerate(cls.COLUMNS):
        column = data[i * n:(i + 1) * n]
        if np.issubdtype(dtype, np.integer):
            if not np.all(np.isfinite(column)) or np.any(column != np.round(column)):
                raise CodecError(f'{kind} column {name} must hold integers')
            column = column.astype(dtype)
        columns.append(column)
    return cls(*columns)


def encode_te(batch: TeBatch) -> bytes:
    """Encode TE samples as ``std_msgs/Float64MultiArray`` (columns edge_index, time_s, te_rad)."""
    return _encode_table(batch, 'te')


def decode_te(msg: Any) -> TeBatch:
    """Decode TE samples (CodecError on a wrong layout)."""
    return _decode_table(msg, 'te', TeBatch)


def encode_true_te(batch: TrueTeBatch) -> bytes:
    """Encode ground-truth TE (columns time_s, pinion_angle_rad, te_rad)."""
    return _encode_table(batch, 'true_te')


def decode_true_te(msg: Any) -> TrueTeBatch:
    """Decode ground-truth TE (CodecError on a wrong layout)."""
    return _decode_table(msg, 'true_te', TrueTeBatch)


def encode_spectrum(spectrum: Spectrum) -> bytes:
    """Encode a TE spectrum (columns frequency_hz, amplitude, first_edge_index)."""
    return _encode_table(spectrum, 'te_spectrum')


def decode_spectrum(msg: Any) -> Spectrum:
    """Decode a TE spectrum (CodecError on a wrong layout)."""
    return _decode_table(msg, 'te_spectrum', Spectrum)


# --- diagnostics and clock ---------------------------------------------------------------------


def _stamp(t_ns: int) -> Any:
    return typestore().types['builtin_interfaces/msg/Time'](sec=t_ns // 10**9, nanosec=t_ns % 10**9)


def encode_diagnostics(statuses: Sequence[DiagnosticStatusData], stamp_ns: int) -> bytes:
    """Encode statuses as one ``diagnostic_msgs/DiagnosticArray`` stamped ``stamp_ns``."""
    types = typestore().types
    status_type = types['diagnostic_msgs/msg/DiagnosticStatus']
    key_value = types['diagnostic_msgs/msg/KeyValue']
    items = []
    for s in statuses:
        if not 0 <= s.level <= 3:
            raise CodecError(f'diagnostic level must be 0..3, got {s.level}')
        items.append(status_type(
            level=s.level, name=s.name, message=s.message, hardware_id=s.hardware_id,
            values=[key_value(key=k, value=v) for k, v in s.values],
        ))
    header = types['std_msgs/msg/Header'](stamp=_stamp(stamp_ns), frame_id='')
    return _serialize(types['diagnostic_msgs/msg/DiagnosticArray'](header=header, status=items))


def decode_diagnostics(msg: Any) -> list[DiagnosticStatusData]:
    """Decode a DiagnosticArray into plain statuses (levels as ints)."""
    if isinstance(msg, bytes | bytearray | memoryview):
        msg = _deserialize(msg, 'diagnostic_msgs/msg/DiagnosticArray')
    if not hasattr(msg, 'status'):
        raise CodecError(f'expected a DiagnosticArray, got {type(msg).__name__}')
    out = []
    for s in msg.status:
        level = s.level
        level = level[0] if isinstance(level, bytes | bytearray) else int(level)
        out.append(DiagnosticStatusData(
            name=s.name, level=level, message=s.message, hardware_id=s.hardware_id,
            values=tuple((kv.key, kv.value) for kv in s.values),
        ))
    return out


def encode_clock(t_ns: int) -> bytes:
    """Encode ``rosgraph_msgs/Clock`` at ``t_ns``."""
    return _serialize(typestore().types['rosgraph_msgs/msg/Clock'](clock=_stamp(t_ns)))


def decode_clock(msg: Any) -> int:
    """Decode ``rosgraph_msgs/Clock`` into nanoseconds."""
    if isinstance(msg, bytes | bytearray | memoryview):
        msg = _deserialize(msg, 'rosgraph_msgs/msg/Clock')
    return int(msg.clock.sec) * 10**9 + int(msg.clock.nanosec)


def values_to_pairs(values: dict[str, Any]) -> tuple[tuple[str, str], ...]:
    """Turn a dict of results into DiagnosticStatus key/value strings (JSON for non-strings)."""
    return tuple(
        (key, value if isinstance(value, str) else json.dumps(value, sort_keys=True))
        for key, value in values.items()
    )


ENCODERS = {
    'config': encode_config,
    'edges': encode_edges,
    'te': encode_te,
    'true_te': encode_true_te,
    'spectrum': encode_spectrum,
    'clock': encode_clock,
}
DECODERS = {
    'config': decode_config,
    'edges': decode_edges,
    'te': decode_te,
    'true_te': decode_true_te,
    'spectrum': decode_spectrum,
    'diagnostics': decode_diagnostics,
    'clock': decode_clock,
}
DECODE_ERRORS = (CodecError, ConfigError)


def decode(kind: str, msg: Any) -> Any:
    """Decode ``msg`` as the contract kind ``kind`` (a key of DECODERS)."""
    try:
        decoder = DECODERS[kind]
    except KeyError:
        raise CodecError(f'unknown message kind {kind!r}') from None
    return decoder(msg)

