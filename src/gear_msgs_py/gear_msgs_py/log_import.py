"""Import measured encoder logs into a contract bag, so measured and simulated runs compare.

A measured run is two channels of raw counter values, latched at successive rising edges by the
rig's counter electronics (one channel per encoder, the same free-running timer), plus a rig
description. Accepted layouts, per channel file:

- ``csv``: UTF-8 text, one raw count per line (ASCII decimal digits, unsigned); blank lines
  and lines starting with ``#`` are ignored; an optional first line ``count`` (a header) is
  skipped.
- ``u32``: binary, little-endian unsigned 32-bit counts, back to back (``counter_bits`` <= 32).

The rig description is a rig config JSON (schema ``gear_twin/rig_config`` v1, see
docs/topics.md), giving tooth counts, encoder pulses per revolution, timer frequency and counter
width. What only a simulation has may be left out: ``scenario`` (default
``{"name": "measured"}``: no simulated pits or imperfections), ``model`` (default ``{}``: no
model description) and ``schema`` / ``schema_version`` (default this reader's). Counts must
lie below 2**counter_bits. The bag gets the config, latched, and the two edge streams in
batches of ``batch_edges`` with log times from the counts themselves (unwrapped).

Counts must run forward. The counter wraps at 2**counter_bits, so each step between successive
counts is taken modulo that range; a step of zero (two rising edges latched in one timer tick)
or of half the range or more is refused. Half the range, 2**31 ticks = 26.8 s at 80 MHz, is
millions of times the time between two edges of a turning shaft (13 us at 30 Hz with 2500
lines, 4 ms at 0.1 Hz); a step that long is the wrapped form of a count going backwards (a
reversed or shuffled log) far more plausibly than a shaft that stood still, and a pause of a
whole counter period could not be told from none at all.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gear_msgs_py.bag import BagWriter
from gear_msgs_py.errors import ContractError
from gear_msgs_py.messages import EdgeBatch
from gear_msgs_py.rig_config import SCHEMA_NAME, SCHEMA_VERSION, RigConfig

FORMATS = ('csv', 'u32')
_COUNT = re.compile(r'[0-9]+', re.ASCII)


def _read_channel(path: Path, fmt: str, counter_bits: int) -> tuple[np.ndarray, np.ndarray | None]:
    """Return (counts as uint64, their line numbers or None for u32 files).

    Raises:
        ContractError: unknown format, unreadable or non-text file, a malformed count or one
            beyond the counter (line named).
    """
    if fmt not in FORMATS:
        raise ContractError(f'log format must be one of {FORMATS}, got {fmt!r}')
    try:
        if fmt == 'u32':
            raw = path.read_bytes()
            if len(raw) % 4:
                raise ContractError(f'{path}: {len(raw)} bytes is not a whole number of uint32')
            counts = np.frombuffer(raw, dtype='<u4').astype(np.uint64)
            if counts.size and int(counts.max()) >> counter_bits:
                k = int(np.flatnonzero(counts >> np.uint64(counter_bits))[0])
                raise ContractError(f'{path} count {k}: {int(counts[k])} exceeds the '
                                    f'{counter_bits}-bit counter of the rig')
            return counts, None
        lines = path.read_text(encoding='utf-8').splitlines()
    except OSError as exc:
        raise ContractError(f'cannot read {path}: {exc}') from None
    except UnicodeDecodeError as exc:
        raise ContractError(f'{path} is not a text file of counts (byte {exc.start} is not '
                            f'UTF-8; binary uint32 logs need --format u32)') from None
    values, numbers = [], []
    digits = len(str((1 << counter_bits) - 1))
    for number, line in enumerate(lines, start=1):
        text = line.strip()
        if not text or text.startswith('#') or (number == 1 and text.lower() == 'count'):
            continue
        if not _COUNT.fullmatch(text):
            shown = text if len(text) <= 40 else text[:40] + '...'
            raise ContractError(f'{path} line {number}: {shown!r} is not an unsigned count '
                                f'(ASCII digits 0-9)')
        if len(text.lstrip('0')) > digits or int(text) >> counter_bits:
            shown = text if len(text) <= 40 else f'{text[:20]}... ({len(text)} digits)'
            raise ContractError(f'{path} line {number}: count {shown} exceeds the '
                                f'{counter_bits}-bit counter of the rig')
        values.append(int(text))
        numbers.append(number)
    return np.array(values, dtype=np.uint64), np.array(numbers, dtype=np.int64)


def read_counts(path: str | Path, fmt: str, counter_bits: int = 64) -> np.ndarray:
    """Read one channel's raw counts (each below 2**counter_bits).

    Raises:
        ContractError: unknown format, unreadable or non-text file, or a malformed value or
            one beyond the counter (line named).
    """
    return _read_channel(Path(path), fmt, counter_bits)[0]


def check_forward(counts: np.ndarray, counter_bits: int, frequency_hz: float, where: str,
                  lines: np.ndarray | None = None) -> None:
    """Refuse counts that do not run forward on a wrapping counter (module docstring).

    Raises:
        ContractError: the first repeated or backward count, naming its line (or index).
    """
    if counts.size < 2:
        return
    mask = (1 << counter_bits) - 1
    half = 1 << (counter_bits - 1)
    steps = np.diff(counts.astype(np.int64)) & mask
    bad = np.flatnonzero((steps == 0) | (steps >= half))
    if not bad.size:
        return
    k = int(bad[0]) + 1

    def at(i: int) -> str:
        return f'line {int(lines[i])}' if lines is not None else f'count {i}'

    now, before = int(counts[k]), int(counts[k - 1])
    if steps[k - 1] == 0:
        raise ContractError(f'{where} {at(k)}: count {now} repeats the count of {at(k - 1)}: '
                            f'counts must increase')
    back = (before - now) & mask
    raise ContractError(
        f'{where} {at(k)}: count {now} is {back} ticks before the count {before} of '
        f'{at(k - 1)}: counts must run forward (a forward wrap of the {counter_bits}-bit '
        f'counter is a step below half its range, {half / frequency_hz:.3g} s)')


#: The rig-config fields a measured rig description may leave out, with what they become.
MEASURED_DEFAULTS: dict[str, object] = {
    'schema': SCHEMA_NAME, 'schema_version': SCHEMA_VERSION,
    'scenario': {'name': 'measured'}, 'model': {}}


def measured_rig_text(text: str) -> str:
    """A rig description with the fields only a simulation has filled in where it lacks them.

    The defaults are appended inside the JSON object, so every line of the text keeps its
    number in the config's error messages; a text that is not a JSON object is left as it is
    (the config parser names what is wrong with it).
    """
    try:
        data = json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError):
        return text
    if not isinstance(data, dict) or not data:
        return text
    missing = {k: v for k, v in MEASURED_DEFAULTS.items() if k not in data}
    if not missing:
        return text
    end = text.rstrip().rfind('}')
    return text[:end] + ', ' + json.dumps(missing)[1:-1] + text[end:]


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
        config = RigConfig.from_json(measured_rig_text(Path(rig_file).read_text(encoding='utf-8')))
    except OSError as exc:
        raise ContractError(f'cannot read rig description {rig_file}: {exc}') from None
    except UnicodeDecodeError as exc:
        raise ContractError(f'rig description {rig_file} is not a JSON text file (byte '
                            f'{exc.start} is not UTF-8)') from None
    bits = config.timer.counter_bits
    if bits > 32:
        raise ContractError(f'counter_bits {bits} > 32: edge messages carry uint32 counts')
    streams = {}
    for name, file in (('pinion', pinion_file), ('gear', gear_file)):
        counts, lines = _read_channel(Path(file), fmt, bits)
        if counts.size == 0:
            raise ContractError(f'{file}: the {name} channel holds no count')
        check_forward(counts, bits, config.timer.frequency_hz, str(file), lines)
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
