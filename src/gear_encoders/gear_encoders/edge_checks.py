"""Edge stream checks: unwrap, monotonicity, missing and spurious edges, stream gaps.

One encoder stream is cleaned by a causal state machine (compiled with numba, one pass, state
carried between chunks, so any chunking gives the same result). Each edge is compared with the
reference interval T, the last fault-free interval:
- counter going backwards (modular step above half the wrap): the edge is dropped (non_monotonic);
- interval below 0.5 T: two edges compete for one line; the one closer to where the line was
  expected stays and is marked suspect, the other is dropped (spurious; a duplicated edge is the
  0 T case);
- interval above 1.5 T: round(d / T) - 1 lines gave no edge (missing; above MAX_MISSING it is a
  gap of unknown cause); the line count skips them, so TE after them is unchanged;
- a jump of the stream index between messages: G edges were lost (gap, a dropped message); the
  line count advances by G + 1.
The output is the confirmed edges with their line number (counted from the stream's first edge)
and flags. The last edge seen stays pending until the next one confirms it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from numba import njit

from gear_encoders.counters import counter_mask, modular_step
from gear_encoders.errors import EncoderDataError

SHORT_RATIO = 0.5
LONG_RATIO = 1.5
MAX_MISSING = 4
BOOTSTRAP_EDGES = 9

FLAG_SUSPECT = 1

KIND_MISSING = 1
KIND_SPURIOUS = 2
KIND_GAP = 3
KIND_NON_MONOTONIC = 4
KIND_NAMES = {
    KIND_MISSING: 'missing',
    KIND_SPURIOUS: 'spurious',
    KIND_GAP: 'gap',
    KIND_NON_MONOTONIC: 'non_monotonic',
}

# State vector slots (int64), carried between chunks.
_STARTED, _LAST_RAW, _LAST_UNWRAPPED, _LAST_STREAM = 0, 1, 2, 3
_PREV_TICK, _PREV_LINE, _PREV_FLAG, _HAS_PREV = 4, 5, 6, 7
_PEND_TICK, _PEND_LINE, _PEND_FLAG, _PEND_STREAM, _HAS_PEND, _PEND_NORMAL = 8, 9, 10, 11, 12, 13
_REFERENCE = 14
_STATE_SIZE = 15


@dataclass(frozen=True)
class EdgeEvent:
    """One detected fault of an edge stream, as plain data (the node publishes it on /diagnostics).

    Attributes:
        kind: 'missing', 'spurious', 'gap' or 'non_monotonic'.
        encoder: encoder name.
        first_edge_index: first stream index (EdgeBatch index) concerned.
        last_edge_index: last stream index concerned (inclusive).
        count: number of edges missing, dropped or lost.
        message: one sentence for a human.
    """

    kind: str
    encoder: str
    first_edge_index: int
    last_edge_index: int
    count: int
    message: str

    def to_dict(self) -> dict[str, object]:
        """Plain dict for JSON or diagnostics key/values."""
        return asdict(self)


@njit(cache=True)
def _clean(raw_ticks, stream_index, mask, state, out_tick, out_line, out_flag, events):
    """Run the edge state machine over one chunk; return (edges confirmed, events written)."""
    half = mask >> 1
    n_out = 0
    n_ev = 0
    for i in range(raw_ticks.size):
        raw = raw_ticks[i]
        s = stream_index[i]
        if state[_STARTED] == 0:
            state[_STARTED] = 1
            state[_LAST_RAW] = raw
            state[_LAST_UNWRAPPED] = raw
            state[_LAST_STREAM] = s
            state[_PEND_TICK] = raw
            state[_PEND_LINE] = 0
            state[_PEND_FLAG] = 0
            state[_PEND_STREAM] = s
            state[_HAS_PEND] = 1
            state[_PEND_NORMAL] = 0
            continue
        lost = s - state[_LAST_STREAM] - 1
        step = modular_step(raw, state[_LAST_RAW], mask)
        if step > half:
            events[n_ev, 0] = KIND_NON_MONOTONIC
            events[n_ev, 1] = s
            events[n_ev, 2] = s
            events[n_ev, 3] = 1
            n_ev += 1
            state[_LAST_STREAM] = s
            continue
        tick = state[_LAST_UNWRAPPED] + step
        state[_LAST_RAW] = raw
        state[_LAST_UNWRAPPED] = tick
        last_stream = state[_LAST_STREAM]
        state[_LAST_STREAM] = s
        reference = state[_REFERENCE]
        ratio = (tick - state[_PEND_TICK]) / reference
        if lost == 0 and ratio < SHORT_RATIO:
            keep_new = False
            if state[_HAS_PREV] == 1:
                expected = state[_PREV_TICK] + (state[_PEND_LINE] - state[_PREV_LINE]) * reference
                keep_new = abs(tick - expected) < abs(state[_PEND_TICK] - expected)
            events[n_ev, 0] = KIND_SPURIOUS
            events[n_ev, 3] = 1
            if keep_new:
                events[n_ev, 1] = state[_PEND_STREAM]
                events[n_ev, 2] = state[_PEND_STREAM]
                state[_PEND_TICK] = tick
                state[_PEND_STREAM] = s
            else:
                events[n_ev, 1] = s
                events[n_ev, 2] = s
            n_ev += 1
            state[_PEND_FLAG] |= FLAG_SUSPECT
            continue
        out_tick[n_out] = state[_PEND_TICK]
        out_line[n_out] = state[_PEND_LINE]
        out_flag[n_out] = state[_PEND_FLAG]
        n_out += 1
        if (state[_PEND_NORMAL] == 1 and state[_PEND_FLAG] == 0 and state[_HAS_PREV] == 1
                and state[_PREV_FLAG] == 0):
            state[_REFERENCE] = state[_PEND_TICK] - state[_PREV_TICK]
        state[_PREV_TICK] = state[_PEND_TICK]
        state[_PREV_LINE] = state[_PEND_LINE]
        state[_PREV_FLAG] = state[_PEND_FLAG]
        state[_HAS_PREV] = 1
        advance = 1
        if lost > 0:
            advance = lost + 1
            events[n_ev, 0] = KIND_GAP
            events[n_ev, 1] = last_stream + 1
            events[n_ev, 2] = s - 1
            events[n_ev, 3] = lost
            n_ev += 1
        elif ratio > LONG_RATIO:
            advance = np.int64(np.rint(ratio))
            events[n_ev, 0] = KIND_MISSING if advance - 1 <= MAX_MISSING else KIND_GAP
            events[n_ev, 1] = state[_PEND_STREAM]
            events[n_ev, 2] = s
            events[n_ev, 3] = advance - 1
            n_ev += 1
        state[_PEND_TICK] = tick
        state[_PEND_LINE] = state[_PREV_LINE] + advance
        state[_PEND_FLAG] = 0
        state[_PEND_STREAM] = s
        state[_PEND_NORMAL] = 1 if advance == 1 else 0
    return n_out, n_ev


@dataclass(frozen=True)
class CleanEdges:
    """Confirmed edges of one stream chunk.

    Attributes:
        ticks: unwrapped counts (int64) from the stream's first latched value.
        lines: line number of each edge counted from the stream's first edge (int64).
        flags: FLAG_SUSPECT where the edge survived a spurious-edge contest (uint8).
        events: faults detected in this chunk.
    """

    ticks: np.ndarray
    lines: np.ndarray
    flags: np.ndarray
    events: list[EdgeEvent]


class EdgeCleaner:
    """Stateful cleaner of one encoder's edge stream; feed it EdgeBatch contents in order."""

    def __init__(self, encoder: str, counter_bits: int) -> None:
        """Start an empty stream.

        Args:
            encoder: encoder name, for events and checks.
            counter_bits: width of the latched counter.

        Raises:
            EncoderDataError: counter width invalid.
        """
        self.encoder = encoder
        self.counter_bits = int(counter_bits)
        self._mask = counter_mask(counter_bits)
        self._state = np.zeros(_STATE_SIZE, dtype=np.int64)
        self._held_ticks = np.empty(0, np.int64)
        self._held_index = np.empty(0, np.int64)
        self._next_index: int | None = None
        self.first_raw: int | None = None

    def push(self, first_index: int, edge_ticks: np.ndarray) -> CleanEdges:
        """Clean the next chunk of latched counts.

        Args:
            first_index: stream index of edge_ticks[0]; a jump past the previous chunk is a gap.
            edge_ticks: latched counter values.

        Returns:
            The edges confirmed by this chunk (possibly none) and the events found.

        Raises:
            EncoderDataError: the stream index goes backwards (a repeated or reordered message).
        """
        ticks = np.asarray(edge_ticks).astype(np.int64)
        if ticks.ndim != 1:
            raise EncoderDataError(f'encoder {self.encoder!r}: edge_ticks must be 1-D.')
        if np.any(ticks > self._mask) or np.any(ticks < 0):
            raise EncoderDataError(
                f'encoder {self.encoder!r}: edge_ticks exceed the {self.counter_bits}-bit counter.'
            )
        first_index = int(first_index)
        if self._next_index is not None and first_index < self._next_index:
            raise EncoderDataError(
                f'encoder {self.encoder!r}: batch first_index {first_index} is before the next '
                f'expected index {self._next_index}; messages repeated or out of order.'
            )
        if ticks.size:
            self._next_index = first_index + ticks.size
        index = np.arange(first_index, first_index + ticks.size, dtype=np.int64)
        if self._state[_REFERENCE] == 0:
            self._held_ticks = np.concatenate((self._held_ticks, ticks))
            self._held_index = np.concatenate((self._held_index, index))
            if self._held_ticks.size < BOOTSTRAP_EDGES:
                return CleanEdges(np.empty(0, np.int64), np.empty(0, np.int64),
                                  np.empty(0, np.uint8), [])
            ticks, index = self._held_ticks, self._held_index
            self._held_ticks = self._held_index = np.empty(0, np.int64)
            self._state[_REFERENCE] = self._bootstrap_reference(ticks)
            self.first_raw = int(ticks[0])
        return self._run(ticks, index)

    def _bootstrap_reference(self, ticks: np.ndarray) -> int:
        """Median of the first intervals: robust to one fault among them."""
        steps = (np.diff(ticks[:BOOTSTRAP_EDGES]) & self._mask)
        reference = int(np.median(steps))
        if reference <= 0:
            raise EncoderDataError(
                f'encoder {self.encoder!r}: the first {BOOTSTRAP_EDGES} edges share one count; '
                'no edge interval can be established.'
            )
        return reference

    def _run(self, ticks: np.ndarray, index: np.ndarray) -> CleanEdges:
        """Call the compiled state machine and package its output."""
        n = ticks.size
        out_tick = np.empty(n, np.int64)
        out_line = np.empty(n, np.int64)
        out_flag = np.empty(n, np.int64)
        events = np.empty((n, 4), np.int64)
        n_out, n_ev = _clean(ticks, index, self._mask, self._state, out_tick, out_line,
                             out_flag, events)
        return CleanEdges(out_tick[:n_out], out_line[:n_out], out_flag[:n_out].astype(np.uint8),
                          [self._event(row) for row in events[:n_ev]])

    def _event(self, row: np.ndarray) -> EdgeEvent:
        """Turn one event row of the state machine into an EdgeEvent."""
        kind, first, last, count = (int(v) for v in row)
        name = KIND_NAMES[kind]
        messages = {
            'missing': f'{count} edge(s) missing between stream edges {first} and {last}; '
                       'line count advanced over them.',
            'spurious': f'spurious or duplicated edge {first} dropped (interval below '
                        f'{SHORT_RATIO} of the reference).',
            'gap': f'{count} edge(s) lost between stream edges {first} and {last} '
                   '(dropped message or long dropout); line count advanced over them.',
            'non_monotonic': f'edge {first} latched a count before its predecessor; dropped.',
        }
        return EdgeEvent(name, self.encoder, first, last, count, messages[name])
