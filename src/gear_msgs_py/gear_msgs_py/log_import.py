"""Import measured encoder logs into a contract bag, so measured and simulated runs compare.

A measured run is two channels of raw counter values, latched at successive rising edges by the
rig's counter electronics (one channel per encoder, the same free-running timer), plus a rig
description. Accepted layouts, per channel file:

- ``csv``: text, one raw count per line (decimal, unsigned); blank lines and lines starting
  with ``#`` are ignored; an optional first line ``count`` (a header) is skipped.
- ``u32``: binary, little-endian unsigned 32-bit counts, back to back (``counter_bits`` <= 32).

The rig description is a rig config JSON (schema ``gear_twin/rig_config`` v1, see
docs/topics.md), giving tooth counts, encoder pulses per revolution, timer frequency and counter
width. Counts must lie below 2**counter_bits. The bag gets the config, latched, and the two edge
streams in batches of ``batch_edges`` with log times from the counts themselves (unwrapped).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gear_msgs_py.bag import BagWriter
from gear_msgs_py.errors import ContractError
from gear_msgs_py.messages import EdgeBatch
from gear_msgs_py.rig_config import RigConfig

FORMATS = ('csv', 'u32')


def read_counts(path: str | Path, fmt: str) -> np.ndarray:
    """Read one channel's raw counts.

    Raises:
        ContractError: unknown format, unreadable file, or a malformed value (line named).
    """
    path = Path(path)
    if fmt not in FORMATS:
        raise ContractError(f'log format must be one of {FORMATS}, got {fmt!r}')
    try:
        if fmt == 'u32':
            raw = path.read_bytes()
            if len(raw) % 4:
                raise ContractError(f'{path}: {len(raw)} bytes is not a whole number of uint32')
            return np.frombuffer(raw, dtype='<u4').astype(np.uint64)
        lines = path.read_text().splitlines()
    except OSError as exc:
        raise ContractError(f'cannot read {path}: {exc}') from None
    values = []
    for number, line in enumerate(lines, start=1):
        text = line.strip()
        if not text or text.startswith('#') or (number == 1 and text.lower() == 'count'):
            continue
        if not text.isdigit():
            raise ContractError(f'{path} line {number}: {text!r} is not an unsigned count')
        values.append(int(text))
    return np.array(values, dtype=np.uint64)


@dataclass(frozen=True)
class ImportReport:
    """What an import wrote."""

    bag: Path
    edges: dict[str, int]
    duration_s: float


def import_log(
    rig_file: str | Path,
    pinion_file: str | Path,
    gear_file: str | Path,
    out: str | Path,
    fmt: str = 'csv',
    batch_edges: int = 750,
) -> ImportReport:
    """Write a contract bag from a rig description and two channel files.

    Raises:
        ContractError: invalid rig description, counts out of the counter range, empty channel;
            BagError (a ContractError) when the bag cannot be written.
    """
    try:
        config = RigConfig.from_json(Path(rig_file).read_text())
    except OSError as exc:
        raise ContractError(f'cannot read rig description {rig_file}: {exc}') from None
    bits = config.timer.counter_bits
    if bits > 32:
        raise ContractError(f'counter_bits {bits} > 32: edge messages carry uint32 counts')
    streams = {}
    for name, file in (('pinion', pinion_file), ('gear', gear_file)):
        counts = read_counts(file, fmt)
        if counts.size == 0:
            raise ContractError(f'{file}: the {name} channel holds no count')
        if int(counts.max()) >= 1 << bits:
            raise ContractError(f'{file}: counts exceed the {bits}-bit counter of the rig')
        streams[name] = counts.astype(np.uint32)
    mask = (1 << bits) - 1
    # log time of each batch = timer time of its last edge (counts unwrapped, first edge = 0)
    first = min(int(s[0]) for s in streams.values())
    with BagWriter(out) as writer:
        writer.write_config(config, 0)
        events = []
        for name, ticks in streams.items():
            steps = (np.diff(ticks.astype(np.int64)) & mask).astype(np.int64)
            unwrapped = np.concatenate(([(int(ticks[0]) - first) & mask], steps)).cumsum()
            for start in range(0, len(ticks), batch_edges):
                stop = min(start + batch_edges, len(ticks))
                t_ns = round(unwrapped[stop - 1] / config.timer.frequency_hz * 1e9) + 1
                events.append((t_ns, name, EdgeBatch(name, start, ticks[start:stop], bits)))
        for t_ns, _, batch in sorted(events, key=lambda e: (e[0], e[1])):
            writer.write_edges(batch, t_ns)
    duration = max(e[0] for e in events) / 1e9
    return ImportReport(Path(out), {k: len(v) for k, v in streams.items()}, duration)
