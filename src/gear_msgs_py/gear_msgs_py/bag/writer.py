"""Bag writer: rosbag2 version 9, MCAP storage, QoS recorded, flushed regularly, always closed.

A writer that is killed (SIGKILL) cannot write its index or ``metadata.yaml``; what it flushed is
still in the MCAP file, and ``gear-bag recover`` (``gear_msgs_py.bag.recovery``) rebuilds a
complete bag from it. Flushing closes the pending MCAP chunk and hands it to the OS every
``flush_interval_s`` (1 s by default) of message log time, which bounds what a kill can lose.
Flushing follows the messages' log time, not the wall clock, so that the same messages always
give the same file (a live recorder stamps receive times, so there the two agree).
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator
from pathlib import Path
from types import FrameType, TracebackType
from typing import Any

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

from gear_msgs_py import codecs, topics
from gear_msgs_py.errors import BagError
from gear_msgs_py.messages import EdgeBatch, Spectrum, TeBatch, TrueTeBatch
from gear_msgs_py.rig_config import RigConfig
from gear_msgs_py.topics import Durability, QosSpec, Reliability, Topic

_ZERO = QosTime(0, 0)
_INFINITE = QosTime(9223372036, 854775807)  # rmw's "infinite" duration as rosbag2 stores it


def qos_to_rosbags(spec: QosSpec) -> Qos:
    """Return the rosbags QoS record for ``spec`` (what rosbag2 stores as offered QoS)."""
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=spec.depth,
        reliability=(
            QosReliability.RELIABLE
            if spec.reliability is Reliability.RELIABLE
            else QosReliability.BEST_EFFORT
        ),
        durability=(
            QosDurability.TRANSIENT_LOCAL
            if spec.durability is Durability.TRANSIENT_LOCAL
            else QosDurability.VOLATILE
        ),
        deadline=_INFINITE,
        lifespan=_INFINITE,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=_INFINITE,
        avoid_ros_namespace_conventions=False,
    )


def qos_from_rosbags(profiles: list[Qos]) -> QosSpec:
    """Return the QosSpec of the first offered profile (volatile reliable depth 10 if none)."""
    if not profiles:
        return QosSpec(depth=10)
    first = profiles[0]
    return QosSpec(
        depth=max(1, int(first.depth)),
        reliability=(
            Reliability.BEST_EFFORT
            if first.reliability == QosReliability.BEST_EFFORT
            else Reliability.RELIABLE
        ),
        durability=(
            Durability.TRANSIENT_LOCAL
            if first.durability == QosDurability.TRANSIENT_LOCAL
            else Durability.VOLATILE
        ),
    )


class BagWriter:
    """Write contract messages (or raw CDR of any topic) into a new MCAP bag.

    Use as a context manager: the bag is closed (index and metadata.yaml written) on every exit,
    exceptions and KeyboardInterrupt included.

    Args:
        path: bag directory to create (must not exist).
        compress: zstd-compress MCAP chunks (transparent to readers).
        flush_interval_s: close and flush the pending chunk whenever the log time has advanced
            this much since the last flush (s).

    Raises:
        BagError: the bag cannot be created (exists, unwritable).
    """

    def __init__(
        self, path: str | Path, *, compress: bool = True, flush_interval_s: float = 1.0
    ) -> None:
        self.path = Path(path)
        self.flush_interval_s = flush_interval_s
        try:
            self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
            if compress:
                self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
            self._writer.open()
        except (WriterError, OSError) as exc:
            raise BagError(f'cannot create bag {self.path}: {exc}') from None
        self._connections: dict[str, Any] = {}
        self._last_flush_ns: int | None = None
        self.counts: dict[str, int] = {}
        self.closed = False

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def add_topic(self, name: str, msgtype: str, qos: QosSpec) -> None:
        """Declare a topic (done implicitly by the typed ``write_*`` methods)."""
        if name in self._connections:
            return
        try:
            self._connections[name] = self._writer.add_connection(
                name, msgtype, typestore=codecs.typestore(),
                offered_qos_profiles=[qos_to_rosbags(qos)],
            )
        except (WriterError, KeyError) as exc:
            raise BagError(f'cannot add topic {name} ({msgtype}) to {self.path}: {exc}') from None
        self.counts[name] = 0

    def write_raw(self, name: str, data: bytes | memoryview, t_ns: int) -> None:
        """Write CDR bytes of a declared topic at log time ``t_ns``.

        Raises:
            BagError: the topic was not declared, the writer is closed or the disk is full.
        """
        if self.closed:
            raise BagError(f'bag {self.path} is closed')
        try:
            connection = self._connections[name]
        except KeyError:
            raise BagError(f'topic {name} was not added to bag {self.path}') from None
        try:
            self._writer.write(connection, int(t_ns), data)
        except OSError as exc:
            raise BagError(f'cannot write to bag {self.path}: {exc}') from None
        self.counts[name] += 1
        if self._last_flush_ns is None:
            self._last_flush_ns = int(t_ns)
        elif int(t_ns) - self._last_flush_ns >= self.flush_interval_s * 1e9:
            self.flush()
            self._last_flush_ns = int(t_ns)

    def write(self, topic: Topic, data: bytes, t_ns: int) -> None:
        """Write CDR bytes of a contract topic, declaring it with its contract QoS.

        The topic is stored fully qualified in the root namespace ('/rig/config'), as
        ``ros2 bag record`` stores what it records.
        """
        name = topic.name if topic.name.startswith('/') else '/' + topic.name
        self.add_topic(name, topic.msgtype, topic.qos)
        self.write_raw(name, data, t_ns)

    def write_config(self, config: RigConfig, t_ns: int) -> None:
        """Write the (latched) rig configuration."""
        self.write(topics.CONFIG, codecs.encode_config(config), t_ns)

    def write_edges(self, batch: EdgeBatch, t_ns: int) -> None:
        """Write one encoder's edge batch on its own topic."""
        self.write(topics.EDGE_TOPICS[batch.encoder], codecs.encode_edges(batch), t_ns)

    def write_te(self, batch: TeBatch, t_ns: int) -> None:
        """Write reconstructed TE samples."""
        self.write(topics.TE, codecs.encode_te(batch), t_ns)

    def write_true_te(self, batch: TrueTeBatch, t_ns: int) -> None:
        """Write ground-truth TE."""
        self.write(topics.TRUE_TE, codecs.encode_true_te(batch), t_ns)

    def write_spectrum(self, spectrum: Spectrum, t_ns: int) -> None:
        """Write one window's spectrum."""
        self.write(topics.SPECTRUM, codecs.encode_spectrum(spectrum), t_ns)

    def flush(self) -> None:
        """Close the pending MCAP chunk and hand it to the OS, so a kill cannot lose it."""
        storage = getattr(self._writer, 'storage', None)
        chunk = getattr(storage, 'chunk', None)
        try:
            if chunk is not None and chunk.bio.tell():
                storage.close_chunk()
            bio = getattr(storage, 'bio', None)
            if bio is not None:
                bio.flush()
        except OSError as exc:
            raise BagError(f'cannot flush bag {self.path}: {exc}') from None

    def close(self) -> None:
        """Write the MCAP summary and metadata.yaml; safe to call twice."""
        if self.closed:
            return
        self.closed = True
        try:
            self._writer.close()
        except (WriterError, OSError) as exc:
            with contextlib.suppress(Exception):
                self._writer.abort()
            raise BagError(f'cannot close bag {self.path}: {exc}') from None


@contextlib.contextmanager
def terminate_as_exit() -> Iterator[None]:
    """Turn SIGTERM (and SIGHUP) into SystemExit inside the block, so writers close cleanly."""

    def _raise(signum: int, frame: FrameType | None) -> None:
        raise SystemExit(128 + signum)

    previous = {sig: signal.signal(sig, _raise) for sig in (signal.SIGTERM, signal.SIGHUP)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
