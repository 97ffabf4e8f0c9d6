"""Bag reader for offline tools: decoded contract streams, no rclpy needed.

``read_messages`` yields every message of a bag with its raw CDR and, for contract topics, the
decoded object; ``load_run`` gathers one run (config, both edge streams, TE, ground truth) into
arrays. A bag whose index or metadata.yaml is missing (a killed recorder) is read by streaming
its MCAP file, with a warning in ``RecordedRun.notes``; messages that cannot be decoded are
skipped and counted, never silently.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rosbags.rosbag2 import Reader

from gear_msgs_py import codecs
from gear_msgs_py.bag.writer import qos_from_rosbags
from gear_msgs_py.errors import BagError, CodecError, ConfigError
from gear_msgs_py.messages import EdgeBatch, TeBatch, TrueTeBatch
from gear_msgs_py.rig_config import RigConfig
from gear_msgs_py.topics import QosSpec, Topic, topic_by_name


@dataclass(frozen=True)
class BagMessage:
    """One recorded message: topic, type, log time, raw CDR and the contract topic (if any)."""

    topic: str
    msgtype: str
    t_ns: int
    data: bytes
    contract: Topic | None
    qos: QosSpec


def _mcap_files(path: Path) -> list[Path]:
    if path.is_file() and path.suffix == '.mcap':
        return [path]
    if not path.is_dir():
        raise BagError(f'{path} is not a bag directory or an .mcap file')
    files = sorted(path.glob('*.mcap'))
    if not files:
        raise BagError(f'{path} holds no .mcap file')
    return files


def read_messages(path: str | Path, notes: list[str] | None = None) -> Iterator[BagMessage]:
    """Yield every message of a bag in log-time order.

    A bag without metadata.yaml, or whose MCAP lacks its summary, is streamed record by record
    (``gear_msgs_py.bag.recovery.stream_mcap``) as far as it is readable.

    Args:
        path: bag directory or .mcap file.
        notes: if given, a sentence is appended for every file that ended early (truncated),
            saying how many messages were read before the damage, and when an indexed bag
            could not be opened by its index (it is then streamed).

    Raises:
        BagError: the path is not a bag or cannot be read at all.
    """
    path = Path(path)
    reader = None
    if path.is_dir() and (path / 'metadata.yaml').exists():
        try:
            reader = Reader(path)
            reader.open()
        except Exception as exc:  # rosbags raises ReaderError and assorted parse errors
            reader = None
            if notes is not None:
                notes.append(f'cannot open bag {path} by its index ({exc}): streamed its MCAP '
                             f'file instead; `gear-bag recover {path}` rebuilds it')
    if reader is not None:
        try:
            for conn, t_ns, raw in reader.messages():
                yield _message(conn.topic, conn.msgtype, t_ns, raw,
                               qos_from_rosbags(conn.ext.offered_qos_profiles))
        except BagError:
            raise
        except Exception as exc:
            hint = f'try `gear-bag recover {path}`'
            raise BagError(f'bag {path} is damaged ({exc}); {hint}') from None
        finally:
            reader.close()
        return
    from gear_msgs_py.bag.recovery import stream_mcap

    for file in _mcap_files(path):
        streamed = stream_mcap(file)
        if not streamed.complete and notes is not None:
            notes.append(f'{file} is truncated: {len(streamed.messages)} messages read, the rest '
                         f'is lost ({streamed.stopped_by})')
        for rec in streamed.messages:
            yield _message(rec.topic, rec.msgtype, rec.t_ns, rec.data, rec.qos)


def _message(topic: str, msgtype: str, t_ns: int, raw: Any, qos: QosSpec) -> BagMessage:
    contract = topic_by_name(topic)
    if contract is not None and contract.msgtype != msgtype:
        contract = None
    return BagMessage(topic, msgtype, int(t_ns), bytes(raw), contract, qos)


@dataclass
class RecordedRun:
    """One run read from a bag.

    Attributes:
        config: the (first) rig configuration.
        configs: every configuration recorded (re-initialisations add more).
        edge_batches: per encoder, the decoded batches in order (gaps visible via first_index).
        te: reconstructed TE, all batches joined, or None.
        true_te: ground truth, all batches joined, or None.
        foreign_topics: topics outside the contract (skipped), with message counts.
        skipped: messages of contract topics that failed to decode, with the reason.
        notes: warnings about how the bag was read.
    """

    config: RigConfig
    configs: list[RigConfig]
    edge_batches: dict[str, list[EdgeBatch]]
    te: TeBatch | None
    true_te: TrueTeBatch | None
    foreign_topics: dict[str, int] = field(default_factory=dict)
    skipped: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def edges(self) -> dict[str, EdgeBatch]:
        """Each encoder's stream as one batch.

        Raises:
            BagError: a stream is missing or has a gap (use ``edge_batches`` to see it).
        """
        out = {}
        for name in ('pinion', 'gear'):
            batches = self.edge_batches.get(name)
            if not batches:
                raise BagError(f'the bag holds no {name} edge stream')
            try:
                out[name] = EdgeBatch.concatenate(batches)
            except CodecError as exc:
                raise BagError(str(exc)) from None
        return out


def load_run(path: str | Path) -> RecordedRun:
    """Read one run (config, edges, TE, ground truth) from a bag.

    Raises:
        BagError: unreadable bag, or no rig configuration in it.
    """
    configs: list[RigConfig] = []
    edges: dict[str, list[EdgeBatch]] = {'pinion': [], 'gear': []}
    te: list[TeBatch] = []
    truth: list[TrueTeBatch] = []
    foreign: dict[str, int] = {}
    skipped: list[str] = []
    notes: list[str] = []
    path = Path(path)
    if path.is_dir() and not (path / 'metadata.yaml').exists():
        notes.append(f'{path} has no metadata.yaml: read by streaming its MCAP file')
    for msg in read_messages(path, notes):
        if msg.contract is None:
            foreign[msg.topic] = foreign.get(msg.topic, 0) + 1
            continue
        kind = msg.contract.kind
        try:
            if kind == 'config':
                configs.append(codecs.decode_config(msg.data))
            elif kind == 'edges':
                batch = codecs.decode_edges(msg.data)
                edges[batch.encoder].append(batch)
            elif kind == 'te':
                te.append(codecs.decode_te(msg.data))
            elif kind == 'true_te':
                truth.append(codecs.decode_true_te(msg.data))
        except (CodecError, ConfigError) as exc:
            skipped.append(f'{msg.topic} at {msg.t_ns} ns: {exc}')
    if not configs:
        why = ''
        if skipped:
            why = f' ({len(skipped)} messages rejected, first: {skipped[0]})'
        elif foreign:
            why = f' (only topics outside the gear_twin contract: {", ".join(sorted(foreign))})'
        elif notes:
            why = f' ({notes[-1]})'
        raise BagError(f'bag {path} holds no rig configuration on rig/config{why}')
    if len({c.to_json() for c in configs}) > 1:
        notes.append(f'{len(configs)} different configurations recorded; using the first')
    return RecordedRun(
        config=configs[0],
        configs=configs,
        edge_batches=edges,
        te=TeBatch.concatenate(te) if te else None,
        true_te=TrueTeBatch.concatenate(truth) if truth else None,
        foreign_topics=foreign,
        skipped=skipped,
        notes=notes,
    )
