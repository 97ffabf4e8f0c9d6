"""Edge stream checks: unwrap, monotonicity, missing and spurious edges, stream gaps.

One encoder stream is cleaned by a causal state machine (compiled with numba, one pass, state
carried between chunks, so any chunking gives the same result). Each edge is compared with the
reference interval T, the last fault-free interval:
- counter going backwards (modular step above half the wrap): the edge is dropped (non_monotonic);
- interval below 0.5 T: two edges compete for one line; the one closer to where the line was
  expected stays and is marked suspect, the other is dropped (spurious; a duplicated edge is the
  0 T case);
- interval above 1.5 T: the lines of the interval less one gave no edge (missing; above
  MAX_MISSING it is a gap of unknown cause), counted with the speed of the last revolution's
  two halves extrapolated over the interval (d / T before one revolution is known), which
  averages out the mesh-frequency speed ripple and follows a run-up; the line count skips
  them, so TE after them is unchanged;
- a jump of the stream index between messages: G edges were lost (gap, a dropped message); the
  line count advances by G + 1.
The output is the confirmed edges with their line number (the stream index of the first edge
seen, then counted on: a consumer that joins a running stream, e.g. after a restart, numbers the
lines as one that saw it from edge 0 did, as long as no edge was missed before it joined)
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

# State vector (int64), carried between chunks: see _clean for the slots.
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


@njit(cache=True, inline='always')
def _lines_in(d, revolution_ticks, ring, line, tick, ring_tick, ring_line):
    """Lines a long interval of ``d`` ticks after ``line`` (at ``tick``) spans.

    The speed of the last revolution's two halves (each an integer number of mesh periods when
    Z is even, so free of the mesh-frequency ripple) gives the speed at the last edge and its
    rate; the lines of the interval are their integral over it: exact at a steady speed, and
    in a run-up not half a revolution behind the speed (a 2000-line dropout at 37 Hz and
    8 Hz/s: 1990 lines with the revolution's mean interval). With no confirmed edge half a
    revolution back, the mean interval of the revolution.
    """
    half = ring // 2
    mid = (line - half) % ring
    if half < 1 or ring_line[mid] != line - half:
        return d * ring / revolution_ticks
    recent = float(tick - ring_tick[mid])  # the last `half` intervals
    older = float(revolution_ticks) - recent  # the `ring - half` before them
    if recent <= 0.0 or older <= 0.0:
        return d * ring / revolution_ticks
    v_old = (ring - half) / older  # lines per tick, at the middle of each half
    v_new = half / recent
    rate = (v_new - v_old) / (0.5 * (older + recent))
    v_last = v_new + rate * 0.5 * recent
    return v_last * d + 0.5 * rate * d * d


@njit(cache=True)
def _clean(raw_ticks, first_index, mask, state, ring_tick, ring_line, out_tick, out_line,
           out_flag, events):
    """Run the edge state machine over one chunk; return (edges confirmed, events written).

    The state lives in locals during the loop (registers, not memory) and is written back at
    the end; raw_ticks[i] has stream index first_index + i. ring_tick / ring_line hold the
    confirmed edge of each line slot (line mod ring size): the mean interval over the last
    revolution, free of the mesh-frequency speed ripple, counts the lines of a long interval.
    """
    ring = ring_tick.size
    half = mask >> 1
    started, last_raw, last_unwrapped, last_stream = state[0], state[1], state[2], state[3]
    prev_tick, prev_line, prev_flag, has_prev = state[4], state[5], state[6], state[7]
    pend_tick, pend_line, pend_flag, pend_stream = state[8], state[9], state[10], state[11]
    pend_normal, reference = state[13], state[14]
    n_out = 0
    n_ev = 0
    for i in range(raw_ticks.size):
        raw = np.int64(raw_ticks[i])
        s = first_index + i
        if started == 0:
            started = 1
            last_raw = raw
            last_unwrapped = raw
            last_stream = s
            pend_tick = raw
            pend_line = s  # lines count from the stream's edge 0: a late joiner stays aligned
            pend_flag = 0
            pend_stream = s
            pend_normal = 0
            continue
        lost = s - last_stream - 1
        step = modular_step(raw, last_raw, mask)
        if step > half:
            events[n_ev, 0] = KIND_NON_MONOTONIC
            events[n_ev, 1] = s
            events[n_ev, 2] = s
            events[n_ev, 3] = 1
            n_ev += 1
            last_stream = s
            continue
        tick = last_unwrapped + step
        last_raw = raw
        last_unwrapped = tick
        previous_stream = last_stream
        last_stream = s
        ratio = (tick - pend_tick) / reference
        if lost == 0 and ratio < SHORT_RATIO:
            keep_new = False
            if has_prev == 1:
                expected = prev_tick + (pend_line - prev_line) * reference
                keep_new = abs(tick - expected) < abs(pend_tick - expected)
            events[n_ev, 0] = KIND_SPURIOUS
            events[n_ev, 3] = 1
            if keep_new:
                events[n_ev, 1] = pend_stream
                events[n_ev, 2] = pend_stream
                pend_tick = tick
                pend_stream = s
            else:
                events[n_ev, 1] = s
                events[n_ev, 2] = s
            n_ev += 1
            pend_flag |= FLAG_SUSPECT
            continue
        out_tick[n_out] = pend_tick
        out_line[n_out] = pend_line
        out_flag[n_out] = pend_flag
        n_out += 1
        if pend_normal == 1 and pend_flag == 0 and has_prev == 1 and prev_flag == 0:
            reference = pend_tick - prev_tick
        slot = pend_line % ring
        revolution_ago = ring_line[slot] == pend_line - ring
        revolution_ticks = pend_tick - ring_tick[slot]
        ring_tick[slot] = pend_tick
        ring_line[slot] = pend_line
        prev_tick = pend_tick
        prev_line = pend_line
        prev_flag = pend_flag
        has_prev = 1
        advance = 1
        if lost > 0:
            advance = lost + 1
            events[n_ev, 0] = KIND_GAP
            events[n_ev, 1] = previous_stream + 1
            events[n_ev, 2] = s - 1
            events[n_ev, 3] = lost
            n_ev += 1
        elif ratio > LONG_RATIO:
            if revolution_ago and ring > 1:
                ratio = _lines_in(tick - prev_tick, revolution_ticks, ring, prev_line, prev_tick,
                                  ring_tick, ring_line)
            advance = max(np.int64(2), np.int64(np.rint(ratio)))
            events[n_ev, 0] = KIND_MISSING if advance - 1 <= MAX_MISSING else KIND_GAP
            events[n_ev, 1] = pend_stream
            events[n_ev, 2] = s
            events[n_ev, 3] = advance - 1
            n_ev += 1
        pend_tick = tick
        pend_line = prev_line + advance
        pend_flag = 0
        pend_stream = s
        pend_normal = 1 if advance == 1 else 0
    state[0], state[1], state[2], state[3] = started, last_raw, last_unwrapped, last_stream
    state[4], state[5], state[6], state[7] = prev_tick, prev_line, prev_flag, has_prev
    state[8], state[9], state[10], state[11] = pend_tick, pend_line, pend_flag, pend_stream
    state[13], state[14] = pend_normal, reference
    return n_out, n_ev


@dataclass(frozen=True)
class CleanEdges:
    """Confirmed edges of one stream chunk.

    Attributes:
        ticks: unwrapped counts (int64) from the stream's first latched value.
        lines: line number of each edge: the stream index of the first edge seen, then counted
            on (int64).
        flags: FLAG_SUSPECT where the edge survived a spurious-edge contest (uint8).
        events: faults detected in this chunk.
    """

    ticks: np.ndarray
    lines: np.ndarray
    flags: np.ndarray
    events: list[EdgeEvent]


class EdgeCleaner:
    """Stateful cleaner of one encoder's edge stream; feed it EdgeBatch contents in order."""

    def __init__(self, encoder: str, counter_bits: int, pulses_per_rev: int = 1) -> None:
        """Start an empty stream.

        Args:
            encoder: encoder name, for events and checks.
            counter_bits: width of the latched counter.
            pulses_per_rev: lines per revolution; the lines of a long interval are counted with
                the mean interval of the last revolution (1: with the last interval only).

        Raises:
            EncoderDataError: counter width invalid.
        """
        self.encoder = encoder
        self.counter_bits = int(counter_bits)
        self._mask = counter_mask(counter_bits)
        self._state = np.zeros(_STATE_SIZE, dtype=np.int64)
        self._held: list[tuple[int, np.ndarray]] = []  # batches before the bootstrap
        self._ring_tick = np.zeros(max(1, int(pulses_per_rev)), np.int64)
        self._ring_line = np.full(max(1, int(pulses_per_rev)), -(2**62), np.int64)
        self._next_index: int | None = None
        self.first_raw: int | None = None

    @property
    def reference_interval(self) -> int:
        """The reference interval T in counts (the last fault-free one), 0 before the bootstrap."""
        return int(self._state[_REFERENCE])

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
        ticks = np.asarray(edge_ticks)
        if ticks.dtype != np.uint32:
            if ticks.size and ticks.dtype.kind not in 'ui':
                raise EncoderDataError(f'encoder {self.encoder!r}: edge_ticks must be integers.')
            ticks = ticks.astype(np.int64)
        if ticks.ndim != 1:
            raise EncoderDataError(f'encoder {self.encoder!r}: edge_ticks must be 1-D.')
        wide = ticks.dtype == np.uint32 and self.counter_bits >= 32
        if ticks.size and not wide and (ticks.min() < 0 or int(ticks.max()) > self._mask):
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
        if self._state[_REFERENCE] != 0:
            return self._run([(first_index, ticks)])
        self._held.append((first_index, ticks))
        held = np.concatenate([t.astype(np.int64) for _, t in self._held])
        if held.size < BOOTSTRAP_EDGES:
            return CleanEdges(np.empty(0, np.int64), np.empty(0, np.int64),
                              np.empty(0, np.uint8), [])
        self._state[_REFERENCE] = self._bootstrap_reference(held)
        self.first_raw = int(held[0])
        chunks, self._held = self._held, []
        return self._run(chunks)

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

    def _run(self, chunks: list[tuple[int, np.ndarray]]) -> CleanEdges:
        """Call the compiled state machine on consecutive chunks and package its output."""
        n = sum(ticks.size for _, ticks in chunks)
        out_tick = np.empty(n, np.int64)
        out_line = np.empty(n, np.int64)
        out_flag = np.empty(n, np.uint8)
        events = np.empty((n, 4), np.int64)
        n_out = n_ev = 0
        for first_index, ticks in chunks:
            done, found = _clean(ticks, first_index, self._mask, self._state, self._ring_tick,
                                 self._ring_line, out_tick[n_out:], out_line[n_out:],
                                 out_flag[n_out:], events[n_ev:])
            n_out += done
            n_ev += found
        return CleanEdges(out_tick[:n_out], out_line[:n_out], out_flag[:n_out],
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
