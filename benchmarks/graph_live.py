"""Live graph benchmark: the default FZG graph paced to real time, measured from its recording.

Usage: .venv/bin/python benchmarks/graph_live.py [--seconds 20] [--pit paper] [--burn N]
Prints one JSON object: achieved real-time factor (the twin's own status), CPU use per node
(fraction of one core, from psutil), edge-to-TE and edge-to-diagnosis latency (median and p99,
from the recorder's receive times of the edge batch holding a sample and of the message that
carries its result; both stamped by one clock; the first 2 s left out), and messages lost
(edges the twin published minus edges te_node and the recorder received; must be 0).
``--burn N`` runs N CPU-bound processes (a busy Python loop each, at the default priority, each
in a session of its own unless ``--burn-session same``) beside the graph from before its start
to its end, as other work on the machine would; their CPU use is reported under ``burners``.
``steady_state`` gives each process's CPU seconds per simulated second while the edges flow
(start-up left out) and their sum over the graph: the cores it needs at real time.
``--set node.key=value`` overrides a node parameter (repeatable); ``--nice`` the nodes' nice
value (the launcher's ``NODE_NICE`` by default).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import psutil

from gear_msgs_py import codecs
from gear_msgs_py.bag import read_messages
from gear_twin_bringup.graph import DIAGNOSTICS, LIVE_GRAPH, RECORDER, SIM, TE, default_params_file
from gear_twin_bringup.launcher import NODE_NICE, GraphRun, process_nice

WARM_UP_NS = 2_000_000_000  # results of the first 2 s (node start-up, compilation) not counted


def _percentiles(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {'median_ms': None, 'p99_ms': None, 'count': 0}
    arr = np.asarray(values) * 1e3
    return {'median_ms': float(np.median(arr)), 'p99_ms': float(np.percentile(arr, 99)),
            'count': len(values)}


def measure(bag: Path) -> dict[str, object]:
    """Latencies and counts from a recorded live run."""
    edge_end: list[tuple[int, int]] = []  # (last pinion edge index + 1, receive time ns)
    te_msgs: list[tuple[int, int]] = []   # (last edge index of the TE batch, receive time ns)
    diag: list[tuple[int, int]] = []      # (last edge index of the window, receive time ns)
    last_status: dict[str, object] = {}
    recorded_edges = {'pinion': 0, 'gear': 0}
    for msg in read_messages(bag):
        if msg.topic == '/encoders/pinion/edges':
            batch = codecs.decode_edges(msg.data)
            edge_end.append((batch.next_index, msg.t_ns))
            recorded_edges['pinion'] += len(batch)
        elif msg.topic == '/encoders/gear/edges':
            recorded_edges['gear'] += len(codecs.decode_edges(msg.data))
        elif msg.topic == '/transmission_error':
            te = codecs.decode_te(msg.data)
            if len(te):
                te_msgs.append((int(te.edge_index[-1]), msg.t_ns))
        elif msg.topic == '/diagnostics':
            for s in codecs.decode_diagnostics(msg.data):
                last_status[s.name] = s
                if s.name == 'gear_twin/gear_diagnosis' and s.value('window_samples'):
                    last = int(s.value('first_edge_index')) + int(s.value('window_samples')) - 1
                    diag.append((last, msg.t_ns))
    ends = np.array([e for e, _ in edge_end])
    times = np.array([t for _, t in edge_end])

    warm = int(times[0]) + WARM_UP_NS if len(times) else 0

    def latency(items: list[tuple[int, int]]) -> list[float]:
        out = []
        for index, t_ns in items:
            if t_ns < warm:
                continue
            k = int(np.searchsorted(ends, index, side='right'))  # batch holding edge `index`
            if k < len(ends):
                out.append((t_ns - times[k]) / 1e9)
        return out

    sim = last_status.get('gear_twin/twin_sim')
    te = last_status.get('gear_twin/te_node')
    published = {n: int(sim.value(f'{n}_edges')) for n in ('pinion', 'gear')} if sim else {}
    received = {n: int(te.value(f'{n}_edges')) for n in ('pinion', 'gear')} if te else {}
    return {
        'real_time_factor': float(sim.value('real_time_factor')) if sim else None,
        'edge_to_te_latency': _percentiles(latency(te_msgs)),
        'edge_to_diagnosis_latency': _percentiles(latency(diag)),
        'edges_published': published,
        'edges_received_te_node': received,
        'edges_recorded': recorded_edges,
        'messages_lost': {n: published.get(n, 0) - received.get(n, 0) for n in published},
        'windows_diagnosed': len(diag),
    }


def start_burners(count: int, own_session: bool = True) -> list[subprocess.Popen]:
    """Start ``count`` CPU-bound processes (each a busy loop that never sleeps).

    With ``own_session`` each runs in a session of its own, as another user's or terminal's
    job does: with the kernel's autogroup scheduling (sched(7)) it is then its own scheduling
    group, which the graph's nice value does not outweigh.
    """
    return [subprocess.Popen([sys.executable, '-c', 'while True:\n    pass'],
                             start_new_session=own_session) for _ in range(count)]


def stop_burners(burners: list[subprocess.Popen]) -> None:
    """End the burner processes this script started."""
    for proc in burners:
        proc.kill()
        proc.wait()


def _autogroup() -> bool | None:
    try:
        return Path('/proc/sys/kernel/sched_autogroup_enabled').read_text().strip() == '1'
    except OSError:
        return None


def _overrides(items: list[str]) -> dict[str, dict[str, str]]:
    out: dict[str, dict[str, str]] = {}
    for item in items:
        target, _, value = item.partition('=')
        node, _, key = target.partition('.')
        if not (node and key and value):
            raise SystemExit(f'--set wants node.key=value, got {item!r}')
        out.setdefault(node, {})[key] = value
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument('--seconds', type=float, default=20.0, help='simulated seconds')
    parser.add_argument('--pit', default='paper')
    parser.add_argument('--burn', type=int, default=0,
                        help='CPU-bound processes to run beside the graph')
    parser.add_argument('--burn-session', choices=('own', 'same'), default='own',
                        help="burners in a session of their own (default: another job's "
                             "scheduling group) or in this script's")
    parser.add_argument('--nice', default=str(NODE_NICE),
                        help=f"nice value of the graph's nodes (default {NODE_NICE}; 'keep': "
                             "the launcher's own)")
    parser.add_argument('--set', action='append', default=[], metavar='NODE.KEY=VALUE',
                        help='node parameter override (repeatable)')
    args = parser.parse_args()
    if args.burn < 0:
        raise SystemExit('--burn must be >= 0')
    extra = _overrides(args.set)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', str(50 + os.getpid() % 50))
    tmp = Path(tempfile.mkdtemp(prefix='graph_live_'))
    bag = tmp / 'bag'
    parameters: dict[str, dict[str, str]] = {
        RECORDER.name: {'output': str(bag)},
        SIM.name: {'pit': args.pit, 'duration_s': str(args.seconds), 'min_subscribers': '2',
                   'exit_when_done': 'true'},
        TE.name: {'min_subscribers': '2'},  # diagnostics and recorder
        DIAGNOSTICS.name: {'window_hunting_periods': '10'},
    }
    for node, values in extra.items():
        parameters.setdefault(node, {}).update(values)
    burners = start_burners(args.burn, args.burn_session == 'own')
    try:
        nice = None if args.nice == 'keep' else int(args.nice)
        result = _run(GraphRun([RECORDER, *LIVE_GRAPH], default_params_file(),
                               parameters=parameters, log_dir=tmp / 'logs', nice=nice),
                      args.seconds, burners)
    finally:
        stop_burners(burners)
    series = result.pop('cpu_series')
    print(json.dumps({**result, **measure(bag), **steady_cpu(bag, series, args.seconds),
                      'bag': str(bag), 'overrides': extra}, indent=2))


def steady_cpu(bag: Path, series: list[tuple[int, dict[str, float]]], seconds: float
               ) -> dict[str, object]:
    """CPU seconds per simulated second of each process while the edges flow (start-up left out).

    The window runs from 2 s after the recorder received the first pinion edge batch to its last
    one (receive times on the system clock, as the CPU samples); the simulated time in it is
    the pinion edges in it over the run's mean edge rate. Summed over the graph's nodes it is
    the number of cores the graph needs to run at real time.
    """
    stamps, ends = [], []
    for msg in read_messages(bag):
        if msg.topic == '/encoders/pinion/edges':
            stamps.append(msg.t_ns)
            ends.append(codecs.decode_edges(msg.data).next_index)
    if len(stamps) < 2 or len(series) < 2:
        return {'steady_state': None}
    t = np.array([ts for ts, _ in series], dtype=float)
    t_start, t_end = stamps[0] + WARM_UP_NS, stamps[-1]
    if t_end <= t_start:
        return {'steady_state': None}
    edges = np.interp([t_start, t_end], stamps, ends)
    simulated = float(edges[1] - edges[0]) / (ends[-1] / seconds)
    per_node = {}
    for name in series[0][1]:
        cpu = np.array([values.get(name, np.nan) for _, values in series])
        ok = np.isfinite(cpu)
        used = np.interp([t_start, t_end], t[ok], cpu[ok])
        per_node[name] = float(used[1] - used[0]) / simulated
    graph = sum(v for n, v in per_node.items() if not n.startswith('burner'))
    return {'steady_state': {
        'window_wall_s': (t_end - t_start) / 1e9, 'window_simulated_s': simulated,
        'real_time_factor': simulated / ((t_end - t_start) / 1e9),
        'cpu_s_per_simulated_s': per_node, 'graph_cores_at_real_time': graph}}


def _run(graph: GraphRun, seconds: float, burners: list[subprocess.Popen]) -> dict[str, object]:
    """Run the graph until the twin ends; CPU use per node and per burner."""
    graph.start()
    procs = {name: psutil.Process(p.pid) for name, p in graph.processes.items()}
    nice = {name: process_nice(p.pid) for name, p in graph.processes.items()}
    procs.update({f'burner{i}': psutil.Process(p.pid) for i, p in enumerate(burners)})
    first = {n: p.cpu_times() for n, p in procs.items()}
    last = dict(first)
    series: list[tuple[int, dict[str, float]]] = []
    t0 = time.monotonic()
    deadline = t0 + seconds * 4 + 60
    while time.monotonic() < deadline and graph.processes[SIM.name].poll() is None:
        for name, proc in procs.items():  # the last reading before the twin ends
            with contextlib.suppress(psutil.NoSuchProcess):
                last[name] = proc.cpu_times()
        series.append((time.time_ns(), {n: c.user + c.system for n, c in last.items()}))
        time.sleep(0.25)
    wall = time.monotonic() - t0
    cpu = {n: (last[n].user + last[n].system - first[n].user - first[n].system) / wall
           for n in procs}
    graph.stop()
    return {'simulated_s': seconds, 'wall_s': wall, 'node_nice': nice,
            'cpu_fraction_of_one_core': {n: v for n, v in cpu.items() if n in graph.processes},
            'burners': {'count': len(burners), 'autogroup_enabled': _autogroup(),
                        'cpu_fraction_of_one_core': [v for n, v in cpu.items()
                                                     if n not in graph.processes]},
            'load_average_1min': os.getloadavg()[0], 'cpu_series': series}


if __name__ == '__main__':
    main()
