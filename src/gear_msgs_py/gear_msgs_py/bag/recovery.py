"""Recovery of bags whose writer was killed: stream the MCAP records that reached the disk.

A killed writer leaves an MCAP file without summary or footer and no metadata.yaml. The data
chunks flushed before the kill are intact; the independent ``mcap`` package reads them one record
at a time until the file ends. ``recover_bag`` writes what was found into a new, complete bag
(``gear-bag recover BAG [OUT]``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from rosbags.rosbag2.metadata import parse_qos

from gear_msgs_py.bag.writer import BagWriter, qos_from_rosbags
from gear_msgs_py.errors import BagError
from gear_msgs_py.topics import QosSpec


@dataclass(frozen=True)
class StreamedMessage:
    """A message read straight from MCAP records."""

    topic: str
    msgtype: str
    t_ns: int
    data: bytes
    qos: QosSpec


@dataclass
class StreamedMcap:
    """What streaming an MCAP file found: its messages and whether it ended cleanly."""

    messages: list[StreamedMessage] = field(default_factory=list)
    complete: bool = False
    stopped_by: str | None = None


def _channel_qos(channel: Channel) -> QosSpec:
    text = channel.metadata.get('offered_qos_profiles', '')
    try:
        return qos_from_rosbags(parse_qos(text) if text else [])
    except Exception:  # malformed YAML in a foreign bag: fall back to the default
        return qos_from_rosbags([])


def stream_mcap(path: str | Path) -> StreamedMcap:
    """Read every message record of an MCAP file, stopping quietly where it is truncated.

    Raises:
        BagError: the file cannot be opened or is not MCAP at all.
    """
    result = StreamedMcap()
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, str, QosSpec]] = {}
    try:
        handle = Path(path).open('rb')  # noqa: SIM115 - closed by the `with` below
    except OSError as exc:
        raise BagError(f'cannot open {path}: {exc}') from None
    with handle:
        if handle.read(8) != b'\x89MCAP0\r\n':
            raise BagError(f'{path} is not an MCAP file')
        handle.seek(0)
        try:
            for record in StreamReader(handle).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record.name
                elif isinstance(record, Channel):
                    msgtype = schemas.get(record.schema_id, '')
                    channels[record.id] = (record.topic, msgtype, _channel_qos(record))
                elif isinstance(record, Message) and record.channel_id in channels:
                    topic, msgtype, qos = channels[record.channel_id]
                    result.messages.append(
                        StreamedMessage(topic, msgtype, record.log_time, bytes(record.data), qos)
                    )
            result.complete = True
        except Exception as exc:  # the mcap reader signals truncation with assorted errors
            result.stopped_by = f'{type(exc).__name__}: {exc}'
    result.messages.sort(key=lambda m: m.t_ns)
    return result


@dataclass(frozen=True)
class RecoveryReport:
    """Outcome of ``recover_bag``: counts per topic and what could not be kept."""

    output: Path
    counts: dict[str, int]
    complete_source: bool
    stopped_by: str | None
    skipped_topics: dict[str, str]


def recover_bag(source: str | Path, output: str | Path | None = None) -> RecoveryReport:
    """Rebuild a complete bag from the MCAP file(s) of a damaged one.

    Args:
        source: the damaged bag directory (or its .mcap file).
        output: directory of the new bag; default ``<source>-recovered``.

    Raises:
        BagError: the source holds no readable MCAP, or the output exists.
    """
    source = Path(source)
    files = [source] if source.is_file() else sorted(source.glob('*.mcap'))
    if not files:
        raise BagError(f'{source} holds no .mcap file to recover')
    out = Path(output) if output is not None else source.with_name(source.name + '-recovered')
    skipped: dict[str, str] = {}
    complete = True
    stopped_by = None
    with BagWriter(out) as writer:
        for file in files:
            streamed = stream_mcap(file)
            complete = complete and streamed.complete
            stopped_by = stopped_by or streamed.stopped_by
            for msg in streamed.messages:
                if msg.topic in skipped:
                    continue
                try:
                    writer.add_topic(msg.topic, msg.msgtype, msg.qos)
                except BagError as exc:
                    skipped[msg.topic] = str(exc)
                    continue
                writer.write_raw(msg.topic, msg.data, msg.t_ns)
        counts = dict(writer.counts)
    return RecoveryReport(out, counts, complete, stopped_by, skipped)
