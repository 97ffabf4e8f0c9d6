"""Whole-record TE reconstruction (paper Sec. 3.3, Eq. 6) and its result type.

`reconstruct` runs the streaming reconstructor over whole records, so the two can never
disagree; the streaming tests check that any chunking gives the same bits.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from gear_encoders.stream import StreamingReconstructor
from gear_msgs_py.messages import TeBatch

if TYPE_CHECKING:
    from gear_encoders.calibration import EncoderCalibration
    from gear_encoders.edge_checks import EdgeEvent
    from gear_msgs_py.messages import EdgeBatch
    from gear_msgs_py.rig_config import RigConfig


@dataclass(frozen=True)
class TeResult:
    """Reconstructed TE of a record.

    Attributes:
        edge_index: pinion line number i of Eq. 6, from the first pinion edge (int64).
        time_s: time of each sample since the first pinion edge (s).
        te_rad: TE in pinion rad, offset fixed at the first valid sample (which reads 0).
        base_radius_m: pinion base radius rb1, for te_um.
        events: detected faults of both edge streams.
        excluded_edge_index: pinion line numbers whose sample was withheld.
    """

    edge_index: np.ndarray
    time_s: np.ndarray
    te_rad: np.ndarray
    base_radius_m: float
    events: list[EdgeEvent] = field(default_factory=list)
    excluded_edge_index: np.ndarray = field(default_factory=lambda: np.empty(0, np.int64))

    @property
    def te_um(self) -> np.ndarray:
        """TE on the pinion base circle (um): rb1 x TE(rad)."""
        return self.te_rad * self.base_radius_m * 1e6

    def count(self, kind: str) -> int:
        """Number of edges concerned by events of one kind ('missing', 'spurious', 'gap', ...)."""
        return int(sum(event.count for event in self.events if event.kind == kind))

    def without_linear_drift(self) -> TeResult:
        """The same record with the least-squares line in time removed (whole-record only).

        A slow drift (thermal growth, a speed ramp with an encoder offset) is not dynamics; it
        can only be estimated on the whole record, so the streaming output keeps it.

        Returns:
            A copy whose te_rad has zero mean and no linear trend.
        """
        if self.te_rad.size < 2:
            return replace(self, te_rad=self.te_rad - self.te_rad.mean())
        t = self.time_s - self.time_s.mean()
        slope = np.dot(t, self.te_rad - self.te_rad.mean()) / np.dot(t, t)
        return replace(self, te_rad=self.te_rad - self.te_rad.mean() - slope * t)

    def to_batch(self) -> TeBatch:
        """The samples as a TeBatch message."""
        return TeBatch(edge_index=self.edge_index, time_s=self.time_s, te_rad=self.te_rad)


def _as_list(batches: EdgeBatch | Sequence[EdgeBatch]) -> list[EdgeBatch]:
    """One batch or a sequence of batches, as a list."""
    return list(batches) if isinstance(batches, Sequence) else [batches]


def reconstruct(
    pinion: EdgeBatch | Sequence[EdgeBatch],
    gear: EdgeBatch | Sequence[EdgeBatch],
    config: RigConfig,
    interpolation: str = 'linear',
    calibration: EncoderCalibration | None = None,
) -> TeResult:
    """TE of a whole record by the angular method (Eq. 6).

    Args:
        pinion: the pinion edge stream, as one EdgeBatch or its messages in order (a message
            sequence lets index jumps reveal dropped messages exactly).
        gear: the gear edge stream, likewise.
        config: rig configuration (tooth numbers, encoders, timer).
        interpolation: 'linear' (the paper) or 'cubic' gear-angle interpolation.
        calibration: learnt per-line encoder errors to correct (None: nominal lines).

    Returns:
        The TE samples, events and withheld samples.

    Raises:
        EncoderDataError: batches of the wrong encoder or counter width, or out of order.
    """
    stream = StreamingReconstructor(config, interpolation=interpolation, calibration=calibration)
    updates = [stream.push_pinion(batch) for batch in _as_list(pinion)]
    updates += [stream.push_gear(batch) for batch in _as_list(gear)]
    return TeResult(
        edge_index=np.concatenate([u.te.edge_index for u in updates]),
        time_s=np.concatenate([u.te.time_s for u in updates]),
        te_rad=np.concatenate([u.te.te_rad for u in updates]),
        base_radius_m=float(config.gear_pair.base_radius_m[0]),
        events=[event for u in updates for event in u.events],
        excluded_edge_index=np.concatenate([u.excluded_edge_index for u in updates]),
    )
