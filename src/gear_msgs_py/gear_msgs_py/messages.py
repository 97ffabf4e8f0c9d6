"""In-memory forms of the stream messages: numpy arrays with their meaning attached.

These are what cores, nodes and offline tools exchange; ``gear_msgs_py.codecs`` turns them into
the CDR bytes of standard ``std_msgs`` messages and back. Arrays are 1-D, contiguous and of the
stated dtype; the constructors convert (without copying when already right) and check lengths.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from gear_msgs_py.errors import CodecError
from gear_msgs_py.rig_config import WHEELS


def _array(name: str, value: object, dtype: type) -> np.ndarray:
    array = np.ascontiguousarray(value, dtype=dtype)
    if array.ndim != 1:
        raise CodecError(f'{name} must be 1-D, got shape {array.shape}')
    return array


def _same_length(kind: str, **arrays: np.ndarray) -> None:
    lengths = {k: len(v) for k, v in arrays.items()}
    if len(set(lengths.values())) > 1:
        raise CodecError(f'{kind} arrays must have equal lengths, got {lengths}')


@dataclass(frozen=True, eq=False)
class EdgeBatch:
    """Raw timer counts latched at successive rising edges of one encoder.

    Attributes:
        encoder: 'pinion' or 'gear'.
        first_index: stream index of ``edge_ticks[0]`` (edges counted from the stream start),
            so a consumer sees a lost batch as a jump in the index.
        edge_ticks: uint32 counts of the free-running timer, wrapping at 2**counter_bits.
        counter_bits: width of the hardware counter (8..32 on the wire).
    """

    encoder: str
    first_index: int
    edge_ticks: np.ndarray
    counter_bits: int = 32

    def __post_init__(self) -> None:
        if self.encoder not in WHEELS:
            raise CodecError(f'edge batch encoder must be one of {WHEELS}, got {self.encoder!r}')
        if int(self.first_index) != self.first_index or self.first_index < 0:
            raise CodecError(f'edge batch first_index must be >= 0, got {self.first_index}')
        if not 8 <= int(self.counter_bits) <= 32:
            raise CodecError(f'edge batch counter_bits must be in [8, 32], got {self.counter_bits}')
        ticks = np.asarray(self.edge_ticks)
        if ticks.size and ticks.dtype.kind not in 'ui':
            raise CodecError(f'edge_ticks must be integer counts, got dtype {ticks.dtype}')
        if ticks.size and (ticks.min() < 0 or int(ticks.max()) >= 1 << int(self.counter_bits)):
            raise CodecError(f'edge_ticks exceed the {self.counter_bits}-bit counter range')
        object.__setattr__(self, 'edge_ticks', _array('edge_ticks', ticks, np.uint32))
        object.__setattr__(self, 'first_index', int(self.first_index))
        object.__setattr__(self, 'counter_bits', int(self.counter_bits))

    def __len__(self) -> int:
        return len(self.edge_ticks)

    @property
    def next_index(self) -> int:
        """Stream index the next batch of a gap-free stream starts at."""
        return self.first_index + len(self.edge_ticks)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, EdgeBatch):
            return NotImplemented
        return (
            (self.encoder, self.first_index, self.counter_bits)
            == (other.encoder, other.first_index, other.counter_bits)
            and np.array_equal(self.edge_ticks, other.edge_ticks)
        )

    @staticmethod
    def concatenate(batches: Sequence[EdgeBatch]) -> EdgeBatch:
        """Join consecutive batches of one stream into one.

        Raises:
            CodecError: the batches mix encoders or counter widths, or do not follow each other.
        """
        if not batches:
            raise CodecError('cannot concatenate an empty list of edge batches')
        first = batches[0]
        for prev, nxt in itertools.pairwise(batches):
            if (nxt.encoder, nxt.counter_bits) != (first.encoder, first.counter_bits):
                raise CodecError('edge batches of different encoders or counter widths')
            if nxt.first_index != prev.next_index:
                raise CodecError(
                    f'{first.encoder} edge stream has a gap: batch starts at edge '
                    f'{nxt.first_index}, expected {prev.next_index}'
                )
        ticks = np.concatenate([b.edge_ticks for b in batches])
        return EdgeBatch(first.encoder, first.first_index, ticks, first.counter_bits)


@dataclass(frozen=True, eq=False)
class _Columns:
    """Equal-length float/int columns; subclasses name them in ``COLUMNS``."""

    COLUMNS: ClassVar[tuple[tuple[str, type], ...]] = ()

    def __post_init__(self) -> None:
        arrays = {n: _array(n, getattr(self, n), t) for n, t in self.COLUMNS}
        _same_length(type(self).__name__, **arrays)
        for name, array in arrays.items():
            object.__setattr__(self, name, array)

    def __len__(self) -> int:
        return len(getattr(self, self.COLUMNS[0][0]))

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return all(np.array_equal(getattr(self, n), getattr(other, n)) for n, _ in self.COLUMNS)

    @classmethod
    def concatenate(cls, batches: Sequence[_Columns]) -> _Columns:
        """Join batches column by column (no continuity check: TE may have gaps)."""
        if not batches:
            raise CodecError(f'cannot concatenate an empty list of {cls.__name__}')
        return cls(*(np.concatenate([getattr(b, n) for b in batches]) for n, _ in cls.COLUMNS))


@dataclass(frozen=True, eq=False)
class TeBatch(_Columns):
    """Transmission error, one sample per pinion edge (angular method, Eq. 6).

    Attributes:
        edge_index: pinion edge index of each sample (a jump is a gap).
        time_s: pinion edge time since the stream's first pinion edge, s.
        te_rad: TE in rad of the pinion (times rb1 gives the TE on the base circle).
    """

    edge_index: np.ndarray
    time_s: np.ndarray
    te_rad: np.ndarray
    COLUMNS = (('edge_index', np.int64), ('time_s', np.float64), ('te_rad', np.float64))


@dataclass(frozen=True, eq=False)
class TrueTeBatch(_Columns):
    """The simulator's ground-truth TE at (decimated) solver steps.

    Attributes:
        time_s: simulated time, s.
        pinion_angle_rad: rigid-body pinion angle, rad.
        te_rad: true TE at the gear bodies (the mesh), rad of the pinion.
        encoder_te_rad: true TE at the encoder nodes (the shaft free ends, what the encoders
            measure), rad of the pinion: te_rad plus the shaft twist in between.
    """

    time_s: np.ndarray
    pinion_angle_rad: np.ndarray
    te_rad: np.ndarray
    encoder_te_rad: np.ndarray
    COLUMNS = (('time_s', np.float64), ('pinion_angle_rad', np.float64), ('te_rad', np.float64),
               ('encoder_te_rad', np.float64))


@dataclass(frozen=True, eq=False)
class Spectrum(_Columns):
    """One window's TE amplitude spectrum.

    Attributes:
        frequency_hz: line frequencies, Hz.
        amplitude: absolute amplitude, rad of the pinion.
        first_edge_index: pinion edge index of the window's first sample (same for all lines).
    """

    frequency_hz: np.ndarray
    amplitude: np.ndarray
    first_edge_index: np.ndarray
    COLUMNS = (
        ('frequency_hz', np.float64),
        ('amplitude', np.float64),
        ('first_edge_index', np.int64),
    )

    @classmethod
    def of_window(
        cls, frequency_hz: np.ndarray, amplitude: np.ndarray, first_edge: int
    ) -> Spectrum:
        """Build a spectrum whose lines all belong to the window starting at ``first_edge``."""
        freq = np.asarray(frequency_hz, dtype=np.float64)
        return cls(freq, amplitude, np.full(len(freq), first_edge, dtype=np.int64))


@dataclass(frozen=True)
class DiagnosticStatusData:
    """One ``diagnostic_msgs/DiagnosticStatus``: level 0 OK, 1 WARN, 2 ERROR, 3 STALE."""

    name: str
    level: int
    message: str
    hardware_id: str = ''
    values: tuple[tuple[str, str], ...] = ()

    OK: ClassVar[int] = 0
    WARN: ClassVar[int] = 1
    ERROR: ClassVar[int] = 2
    STALE: ClassVar[int] = 3

    def value(self, key: str) -> str | None:
        """Return the value stored under ``key``, or None."""
        return dict(self.values).get(key)
