"""Topic-level tests of the live graph, every node a separate process started as `ros2 run`
starts it: topics, types and QoS as in the contract, zero edge loss, TE equal to the offline
reconstruction, healthy/pitted verdicts, te_node killed and restarted, record and replay."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from gear_encoders.reconstruct import reconstruct
from gear_msgs_py import topics
from gear_msgs_py.bag import load_run, read_messages
from gear_twin_sim.graph import (
    DIAGNOSTICS,
    PLAYER,
    RECORDER,
    SIM,
    TE,
    default_params_file,
    node_command,
)
from gear_twin_sim.launcher import GraphRun

sys.path.insert(0, str(Path(__file__).parent))
from synthetic_run import recorded_counts, statuses, te_node_counts, wait_for

WINDOW_PERIODS = 3  # 9 pinion revolutions = 0.3 s at 30 Hz
SIM_S = 1.5
HEALTHY_SIM_S = 4.0  # paced to the wall clock: te_node is killed and restarted meanwhile


def diagnoses(bag: Path) -> list:
    return [s for s in statuses(bag, 'gear_twin/gear_diagnosis') if s.value('verdict')]


def run_graph(tmp: Path, env: dict, pit: str, during=None, sim_s: float = SIM_S,
              real_time: bool = False) -> Path:
    bag = tmp / f'live_{pit}'
    graph = GraphRun([RECORDER, DIAGNOSTICS, TE, SIM], default_params_file(), parameters={
        RECORDER.name: {'output': str(bag), 'flush_interval_s': '0.2'},
        SIM.name: {'pit': pit, 'duration_s': str(sim_s), 'real_time': str(real_time).lower(),
                   'min_subscribers': '2', 'start_delay_s': '1.5'},
        TE.name: {'min_subscribers': '2'},  # diagnostics and recorder
        DIAGNOSTICS.name: {'window_hunting_periods': str(WINDOW_PERIODS)},
    }, env=env, log_dir=tmp / f'logs_{pit}')
    graph.start()
    try:
        if during is not None:
            during(graph)
        wait_for(lambda: settled(bag, strict=during is None), timeout_s=180)
    finally:
        codes = graph.stop()
    logs = {p.name: p.read_text()[-1500:] for p in (tmp / f'logs_{pit}').glob('*.log')}
    assert all(c == 0 for c in codes.values()), (codes, logs)
    return bag


def settled(bag: Path, strict: bool) -> bool:
    """The twin has finished and the rest of the graph has caught up with it.

    The recorder holds every edge the twin published, te_node took them all (``strict``; not
    after a restart) and the recorded TE is as long as the offline reconstruction of the edges
    (after a restart: the restarted te_node's TE reaches the end of the stream, within the last
    two 10 ms batches).
    """
    twin = [s for s in twin_statuses_live(bag) if s.message == 'finished']
    if not twin:
        return False
    published = {n: int(twin[-1].value(f'{n}_edges')) for n in ('pinion', 'gear')}
    run = load_run(bag)
    if {n: sum(len(b) for b in run.edge_batches[n]) for n in published} != published:
        return False
    if strict and te_node_counts(bag) != published:
        return False
    if run.te is None:
        return False
    if not strict:
        return int(run.te.edge_index[-1]) >= published['pinion'] - 2 * 750
    offline = reconstruct(run.edges['pinion'], run.edges['gear'], run.config)
    return len(run.te) == len(offline.te_rad)


def twin_statuses_live(bag: Path) -> list:
    try:
        return statuses(bag, 'gear_twin/twin_sim')
    except Exception:  # bag still being written: nothing readable yet
        return []


@pytest.fixture(scope='module')
def pitted(tmp_path_factory, ros_env_module):
    return run_graph(tmp_path_factory.mktemp('pitted'), ros_env_module, 'paper')


@pytest.fixture(scope='module')
def healthy_with_restart(tmp_path_factory, ros_env_module):
    restarted = {}

    def kill_and_restart_te(graph: GraphRun) -> None:
        # let the paced run reach 0.7 s of simulated time, then kill te_node hard, restart it
        deadline = time.monotonic() + 60
        bag = Path(graph.parameters[RECORDER.name]['output'])
        while time.monotonic() < deadline and not any(
                float(s.value('simulated_s') or 0) >= 0.7 for s in twin_statuses_live(bag)):
            time.sleep(0.1)
        proc = graph.processes[TE.name]
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        others = {n: p.poll() for n, p in graph.processes.items() if n != TE.name}
        restarted['others_running'] = all(code is None for code in others.values())
        graph.start_node(TE)

    bag = run_graph(tmp_path_factory.mktemp('healthy'), ros_env_module, 'none',
                    kill_and_restart_te, sim_s=HEALTHY_SIM_S, real_time=True)
    return bag, restarted


def test_every_contract_topic_is_recorded_with_its_type_and_qos(pitted):
    found = {}
    for msg in read_messages(pitted):
        found.setdefault(msg.topic, (msg.msgtype, msg.qos))
    for topic in topics.ALL_TOPICS:
        if topic is topics.CLOCK:
            continue
        name = topic.name if topic.name.startswith('/') else '/' + topic.name
        assert name in found, name
        msgtype, qos = found[name]
        assert msgtype == topic.msgtype
        assert qos.durability == topic.qos.durability and qos.reliability == topic.qos.reliability


def test_edges_come_in_batches_of_the_configured_simulated_time(pitted):
    run = load_run(pitted)
    sizes = np.array([len(b) for b in run.edge_batches['pinion']])
    # batch_s = 10 ms at 30 Hz and 2500 lines: 750 edges per batch (+-1 at the boundaries)
    assert np.all(np.abs(sizes[1:-1] - 750) <= 1)
    assert abs(sizes.sum() - SIM_S * 30 * 2500) <= 2


def test_no_edge_is_lost_between_the_twin_and_te_node(pitted):
    run = load_run(pitted)
    sim = statuses(pitted, 'gear_twin/twin_sim')[-1]
    te = statuses(pitted, 'gear_twin/te_node')[-1]
    for name in ('pinion', 'gear'):
        stream = run.edges[name]  # raises if the recorded stream has a gap
        assert stream.first_index == 0
        assert int(sim.value(f'{name}_edges')) == len(stream)
        assert int(te.value(f'{name}_edges')) == len(stream)


def test_live_te_equals_offline_reconstruction(pitted):
    run = load_run(pitted)
    offline = reconstruct(run.edges['pinion'], run.edges['gear'], run.config).to_batch()
    assert run.te == offline


def test_pitted_pinion_is_found_and_healthy_gear_is_not_flagged(pitted, healthy_with_restart):
    faults = diagnoses(pitted)
    assert len(faults) >= 3
    assert all(s.value('verdict') == 'fault' for s in faults)
    assert all(s.value('faulty_wheel') == 'pinion' for s in faults)
    healthy_bag, _ = healthy_with_restart
    healthy = diagnoses(healthy_bag)
    assert len(healthy) >= 2
    assert all(s.value('verdict') == 'healthy' and s.level == 0 for s in healthy)


def test_killed_te_node_restarts_resynchronises_and_says_so(healthy_with_restart):
    bag, restarted = healthy_with_restart
    assert restarted['others_running']
    messages = [s.message for s in statuses(bag, 'gear_twin/te_node')]
    assert any('resynchronised' in m for m in messages)
    run = load_run(bag)
    # the twin never stopped: its edge streams are complete
    assert len(run.edges['pinion']) == pytest.approx(HEALTHY_SIM_S * 30 * 2500, abs=2)


def test_replayed_bag_gives_the_live_diagnoses_and_the_same_bytes(pitted, tmp_path,
                                                                     ros_env_module):
    replay = tmp_path / 'replayed'
    expected = diagnoses(pitted)
    graph = GraphRun([RECORDER, DIAGNOSTICS, TE], default_params_file(), parameters={
        RECORDER.name: {'output': str(replay), 'flush_interval_s': '0.2'},
        TE.name: {'min_subscribers': '2'},
        DIAGNOSTICS.name: {'window_hunting_periods': str(WINDOW_PERIODS)},
    }, env=ros_env_module, log_dir=tmp_path / 'logs')
    graph.start()
    try:
        player = subprocess.run(node_command(PLAYER, None, parameters={
            'bag': str(pitted), 'rate': '4.0', 'wait_for_subscribers_s': '30.0',
            'min_subscribers': '2', 'min_latched_subscribers': '3',
            'start_delay_s': '1.5',
            'topics': '[/rig/config,/encoders/pinion/edges,/encoders/gear/edges]'}),
            env=ros_env_module, capture_output=True, text=True, timeout=120)
        assert player.returncode == 0, player.stderr[-2000:]
        wanted = {t: n for t, n in recorded_counts(pitted).items()
                  if t in ('/encoders/pinion/edges', '/encoders/gear/edges')}
        wait_for(lambda: all(recorded_counts(replay).get(t, 0) >= n for t, n in wanted.items())
                 and len(diagnoses(replay)) >= len(expected))
    finally:
        graph.stop()
    live = {m.topic: [] for m in read_messages(pitted)}
    for m in read_messages(pitted):
        live[m.topic].append(m.data)
    again = {}
    for m in read_messages(replay):
        again.setdefault(m.topic, []).append(m.data)
    for name in ('/rig/config', '/encoders/pinion/edges', '/encoders/gear/edges'):
        assert again[name] == live[name], name
    keys = ('verdict', 'faulty_wheel', 'faulty_tooth', 'mean_esd', 'sidebands', 'metrics',
            'first_edge_index')
    assert [[s.value(k) for k in keys] for s in diagnoses(replay)] == \
        [[s.value(k) for k in keys] for s in expected]
    assert json.loads(diagnoses(replay)[0].value('window_samples')) == WINDOW_PERIODS * 7500
