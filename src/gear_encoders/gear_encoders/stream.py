"""Streaming TE reconstruction: edge batches in, TE samples and fault events out.

`StreamingReconstructor` is what a node calls: one `push_pinion` / `push_gear` per received
EdgeBatch, each returning the TE samples that became computable and the events found. The result
is bit-identical to `reconstruct` on the whole record for any chunking and any interleaving of the
two streams, because
- each stream is cleaned by a causal state machine whose state is carried (edge_checks);
- each TE sample is a function of its own pinion edge and the gear edges around it only
  (angular_method), computed once those gear edges are confirmed;
- the offset is fixed once, at the first valid sample of the stream, and never re-estimated
  (so the first sample's TE is 0 and later samples keep their dynamics; the first sample's
  quantisation error, at most w1 Tc, stays in the offset).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from gear_encoders.angular_method import CUBIC, INTERPOLATIONS, LineRatio, sample_pinion_edges
from gear_encoders.edge_checks import EdgeCleaner, EdgeEvent
from gear_encoders.errors import EncoderDataError
from gear_msgs_py.messages import TeBatch

if TYPE_CHECKING:
    from gear_encoders.calibration import EncoderCalibration
    from gear_msgs_py.messages import EdgeBatch
    from gear_msgs_py.rig_config import Encoder, RigConfig


@dataclass(frozen=True)
class StreamUpdate:
    """What one push produced.

    Attributes:
        te: new TE samples (edge_index = pinion line i of Eq. 6, numbered from the stream's
            edge 0 even when this reconstructor joined the stream later).
        events: faults found in the pushed batch.
        excluded_edge_index: pinion line numbers whose sample was withheld (affected by a fault or
            before the first gear edges).
        withheld_samples: TE samples computed but withheld because the rig config contradicts
            the edges (``check``).
        check: the live config check of the pushed batch (None when the guard runs none).
    """

    te: TeBatch
    events: list[EdgeEvent] = field(default_factory=list)
    excluded_edge_index: np.ndarray = field(default_factory=lambda: np.empty(0, np.int64))
    withheld_samples: int = 0
    check: ConfigCheck | None = None


@dataclass(frozen=True)
class ConfigCheck:
    """What the live config check said about one batch (``stream_guard.StreamGuard``).

    Attributes:
        contradiction: how the rig config contradicts the edges ('' when it does not): the TE
            of the batch is withheld.
        speed_off: how far the shaft runs from the configured speed ('' when it does not): a
            stop or a reversal looks like that, so it is a warning, not a contradiction.
        speed_off_started: the speed became off with this batch (say it once).
        judged: the batch's edges could be judged against the other stream's (a shared span
            of counts, no acceleration): a batch without a contradiction that was not judged
            says nothing about whether the config describes the edges.
    """

    contradiction: str = ''
    speed_off: str = ''
    speed_off_started: bool = False
    judged: bool = True


def encoder_on(config: RigConfig, shaft: str) -> Encoder:
    """The encoder of a rig configuration that sits on one shaft.

    Args:
        config: rig configuration.
        shaft: 'pinion' or 'gear'.

    Returns:
        The encoder.

    Raises:
        EncoderDataError: there is not exactly one encoder on that shaft.
    """
    found = [enc for enc in config.encoders if enc.shaft == shaft]
    if len(found) != 1:
        raise EncoderDataError(
            f'the rig configuration needs exactly one encoder on the {shaft} shaft, '
            f'found {len(found)}.'
        )
    return found[0]


def _empty_te() -> TeBatch:
    """A TeBatch with no samples."""
    return TeBatch(edge_index=np.empty(0, np.int64), time_s=np.empty(0, np.float64),
                   te_rad=np.empty(0, np.float64))


class StreamingReconstructor:
    """Incremental angular-method TE (Eq. 6) from the pinion and gear edge streams."""

    def __init__(
        self,
        config: RigConfig,
        interpolation: str = 'linear',
        calibration: EncoderCalibration | None = None,
    ) -> None:
        """Prepare both stream cleaners and the Eq. 6 constants.

        Args:
            config: rig configuration (tooth numbers, encoders, timer).
            interpolation: 'linear' (the paper) or 'cubic' (4-point, beyond the paper) for the
                gear angle at pinion edge times.
            calibration: learnt per-line encoder errors to correct (None: nominal lines).

        Raises:
            EncoderDataError: unknown interpolation, the configuration lacks an encoder, or the
                calibration's line counts differ from the encoders'.
        """
        if interpolation not in INTERPOLATIONS:
            raise EncoderDataError(
                f'interpolation must be one of {INTERPOLATIONS}, got {interpolation!r}.'
            )
        self.config = config
        self.interpolation = interpolation
        self.pinion_encoder = encoder_on(config, 'pinion')
        self.gear_encoder = encoder_on(config, 'gear')
        pair = config.gear_pair
        self.ratio = LineRatio.of(pair.pinion_teeth, pair.gear_teeth,
                                  self.pinion_encoder.pulses_per_rev,
                                  self.gear_encoder.pulses_per_rev)
        self._set_calibration(calibration)
        bits = int(config.timer.counter_bits)
        self._bits = bits
        self._frequency_hz = float(config.timer.frequency_hz)
        self._pinion = EdgeCleaner(self.pinion_encoder.name, bits,
                                   self.pinion_encoder.pulses_per_rev)
        self._gear = EdgeCleaner(self.gear_encoder.name, bits, self.gear_encoder.pulses_per_rev)
        self._behind = 1 if interpolation == CUBIC else 0
        self._gear_shift: int | None = None
        self._g_ticks = np.empty(0, np.int64)
        self._g_lines = np.empty(0, np.int64)
        self._g_flags = np.empty(0, np.uint8)
        self._p_ticks = np.empty(0, np.int64)
        self._p_lines = np.empty(0, np.int64)
        self._p_flags = np.empty(0, np.uint8)
        self._reference = np.zeros(2, np.int64)  # [set, te_units of the first valid sample]
        self._reference_q = np.zeros(1)  # fractional part q of the first valid sample

    def _set_calibration(self, calibration: EncoderCalibration | None) -> None:
        """Turn learnt line errors (rad) into the kernel's line-unit tables."""
        self.calibration = calibration
        if calibration is None:
            self._p_error = self._g_error = np.zeros(1)
            self._p_phase = self._g_phase = 0
            return
        tables = []
        for errors, encoder in ((calibration.pinion, self.pinion_encoder),
                                (calibration.gear, self.gear_encoder)):
            lines = int(encoder.pulses_per_rev)
            if errors.errors_rad.size != lines:
                raise EncoderDataError(
                    f'calibration of encoder {errors.encoder!r} has {errors.errors_rad.size} '
                    f'lines, the {encoder.shaft} encoder has {lines}.'
                )
            tables.append(np.ascontiguousarray(errors.errors_rad * lines / (2 * np.pi)))
        self._p_error, self._g_error = tables
        self._p_phase = int(calibration.pinion_phase) % self._p_error.size
        self._g_phase = int(calibration.gear_phase) % self._g_error.size

    @property
    def pending_edges(self) -> tuple[int, int]:
        """(pinion edges waiting for gear edges, gear edges kept), for a node to watch a stall.

        A stream that stops while the other goes on makes the waiting side grow: a node can warn
        (or restart the reconstructor) when this passes a limit.
        """
        return int(self._p_ticks.size), int(self._g_ticks.size)

    def push_pinion(self, batch: EdgeBatch) -> StreamUpdate:
        """Take the next pinion EdgeBatch.

        Args:
            batch: pinion edges, in stream order.

        Returns:
            New TE samples and the events of this batch.

        Raises:
            EncoderDataError: wrong encoder, counter width or stream order.
        """
        edges = self._pinion.push(*self._checked(batch, self.pinion_encoder))
        self._p_ticks = np.concatenate((self._p_ticks, edges.ticks))
        self._p_lines = np.concatenate((self._p_lines, edges.lines))
        self._p_flags = np.concatenate((self._p_flags, edges.flags))
        return self._advance(edges.events)

    def push_gear(self, batch: EdgeBatch) -> StreamUpdate:
        """Take the next gear EdgeBatch.

        Args:
            batch: gear edges, in stream order.

        Returns:
            New TE samples and the events of this batch.

        Raises:
            EncoderDataError: wrong encoder, counter width or stream order.
        """
        edges = self._gear.push(*self._checked(batch, self.gear_encoder))
        shift = 0 if self._gear_shift is None else self._gear_shift
        self._g_ticks = np.concatenate((self._g_ticks, edges.ticks + shift))
        self._g_lines = np.concatenate((self._g_lines, edges.lines))
        self._g_flags = np.concatenate((self._g_flags, edges.flags))
        return self._advance(edges.events)

    def validate(self, batch: EdgeBatch) -> None:
        """Check that a batch belongs to one of the two encoders and to the configured counter.

        Raises:
            EncoderDataError: unknown encoder or wrong counter width.
        """
        encoder = self.gear_encoder if batch.encoder == self.gear_encoder.name \
            else self.pinion_encoder
        self._checked(batch, encoder)

    def edge_interval(self, encoder: str) -> int:
        """Reference edge interval of one encoder's stream, counts (0 before its 9th edge)."""
        cleaner = self._gear if encoder == self.gear_encoder.name else self._pinion
        return cleaner.reference_interval

    def _checked(self, batch: EdgeBatch, encoder: Encoder) -> tuple[int, np.ndarray]:
        """Check that a batch belongs to the expected encoder and counter."""
        if batch.encoder != encoder.name:
            raise EncoderDataError(
                f'expected a batch of encoder {encoder.name!r} ({encoder.shaft} shaft), '
                f'got encoder {batch.encoder!r}.'
            )
        if int(batch.counter_bits) != self._bits:
            raise EncoderDataError(
                f'encoder {batch.encoder!r}: batch counter_bits {batch.counter_bits} differs from '
                f'the configured timer counter_bits {self._bits}.'
            )
        return int(batch.first_index), np.asarray(batch.edge_ticks)

    def _align_gear(self) -> bool:
        """Put the gear counts on the pinion time base once both first counts are known."""
        if self._gear_shift is not None:
            return True
        if self._pinion.first_raw is None or self._gear.first_raw is None:
            return False
        mask = (1 << self._bits) - 1
        half = 1 << (self._bits - 1)
        delta = ((self._gear.first_raw - self._pinion.first_raw + half) & mask) - half
        self._gear_shift = self._pinion.first_raw + delta - self._gear.first_raw
        self._g_ticks = self._g_ticks + self._gear_shift
        return True

    def _advance(self, events: list[EdgeEvent]) -> StreamUpdate:
        """Compute every pinion sample whose gear neighbourhood is now confirmed."""
        if not self._align_gear() or self._p_ticks.size == 0:
            return StreamUpdate(_empty_te(), events)
        n = self._p_ticks.size
        index, time_s, te = np.empty(n, np.int64), np.empty(n), np.empty(n)
        excluded = np.empty(n, np.int64)
        consumed, n_valid, n_excluded, j_last = sample_pinion_edges(
            self._p_ticks, self._p_lines, self._p_flags, self._g_ticks, self._g_lines,
            self._g_flags, self.interpolation == CUBIC, self.ratio.a, self.ratio.b,
            self.ratio.rad_per_unit, self._pinion.first_raw, self._frequency_hz,
            self._reference, self._reference_q, self.calibration is not None,
            self._p_error, self._p_phase, self._g_error, self._g_phase,
            index, time_s, te, excluded,
        )
        if consumed == 0:
            return StreamUpdate(_empty_te(), events)
        self._p_ticks = self._p_ticks[consumed:]
        self._p_lines = self._p_lines[consumed:]
        self._p_flags = self._p_flags[consumed:]
        self._trim_gear(j_last)
        return StreamUpdate(TeBatch(index[:n_valid], time_s[:n_valid], te[:n_valid]), events,
                            excluded[:n_excluded])

    def _trim_gear(self, j_last: int) -> None:
        """Forget gear edges that no future pinion sample can need."""
        keep_from = max(0, j_last - self._behind)
        if keep_from:
            self._g_ticks = self._g_ticks[keep_from:]
            self._g_lines = self._g_lines[keep_from:]
            self._g_flags = self._g_flags[keep_from:]
