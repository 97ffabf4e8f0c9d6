"""Which edge stream to follow: wild indices, a second producer, a restarted producer.

Every EdgeBatch carries two clocks: its stream index (``first_index``, edges counted from the
stream start) and the latched counts of the rig's free-running timer. For one producer they
agree: an index that jumps by D edges past the last edge seen claims that D - 1 edges were
lost, and that takes D edge intervals of time, which the counts show. ``StreamGuard`` checks
each batch against the stream it follows (the followed stream) before the reconstruction sees
it:

- the index goes on by one edge: the batch continues the stream (whatever the counts say: a
  missing, spurious or late edge is the edge checks' business, a stop is the speed check's);
- the index jumps forward by D > 1: accepted as lost edges (a dropped message) only if some
  elapsed count ``c + k 2^bits`` (c the modular count step from the last edge, k >= 0 whole
  wraps nobody saw) lies within D intervals at the stream's edge rate, with the rate free to
  change by SPEED_SLACK over the gap and SLACK_EDGES edges of play, and the jump spans at most
  MAX_GAP_S; otherwise the index is wild (a corrupted ``first_index`` such as 2^40 or 2^63);
- the index goes back: a repeated or reordered message if the counts go back by as much
  (rejected with EncoderDataError, as before), a wild index if they do not.

The edge rate is the edge checks' reference interval (the last fault-free interval).

A batch that does not continue the followed stream never reaches the reconstruction. It is
given to a candidate stream (one per other producer: a batch joins a candidate it continues,
or whose other encoder's counts are within PAIR_S of its own, since both encoders of a
producer latch one timer). A candidate whose batches of one encoder keep arriving while the
followed stream sends none of that encoder, for SWITCH_S of its own counts, takes over: the
reconstruction restarts on it and its buffered batches are replayed, so no edge of the new
stream is lost and its TE is exactly the reconstruction of that stream (a restarted twin, a
player looping, a first batch that was wild). A candidate that keeps sending while the
followed stream also goes on is a second producer on the topic: its batches are reported and
ignored, the followed stream's TE is untouched and goes on when the intruder leaves.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from gear_encoders.consistency import SPEED_CHECKS, LiveChecks
from gear_encoders.edge_checks import MAX_MISSING, EdgeEvent
from gear_encoders.errors import EncoderDataError
from gear_encoders.stream import ConfigCheck, StreamingReconstructor, StreamUpdate, _empty_te
from gear_msgs_py.messages import TeBatch

if TYPE_CHECKING:
    from gear_encoders.calibration import EncoderCalibration
    from gear_msgs_py.messages import EdgeBatch
    from gear_msgs_py.rig_config import RigConfig

SPEED_SLACK = 0.5  # relative change of the edge rate allowed across an index jump
SLACK_EDGES = MAX_MISSING + 2  # edges of play in the index-against-counts check
MAX_GAP_S = 3600.0  # longest run of lost edges accepted, s of edges at the stream's rate
SWITCH_S = 0.25  # a candidate alone for this long (its counts) is followed instead
PAIR_S = 1.0  # the two encoders of one producer latch counts at most this far apart, s
SECOND_PRODUCER_BATCHES = 3  # batches on one topic before a candidate is a second producer
MAX_CANDIDATES = 4  # candidate streams remembered (the least recently seen is forgotten)
MAX_RUN_BATCHES = 4096  # batches buffered for one candidate
MAX_INDEX = 1 << 62  # first_index at or above this is wild (the kernels count in int64)

NEXT, PAST, PAST_WILD, FORWARD_WILD, UNPAIRED = range(5)

KIND_WILD = 'wild_index'
KIND_SECOND_PRODUCER = 'second_producer'
KIND_RESTART = 'stream_restart'
KIND_RESYNC = 'resynchronised'
KIND_JOINED = 'joined'
STREAM_KINDS = (KIND_WILD, KIND_SECOND_PRODUCER, KIND_RESTART, KIND_RESYNC, KIND_JOINED)


def topic_of(encoder: str) -> str:
    """The edge topic of an encoder, for messages."""
    return f'encoders/{encoder}/edges'


def fits(edges: int, counts: int, interval: float, wrap: int) -> bool:
    """Can ``edges`` edge intervals have taken ``counts + k wrap`` counts, for some k >= 0?

    Args:
        edges: edge intervals the stream index claims.
        counts: modular count difference, 0 <= counts < wrap.
        interval: the stream's edge interval, counts (> 0).
        wrap: 2^counter_bits.

    Returns:
        True when some whole number of unseen wraps puts the elapsed counts within
        ``edges +- SLACK_EDGES`` intervals at a rate up to SPEED_SLACK off.
    """
    low = max(0.0, (edges - SLACK_EDGES) * interval / (1.0 + SPEED_SLACK))
    high = (edges + SLACK_EDGES) * interval / (1.0 - SPEED_SLACK)
    wraps = max(0, math.ceil((low - counts) / wrap))
    return counts + wraps * wrap <= high


def batch_interval(ticks: np.ndarray, mask: int) -> float:
    """Median edge interval of one batch, counts (0 with fewer than 3 edges)."""
    if ticks.size < 3:
        return 0.0
    return float(np.median(np.diff(ticks.astype(np.int64)) & mask))


def batch_span(ticks: np.ndarray, mask: int) -> int:
    """Counts from the first to the last edge of a batch (unwrapped)."""
    return int(np.sum(np.diff(ticks.astype(np.int64)) & mask)) if ticks.size > 1 else 0


@dataclass
class _Track:
    """One encoder's stream of one producer: where it is and how fast it goes."""

    next_index: int
    last_raw: int
    interval: float  # counts per edge, 0 while unknown

    def relation(self, batch: EdgeBatch, mask: int, frequency_hz: float,
                 strict: bool = False) -> int:
        """NEXT, PAST (repeated or reordered), PAST_WILD or FORWARD_WILD for a batch.

        ``strict``: the counts must agree with the index even when it goes on by one edge
        (for candidates, which no edge check cleans: a stream of wild batches that all carry
        the same counts must not look like one going on).
        """
        jump = batch.first_index - (self.next_index - 1)
        first = int(batch.edge_ticks[0])
        if jump == 1 and not (strict and self.interval > 0):
            return NEXT
        if batch.first_index >= MAX_INDEX:
            return FORWARD_WILD
        if jump <= 0:
            if self.interval <= 0:
                return PAST
            back = (self.last_raw - first) & mask
            return PAST if fits(-jump, back, self.interval, mask + 1) else PAST_WILD
        if self.interval <= 0 or jump * self.interval / frequency_hz > MAX_GAP_S:
            return FORWARD_WILD
        ahead = (first - self.last_raw) & mask
        return NEXT if fits(jump, ahead, self.interval, mask + 1) else FORWARD_WILD

    def advance(self, batch: EdgeBatch, interval: float) -> None:
        """Move past a batch of this stream."""
        self.next_index = batch.next_index
        self.last_raw = int(batch.edge_ticks[-1])
        if interval > 0:
            self.interval = interval


@dataclass
class _Producer:
    """The streams of one producer (both encoders latch one timer)."""

    tracks: dict[str, _Track] = field(default_factory=dict)
    run: list[EdgeBatch] = field(default_factory=list)  # since the followed stream last sent
    run_counts: dict[str, int] = field(default_factory=dict)  # counts spanned by the run
    run_first: dict[str, int] = field(default_factory=dict)  # first index of the run
    batches: dict[str, int] = field(default_factory=dict)  # batches seen per encoder
    interleaved: bool = False  # the followed stream sent while this one was sending
    seen: int = 0  # sequence number of its last batch

    def pairs(self, batch: EdgeBatch, mask: int, frequency_hz: float) -> bool:
        """Can a batch of an encoder this producer has no stream of yet be its?"""
        others = [t for name, t in self.tracks.items() if name != batch.encoder]
        if not others:
            return not self.tracks
        half = (mask + 1) >> 1
        apart = ((int(batch.edge_ticks[0]) - others[0].last_raw + half) & mask) - half
        return abs(apart) <= min(PAIR_S * frequency_hz, half)

    def relation(self, batch: EdgeBatch, mask: int, frequency_hz: float,
                 strict: bool = False) -> int:
        """How a batch stands to this producer's stream of its encoder."""
        if batch.first_index >= MAX_INDEX:
            return FORWARD_WILD
        track = self.tracks.get(batch.encoder)
        if track is None:
            return NEXT if self.pairs(batch, mask, frequency_hz) else UNPAIRED
        return track.relation(batch, mask, frequency_hz, strict)

    def advance(self, batch: EdgeBatch, interval: float) -> None:
        """Take a batch into the producer's state."""
        track = self.tracks.get(batch.encoder)
        if track is None:
            self.tracks[batch.encoder] = _Track(batch.next_index, int(batch.edge_ticks[-1]),
                                                interval)
        else:
            track.advance(batch, interval)
        self.batches[batch.encoder] = self.batches.get(batch.encoder, 0) + 1

    def clear_run(self, encoder: str) -> None:
        """The followed stream sent a batch of ``encoder``: this producer's is not alone."""
        if encoder not in self.run_counts:
            return
        self.interleaved = True
        self.run = [b for b in self.run if b.encoder != encoder]
        del self.run_counts[encoder], self.run_first[encoder]


class StreamGuard:
    """Feed a StreamingReconstructor only the batches of the stream it follows.

    ``push`` takes the batches of both encoders in arrival order and returns what the
    reconstruction produced (TE, edge events) plus stream events of its own, kinds
    ``wild_index``, ``second_producer``, ``stream_restart`` (a candidate starting at index 0),
    ``resynchronised`` (the reconstruction restarted on another stream) and ``joined``
    (the first stream followed started mid-way).
    """

    def __init__(
        self,
        config: RigConfig,
        interpolation: str = 'linear',
        calibration: EncoderCalibration | None = None,
        check_config: bool = False,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        """Prepare an empty reconstruction.

        Args:
            config: the rig configuration the edges are reconstructed with.
            interpolation: gear angle interpolation, 'linear' or 'cubic'.
            calibration: encoder calibration applied to the edges, if any.
            check_config: check each batch against the config (``consistency.LiveChecks``)
                before it is reconstructed: the TE of edges the config contradicts is withheld
                and the speed is watched (``StreamUpdate.check``).
            clock: monotonic time source, s, of ``silent`` (tests pass a fake one).

        Raises:
            EncoderDataError: as StreamingReconstructor.
        """
        self._live = LiveChecks(config) if check_config else None
        self._clock = clock
        self.last_batch_at: dict[str, float] = {}  # clock time of each encoder's last batch
        self.checked: ConfigCheck | None = None  # the check of the newest batch
        self._speed_off = False  # the pinion's measured speed is far from the configured one
        self._make = lambda: StreamingReconstructor(config, interpolation, calibration)
        self.core = self._make()
        self._mask = (1 << int(config.timer.counter_bits)) - 1
        self._frequency_hz = float(config.timer.frequency_hz)
        self._followed = _Producer()
        self._candidates: list[_Producer] = []
        self._first_stream = True  # no resynchronisation yet: joining mid-way is said
        self._seq = 0
        self.joined_at: dict[str, int] = {}  # first index followed per encoder (first stream)

    def push(self, batch: EdgeBatch) -> StreamUpdate:
        """Take the next batch of either encoder.

        Returns:
            TE and events of the reconstruction, and stream events.

        Raises:
            EncoderDataError: wrong encoder or counter width, bad ticks, or a repeated or
                reordered message of the followed stream (``checked`` holds its config check).
        """
        self.last_batch_at[batch.encoder] = self._clock()
        self.checked = None if self._live is None else self._check(batch)
        update = self._route(batch)
        if self.checked is None:
            return update
        if self.checked.contradiction and len(update.te):
            return replace(update, te=_empty_te(), withheld_samples=len(update.te),
                           check=self.checked)
        return replace(update, check=self.checked)

    def silent(self, after_s: float) -> dict[str, float]:
        """Encoders whose last batch is more than ``after_s`` old: seconds since it came."""
        now = self._clock()
        return {name: now - at for name, at in self.last_batch_at.items() if now - at > after_s}

    def _check(self, batch: EdgeBatch) -> ConfigCheck:
        """The batch against the config: a contradiction, or the speed off (said once)."""
        assert self._live is not None
        report = self._live.push(batch)
        hard = [m for m in report.mismatches if m.check not in SPEED_CHECKS]
        if hard:
            return ConfigCheck(contradiction=hard[0].message)
        judged = report.ratio_judged
        slow = [m for m in report.mismatches if m.check in SPEED_CHECKS]
        started = bool(slow) and not self._speed_off
        self._speed_off = bool(slow)
        return ConfigCheck(speed_off=slow[0].message if slow else '', speed_off_started=started,
                           judged=judged)

    def _route(self, batch: EdgeBatch) -> StreamUpdate:
        """Validate the batch and hand it to the followed stream or a candidate."""
        self.core.validate(batch)
        if len(batch) == 0:
            return StreamUpdate(_empty_te())
        self._seq += 1
        relation = self._followed.relation(batch, self._mask, self._frequency_hz)
        if relation == NEXT:
            return self._accept(batch)
        return self._divert(batch, relation)

    # --- the followed stream ------------------------------------------------------------------

    def _push_core(self, core: StreamingReconstructor, batch: EdgeBatch) -> StreamUpdate:
        return (core.push_pinion(batch) if batch.encoder == core.pinion_encoder.name
                else core.push_gear(batch))

    def _accept(self, batch: EdgeBatch) -> StreamUpdate:
        update = self._push_core(self.core, batch)
        new_stream = batch.encoder not in self._followed.tracks
        interval = self.core.edge_interval(batch.encoder) or batch_interval(batch.edge_ticks,
                                                                             self._mask)
        self._followed.advance(batch, interval)
        for candidate in self._candidates:
            candidate.clear_run(batch.encoder)
        if not (new_stream and self._first_stream):
            return update
        self.joined_at[batch.encoder] = batch.first_index
        # Said once, when both streams have been seen: joining is one event, not one per encoder.
        if len(self.joined_at) < 2 or all(index == 0 for index in self.joined_at.values()):
            return update
        where = ', '.join(f'{name} edge {index}' for name, index in sorted(self.joined_at.items())
                          if index > 0)
        joined = EdgeEvent(KIND_JOINED, batch.encoder, batch.first_index, batch.first_index, 0,
                           f'joined the edge streams mid-way ({where}): resynchronised')
        return StreamUpdate(update.te, [joined, *update.events], update.excluded_edge_index)

    # --- other streams ------------------------------------------------------------------------

    def _candidate_for(self, batch: EdgeBatch) -> _Producer:
        """The candidate a diverted batch belongs to (a new one if none)."""
        for candidate in self._candidates:
            if candidate.relation(batch, self._mask, self._frequency_hz, strict=True) == NEXT:
                return candidate
        candidate = _Producer()
        self._candidates.append(candidate)
        if len(self._candidates) > MAX_CANDIDATES:
            self._candidates.remove(min(self._candidates, key=lambda c: c.seen))
        return candidate

    def _divert(self, batch: EdgeBatch, relation: int) -> StreamUpdate:
        """Give a batch the followed stream does not take to its candidate; say what it is."""
        name = batch.encoder
        if batch.first_index >= MAX_INDEX:  # never followed: no candidate
            return StreamUpdate(_empty_te(), [self._wild(batch, relation)])
        candidate = self._candidate_for(batch)
        candidate.seen = self._seq
        if len(candidate.run) >= MAX_RUN_BATCHES:
            candidate.run, candidate.run_counts, candidate.run_first = [], {}, {}
        span = batch_span(batch.edge_ticks, self._mask)
        if name in candidate.run_counts:
            step = (int(batch.edge_ticks[0]) - candidate.tracks[name].last_raw) & self._mask
            candidate.run_counts[name] += step + span
        else:
            candidate.run_counts[name] = span
            candidate.run_first[name] = batch.first_index
        candidate.advance(batch, batch_interval(batch.edge_ticks, self._mask))
        candidate.run.append(batch)
        if max(candidate.run_counts.values()) >= SWITCH_S * self._frequency_hz:
            return self._switch(candidate)
        if candidate.interleaved and candidate.batches[name] >= SECOND_PRODUCER_BATCHES:
            return StreamUpdate(_empty_te(), [self._second_producer(batch)])
        if candidate.run_first.get(name) == 0:
            return StreamUpdate(_empty_te(), [EdgeEvent(
                KIND_RESTART, name, batch.first_index, batch.next_index - 1, len(batch),
                f'{name} edge stream started again at index 0 (producer restarted?): '
                f'followed once it has gone on alone for {SWITCH_S:g} s')])
        if relation == PAST:
            track = self._followed.tracks[name]
            raise EncoderDataError(
                f'encoder {name!r}: batch first_index {batch.first_index} is before the next '
                f'expected index {track.next_index}; messages repeated or out of order.'
            )
        return StreamUpdate(_empty_te(), [self._wild(batch, relation)])

    def _offset_s(self, batch: EdgeBatch) -> tuple[int, float]:
        """(last index of the followed stream, signed count offset of the batch from it, s)."""
        tracks = self._followed.tracks
        track = tracks.get(batch.encoder) or next(iter(tracks.values()), None)
        if track is None:
            return -1, 0.0
        half = (self._mask + 1) >> 1
        apart = ((int(batch.edge_ticks[0]) - track.last_raw + half) & self._mask) - half
        return track.next_index - 1, apart / self._frequency_hz

    def _wild(self, batch: EdgeBatch, relation: int) -> EdgeEvent:
        last, offset_s = self._offset_s(batch)
        if relation == UNPAIRED:
            why = (f'its counts are {offset_s:+.3g} s from the other encoder\'s, beyond the '
                   f'{PAIR_S:g} s of one producer')
        elif batch.first_index >= MAX_INDEX:
            why = 'beyond any stream index'
        else:
            track = self._followed.tracks[batch.encoder]
            jump = batch.first_index - last
            if jump <= 0:
                why = (f'the index goes back {-jump} edges from edge {last} of the stream '
                       f'followed but its counts, {offset_s:+.3g} s from it, do not')
            else:
                room = ((int(batch.edge_ticks[0]) - track.last_raw) & self._mask) \
                    / max(track.interval, 1.0)
                why = (f'the index jumps {jump} edges past edge {last} of the stream followed '
                       f'but its counts, {offset_s:+.3g} s from it, leave room for about '
                       f'{room:.3g}')
        return EdgeEvent(KIND_WILD, batch.encoder, batch.first_index, batch.first_index,
                         len(batch), f'wild first_index {batch.first_index} on '
                         f'{topic_of(batch.encoder)}: {why}; {len(batch)} edges ignored')

    def _second_producer(self, batch: EdgeBatch) -> EdgeEvent:
        last, offset_s = self._offset_s(batch)
        return EdgeEvent(KIND_SECOND_PRODUCER, batch.encoder, batch.first_index,
                         batch.next_index - 1, len(batch),
                         f'second producer on {topic_of(batch.encoder)}: batches at edge '
                         f'{batch.first_index} with counts {offset_s:+.3g} s from the stream '
                         f'followed (edge {last}) interleave with it; ignored while it goes on')

    def _switch(self, candidate: _Producer) -> StreamUpdate:
        """Restart the reconstruction on a candidate and replay its buffered batches."""
        core = self._make()
        te: list[TeBatch] = []
        events: list[EdgeEvent] = []
        excluded: list[np.ndarray] = []
        for batch in candidate.run:
            try:
                update = self._push_core(core, batch)
            except EncoderDataError:  # cannot happen for a run of continuing batches
                continue
            te.append(update.te)
            events += update.events
            excluded.append(update.excluded_edge_index)
        starts = dict(candidate.run_first)
        self.core = core
        self._followed = candidate
        self._candidates.remove(candidate)
        candidate.run, candidate.run_counts, candidate.run_first = [], {}, {}
        candidate.interleaved = False
        for name, track in candidate.tracks.items():
            track.interval = float(core.edge_interval(name)) or track.interval
        self._first_stream = False
        self.joined_at = {}
        pinion = core.pinion_encoder.name
        name = pinion if pinion in starts else next(iter(starts))
        where = ', '.join(f'{n} edge {i}' for n, i in sorted(starts.items()))
        if starts[name] == 0:
            text = (f'{name} edge stream restarted at index 0 (producer restarted): TE '
                    f'reconstruction restarted, resynchronised at {where}')
        else:
            text = (f'resynchronised at {where}: the stream followed sent nothing while another '
                    f'went on alone for {SWITCH_S:g} s; TE reconstruction restarted on it')
        resync = EdgeEvent(KIND_RESYNC, name, starts[name], starts[name], 0, text)
        merged = TeBatch.concatenate(te) if te else _empty_te()
        return StreamUpdate(merged, [resync, *events],
                            np.concatenate(excluded) if excluded else np.empty(0, np.int64))
