"""Topic-level tests of the live graph, every node a separate process started as `ros2 run`
starts it: topics, types and QoS as in the contract, zero edge loss, TE equal to the offline
reconstruction, healthy/pitted verdicts, te_node killed and restarted, record and replay.

Every wait keys on the state the assertions need (edges recorded, TE complete, every window
diagnosed, the restarted te_node resynchronised), with generous limits, so that a loaded
machine only makes the tests slower.
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gear_diagnostics.rig import GearFacts
from gear_diagnostics.windowing import hunting_window_samples, split_windows
from gear_encoders.reconstruct import reconstruct
from gear_msgs_py import topics
from gear_msgs_py.bag import load_run, read_messages
from gear_twin_bringup.graph import (
    DIAGNOSTICS,
    PLAYER,
    RECORDER,
    SIM,
    TE,
    default_params_file,
    node_command,
)
from gear_twin_bringup.launcher import GraphRun

sys.path.insert(0, str(Path(__file__).parent))
sys.path.insert(0, str(Path(__file__).parents[1]))
from graph_probe import Participant, events_of
from synthetic_run import recorded_counts, statuses, te_node_counts, wait_for

WINDOW_PERIODS = 3  # 9 pinion revolutions = 0.3 s at 30 Hz
SIM_S = 1.5
KILL_AT_S = 0.7  # simulated time at which te_node is killed in the paced healthy run
#: The paced healthy run goes on until the restarted te_node has resynchronised and two
#: windows of its TE are diagnosed; then the twin is told to stop this much later (simulated).
STOP_MARGIN_S = 3.0
SETTLE_S = 900.0  # limit of each wait on state (it ends as soon as the state is reached)
TWIN, TE_STATUS, DIAG_STATUS = 'gear_twin/twin_sim', 'gear_twin/te_node', 'gear_twin/gear_diagnosis'
WARN = 1
WAIT_SUBSCRIBERS_S = '600.0'  # the nodes' waits for their subscribers (end once they are there)
#: A module fixture runs a whole graph inside the first test that needs it.
pytestmark = pytest.mark.timeout(3 * SETTLE_S)


def diagnoses(bag: Path) -> list:
    return [s for s in statuses(bag, DIAG_STATUS) if s.value('verdict')]


def told(status) -> str:
    """What a status tells: its message and the node's recent events."""
    return '\n'.join([status.message, *events_of(status)])


def run_graph(tmp: Path, env: dict, pit: str, during=None, sim_s: float = SIM_S,
              real_time: bool = False) -> Path:
    """Run the graph until ``settled``; ``during(graph)`` runs first. ``sim_s`` 0 runs the
    twin until ``during`` sets its ``duration_s``."""
    bag = tmp / f'live_{pit}'
    graph = GraphRun([RECORDER, DIAGNOSTICS, TE, SIM], default_params_file(), parameters={
        RECORDER.name: {'output': str(bag), 'flush_interval_s': '0.2'},
        SIM.name: {'pit': pit, 'duration_s': str(sim_s), 'real_time': str(real_time).lower(),
                   'min_subscribers': '2', 'wait_for_subscribers_s': WAIT_SUBSCRIBERS_S,
                   'start_delay_s': '1.5', 'batch_s': '0.01'},  # the 750-edge batches below
        TE.name: {'min_subscribers': '2',  # diagnostics and recorder
                  'wait_for_subscribers_s': WAIT_SUBSCRIBERS_S},
        DIAGNOSTICS.name: {'window_hunting_periods': str(WINDOW_PERIODS)},
    }, env=env, log_dir=tmp / f'logs_{pit}')
    graph.start()
    try:
        if during is not None:
            during(graph)
        wait_for(lambda: settled(bag, strict=during is None), timeout_s=SETTLE_S)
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
    two 10 ms batches); ``strict``: the recorder holds the diagnosis of every complete window
    of that TE.
    """
    twin = [s for s in twin_statuses_live(bag) if s.message.startswith('finished')]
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
    if len(run.te) != len(offline.te_rad):
        return False
    window = hunting_window_samples(GearFacts.from_config(run.config), WINDOW_PERIODS)
    return len(diagnoses(bag)) >= len(split_windows(run.te, window))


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
    """A paced healthy run whose te_node is killed and restarted mid-way.

    The twin runs until the restarted te_node has said that it resynchronised and two windows
    after the restart are diagnosed (however long a loaded machine takes to restart it); then
    the test sets the twin's ``duration_s`` a little ahead and the run settles.
    """
    restarted = {}
    probe = Participant(ros_env_module, 'restart_probe')

    def simulated_s() -> float:
        return max((float(s.value('simulated_s') or 0) for s in probe.statuses
                    if s.name == TWIN), default=0.0)

    def kill_and_restart_te(graph: GraphRun) -> None:
        probe.wait_for(lambda: simulated_s() >= KILL_AT_S, SETTLE_S, f'the twin at {KILL_AT_S} s')
        proc = graph.processes[TE.name]
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        others = {n: p.poll() for n, p in graph.processes.items() if n != TE.name}
        restarted['others_running'] = all(code is None for code in others.values())
        start = len(probe.statuses)
        graph.start_node(TE)
        probe.wait_for(lambda: probe.said_since(start, TE_STATUS, 'resynchronised', WARN),
                       SETTLE_S, 'the restarted te_node resynchronised')
        probe.wait_for(lambda: len([s for s in probe.statuses[start:] if s.name == DIAG_STATUS
                                    and s.value('verdict')]) >= 2, SETTLE_S,
                       'two diagnoses after the restart')
        duration = math.ceil((simulated_s() + STOP_MARGIN_S) * 10) / 10
        results = probe.set_parameters(SIM.name, {'duration_s': duration})
        assert [r.successful for r in results] == [True]
        restarted['duration_s'] = duration

    try:
        bag = run_graph(tmp_path_factory.mktemp('healthy'), ros_env_module, 'none',
                        kill_and_restart_te, sim_s=0.0, real_time=True)
    finally:
        probe.close()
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
    assert any('resynchronised' in told(s) for s in statuses(bag, TE_STATUS))
    run = load_run(bag)
    # the twin never stopped: its edge streams are complete
    assert len(run.edges['pinion']) == pytest.approx(restarted['duration_s'] * 30 * 2500, abs=2)


def test_replayed_bag_gives_the_live_diagnoses_and_the_same_bytes(pitted, tmp_path,
                                                                     ros_env_module):
    replay = tmp_path / 'replayed'
    expected = diagnoses(pitted)
    graph = GraphRun([RECORDER, DIAGNOSTICS, TE], default_params_file(), parameters={
        RECORDER.name: {'output': str(replay), 'flush_interval_s': '0.2'},
        TE.name: {'min_subscribers': '2', 'wait_for_subscribers_s': WAIT_SUBSCRIBERS_S},
        DIAGNOSTICS.name: {'window_hunting_periods': str(WINDOW_PERIODS)},
    }, env=ros_env_module, log_dir=tmp_path / 'logs')
    graph.start()
    try:
        player = subprocess.run(node_command(PLAYER, None, parameters={
            'bag': str(pitted), 'rate': '4.0', 'wait_for_subscribers_s': WAIT_SUBSCRIBERS_S,
            'min_subscribers': '2', 'min_latched_subscribers': '3',
            'start_delay_s': '1.5',
            'topics': '[/rig/config,/encoders/pinion/edges,/encoders/gear/edges]'}),
            env=ros_env_module, capture_output=True, text=True, timeout=SETTLE_S)
        assert player.returncode == 0, player.stderr[-2000:]
        wanted = {t: n for t, n in recorded_counts(pitted).items()
                  if t in ('/encoders/pinion/edges', '/encoders/gear/edges')}
        wait_for(lambda: all(recorded_counts(replay).get(t, 0) >= n for t, n in wanted.items())
                 and len(diagnoses(replay)) >= len(expected), SETTLE_S)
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
