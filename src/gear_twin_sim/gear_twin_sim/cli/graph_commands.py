"""`gear-twin-sim graph`: the live graph as separate processes (ros2 launch stand-in)."""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from pathlib import Path

from gear_twin_sim.graph import LIVE_GRAPH, RECORDER, SIM, TE, default_params_file
from gear_twin_sim.launcher import GraphRun


def _overrides(items: list[str]) -> dict[str, dict[str, str]]:
    out: dict[str, dict[str, str]] = {}
    for item in items:
        key, sep, value = item.partition(':=')
        node, dot, param = key.partition('.')
        if not sep or not dot or not param:
            raise ValueError(f'--set expects NODE.PARAM:=VALUE, got {item!r}')
        out.setdefault(node, {})[param] = value
    return out


def _graph(args: argparse.Namespace) -> int:
    nodes = list(LIVE_GRAPH)
    overrides = _overrides(args.set)
    if args.record:
        nodes.insert(0, RECORDER)
        overrides.setdefault(RECORDER.name, {})['output'] = str(args.record)
        # te_node and the recorder both subscribe to the edges: wait for both
        overrides.setdefault(SIM.name, {}).setdefault('min_subscribers', '2')
        overrides.setdefault(TE.name, {}).setdefault('min_subscribers', '2')
    run = GraphRun(nodes, args.params or default_params_file(), args.namespace, overrides,
                   log_dir=args.log_dir)
    run.start()
    print(f'started {", ".join(n.name for n in nodes)}', file=sys.stderr)
    with contextlib.suppress(KeyboardInterrupt):
        run.wait(args.duration)
    codes = run.stop()
    result = {'nodes': codes, 'bag': str(args.record) if args.record else None}
    print(json.dumps(result) if args.json else f'stopped: {codes}')
    return 0 if all(code in (0, -2, 130) for code in codes.values()) else 1


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `graph` sub-command."""
    p = subparsers.add_parser('graph', help='run the live node graph as separate processes')
    p.add_argument('--duration', type=float, default=1e9, help='stop after this long, s')
    p.add_argument('--record', type=Path, help='also record every contract topic into BAG')
    p.add_argument('--params', type=Path, help='ros2 parameter file (default config/twin.yaml)')
    p.add_argument('--namespace', default='', help='ROS namespace for every node')
    p.add_argument('--set', action='append', default=[], metavar='NODE.PARAM:=VALUE',
                   help='override one parameter, e.g. twin_sim.pit:=none')
    p.add_argument('--log-dir', type=Path, help='write each node output to DIR/<node>.log')
    p.add_argument('--json', action='store_true')
    p.set_defaults(func=_graph)
