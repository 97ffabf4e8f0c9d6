"""`gear-twin-sim graph`: the live graph as separate processes (ros2 launch stand-in).

The nodes run in this process's process group, so a terminal Ctrl-C reaches all of them; each
stops on its first stop signal. The launcher stops the rest in order on its own first SIGINT,
SIGTERM or SIGHUP (repeats are ignored) and exits 0; no node outlives it, even a SIGKILL of the
launcher (``gear_twin_bringup.launcher``). A node that ends by itself stops the graph: the twin or
the recorder reaching its ``duration_s`` (exit 0) is a normal end, any other is reported on one
line,
``gear-twin-sim graph: error: te_node ended unexpectedly (exit code -9 ...)``, with exit code 1.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from gear_twin_bringup.graph import (
    RECORDER,
    SIM,
    check_overrides,
    default_params_file,
    graph_nodes,
    record_overrides,
)
from gear_twin_bringup.launcher import GraphRun, StopSignals, describe_exit
from gear_twin_bringup.twin_check import check_twin_start


def _overrides(items: list[str]) -> dict[str, dict[str, str]]:
    out: dict[str, dict[str, str]] = {}
    for item in items:
        key, sep, value = item.partition(':=')
        node, dot, param = key.partition('.')
        if not sep or not dot or not param:
            raise ValueError(f'--set expects NODE.PARAM:=VALUE, got {item!r}')
        out.setdefault(node, {})[param] = value
    return out


def _duration(text: str) -> float:
    """--duration: a finite number of seconds > 0."""
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f'--duration must be a number of seconds, got {text!r}') from None
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f'--duration must be finite and > 0 s, got {text}')
    return value


def _unexpected_end(name: str, code: int) -> str | None:
    """Why the graph stopped early (None: the twin or the recorder reached its duration_s)."""
    if name in (SIM.name, RECORDER.name) and code == 0:
        return None
    return f'{name} ended unexpectedly ({describe_exit(code)}); the other nodes were stopped'


def _graph(args: argparse.Namespace) -> int:
    duration = math.inf if args.duration is None else _duration(args.duration)
    nodes = graph_nodes(bool(args.record))
    user = _overrides(args.set)
    check_overrides(nodes, user)
    overrides: dict[str, dict[str, object]] = record_overrides(str(args.record)) \
        if args.record else {}
    for node, params in user.items():  # the command line wins
        overrides.setdefault(node, {}).update(params)
    params_file = args.params or default_params_file()
    check_twin_start(params_file, overrides.get(SIM.name, {}))
    run = GraphRun(nodes, params_file, args.namespace, overrides,
                   log_dir=args.log_dir)
    with StopSignals() as stop:
        try:
            run.start()
            print(f'started {", ".join(n.name for n in nodes)}', file=sys.stderr)
            ended = run.wait(duration, stop)
        finally:
            codes = run.stop()
    result = {'nodes': codes, 'bag': str(args.record) if args.record else None}
    print(json.dumps(result) if args.json else f'stopped: {codes}')
    problem = _unexpected_end(ended, codes[ended]) if ended is not None else None
    if problem is None:
        failed = {name: code for name, code in codes.items() if code != 0}
        if failed:
            problem = 'nodes did not stop cleanly: ' + ', '.join(
                f'{name} {describe_exit(code)}' for name, code in failed.items())
    if problem is not None:
        print(f'gear-twin-sim graph: error: {problem}', file=sys.stderr)
        return 1
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `graph` sub-command."""
    p = subparsers.add_parser('graph', help='run the live node graph as separate processes')
    p.add_argument('--duration', help='stop after this long, s (> 0; default: until Ctrl-C)')
    p.add_argument('--record', type=Path, help='also record every contract topic into BAG')
    p.add_argument('--params', type=Path, help='ros2 parameter file (default config/twin.yaml)')
    p.add_argument('--namespace', default='', help='ROS namespace for every node')
    p.add_argument('--set', action='append', default=[], metavar='NODE.PARAM:=VALUE',
                   help='override one parameter, e.g. twin_sim.pit:=none')
    p.add_argument('--log-dir', type=Path, help='write each node output to DIR/<node>.log')
    p.add_argument('--json', action='store_true')
    p.set_defaults(func=_graph)
