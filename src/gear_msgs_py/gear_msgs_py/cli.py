"""`gear-bag`: inspect, check and recover gear_twin bags without ROS tools.

Commands:
    gear-bag info BAG [--json]          topics, types, QoS, counts, duration, config summary
    gear-bag recover BAG [OUT] [--json] rebuild a complete bag from a killed recorder's MCAP
    gear-bag echo BAG TOPIC [-n N]      decoded messages of one topic, one JSON line each
    gear-bag import-log --rig RIG.json --pinion FILE --gear FILE [--format csv|u32] OUT
                                        measured encoder logs -> contract bag
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gear_msgs_py import codecs
from gear_msgs_py.bag import read_messages, recover_bag
from gear_msgs_py.errors import ContractError
from gear_msgs_py.log_import import FORMATS, import_log


def _info(args: argparse.Namespace) -> int:
    topics: dict[str, dict[str, Any]] = {}
    first = last = None
    config = None
    notes: list[str] = []
    for msg in read_messages(args.bag, notes):
        entry = topics.setdefault(msg.topic, {
            'type': msg.msgtype,
            'count': 0,
            'contract': msg.contract is not None,
            'reliability': msg.qos.reliability.value,
            'durability': msg.qos.durability.value,
            'depth': msg.qos.depth,
        })
        entry['count'] += 1
        first = msg.t_ns if first is None else min(first, msg.t_ns)
        last = msg.t_ns if last is None else max(last, msg.t_ns)
        if msg.contract is not None and msg.contract.kind == 'config' and config is None:
            try:
                config = codecs.decode_config(msg.data)
            except ContractError as exc:
                notes.append(f'{msg.topic} at {msg.t_ns} ns not decodable: {exc}')
    foreign = sorted(name for name, t in topics.items() if not t['contract'])
    if foreign:
        notes.append(f'topics outside the gear_twin contract: {", ".join(foreign)}')
    info = {
        'bag': str(args.bag),
        'complete': ((Path(args.bag) / 'metadata.yaml').exists()
                     and not any(' is truncated: ' in n or n.startswith('cannot open bag')
                                 for n in notes)),
        'messages': sum(t['count'] for t in topics.values()),
        'duration_s': 0.0 if first is None else (last - first) / 1e9,
        'topics': topics,
        'scenario': None if config is None else config.scenario.name,
        'operating_point': None if config is None else {
            'pinion_speed_hz': config.operating_point.pinion_speed_hz,
            'load_stage': config.operating_point.load_stage,
            'pinion_torque_nm': config.operating_point.pinion_torque_nm,
        },
        'notes': notes,
    }
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        print(f"{info['bag']}: {info['messages']} messages over {info['duration_s']:.3f} s"
              f"{'' if info['complete'] else ' (no metadata.yaml: run gear-bag recover)'}")
        for name, t in topics.items():
            print(f"  {name:32s} {t['type']:40s} {t['count']:8d}  {t['reliability']}/"
                  f"{t['durability']}")
        for note in notes:
            print(f'  note: {note}')
    return 0


def _recover(args: argparse.Namespace) -> int:
    report = recover_bag(args.bag, args.out)
    result = {
        'output': str(report.output),
        'counts': report.counts,
        'source_complete': report.complete_source,
        'stopped_by': report.stopped_by,
        'skipped_topics': report.skipped_topics,
    }
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        total = sum(report.counts.values())
        print(f'recovered {total} messages into {report.output}'
              + ('' if report.complete_source else
                 f' (source ended early: {report.stopped_by}; what the recorder had not flushed'
                 f' yet, at most its flush_interval_s of recording, is lost)'))
        for topic, why in report.skipped_topics.items():
            print(f'  skipped {topic}: {why}')
    return 0


def _summary(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if hasattr(value, '__dataclass_fields__'):
        return {k: _summary(getattr(value, k)) for k in value.__dataclass_fields__}
    if isinstance(value, list | tuple):
        return [_summary(v) for v in value]
    return value


def _echo(args: argparse.Namespace) -> int:
    shown = 0
    for msg in read_messages(args.bag):
        if msg.topic.lstrip('/') != args.topic.lstrip('/'):
            continue
        body: Any
        if msg.contract is None:
            body = {'raw_bytes': len(msg.data)}
        elif msg.contract.kind == 'config':
            body = codecs.decode_config(msg.data).to_dict()
        else:
            body = _summary(codecs.decode(msg.contract.kind, msg.data))
        print(json.dumps({'t_ns': msg.t_ns, 'topic': msg.topic, 'message': body}))
        shown += 1
        if args.n and shown >= args.n:
            break
    if shown == 0:
        raise ContractError(f'no message on topic {args.topic} in {args.bag}')
    return 0


def _import_log(args: argparse.Namespace) -> int:
    report = import_log(args.rig, args.pinion, args.gear, args.out, args.format)
    result = {'bag': str(report.bag), 'edges': report.edges, 'duration_s': report.duration_s}
    print(json.dumps(result) if args.json else
          f"wrote {report.bag}: {report.edges} edges over {report.duration_s:.3f} s")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """Return the gear-bag argument parser."""
    parser = argparse.ArgumentParser(prog='gear-bag', description=__doc__.split('\n')[0])
    sub = parser.add_subparsers(dest='command', required=True)
    p = sub.add_parser('info', help='summarise a bag')
    p.add_argument('bag', type=Path)
    p.add_argument('--json', action='store_true')
    p.set_defaults(func=_info)
    p = sub.add_parser('recover', help='rebuild a complete bag from a damaged one')
    p.add_argument('bag', type=Path)
    p.add_argument('out', type=Path, nargs='?')
    p.add_argument('--json', action='store_true')
    p.set_defaults(func=_recover)
    p = sub.add_parser('echo', help='print decoded messages of one topic')
    p.add_argument('bag', type=Path)
    p.add_argument('topic')
    p.add_argument('-n', type=int, default=0, help='stop after N messages (0: all)')
    p.set_defaults(func=_echo)
    p = sub.add_parser('import-log', help='measured encoder logs -> contract bag')
    p.add_argument('--rig', type=Path, required=True, help='rig config JSON (schema v1)')
    p.add_argument('--pinion', type=Path, required=True, help='pinion channel file')
    p.add_argument('--gear', type=Path, required=True, help='gear channel file')
    p.add_argument('--format', choices=FORMATS, default='csv')
    p.add_argument('out', type=Path)
    p.add_argument('--json', action='store_true')
    p.set_defaults(func=_import_log)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run gear-bag; errors print one line and exit 2."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ContractError, OSError) as exc:
        print(f'gear-bag {args.command}: error: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
