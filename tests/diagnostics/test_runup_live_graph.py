"""The live nodes on a run-up: a simulated 10 -> 50 Hz run-up with the paper pit played to
te_node and diagnostics_node as separate processes. te_node publishes exactly the offline TE
and never warns of the speed (the config's speed_profile is followed), and diagnostics_node,
windowing in pinion revolutions, reads fault, pinion, tooth 0 in every window while the speed
rises five-fold."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gear_encoders.reconstruct import reconstruct
from gear_msgs_py import codecs
from gear_msgs_py.bag import BagWriter, load_run, read_messages
from gear_twin_bringup.graph import DIAGNOSTICS, PLAYER, RECORDER, TE, node_command
from gear_twin_bringup.launcher import GraphRun
from gear_twin_sim import cli as sim_cli

sys.path.insert(0, str(Path(__file__).parents[1] / 'nodes'))
from synthetic_run import statuses, te_node_counts, wait_for

WAIT_SUBSCRIBERS_S = '600.0'
SETTLE_S = 900.0
pytestmark = [pytest.mark.slow, pytest.mark.timeout(2 * SETTLE_S)]


@pytest.fixture(scope='module')
def replayed(tmp_path_factory, ros_env_module):
    tmp = tmp_path_factory.mktemp('runup_live')
    simulated = tmp / 'simulated'
    assert sim_cli.main(['simulate', '--speed-profile', '0:10,1:50', '--duration', '1',
                         '--load-stage', '7', '--pit', 'paper', '--out', str(simulated),
                         '--no-progress', '--json']) == 0
    # what a rig gives: the config and the edges at their log times (no ground truth, which
    # only a recorder would take and the player would wait for two subscribers of)
    source = tmp / 'source'
    with BagWriter(source) as writer:
        for msg in read_messages(simulated):
            if msg.topic == '/rig/config':
                writer.write_config(codecs.decode_config(msg.data), msg.t_ns)
            elif msg.topic.endswith('/edges'):
                writer.write_edges(codecs.decode_edges(msg.data), msg.t_ns)
    run = load_run(source)
    offline = reconstruct(run.edge_batches['pinion'], run.edge_batches['gear'], run.config)
    recorded = tmp / 'recorded'
    graph = GraphRun([RECORDER, DIAGNOSTICS, TE], None, parameters={
        RECORDER.name: {'output': str(recorded), 'flush_interval_s': '0.2'},
        TE.name: {'min_subscribers': '2', 'wait_for_subscribers_s': WAIT_SUBSCRIBERS_S},
        DIAGNOSTICS.name: {'window_hunting_periods': '3'},  # 9 revolutions
    }, env=ros_env_module, log_dir=tmp / 'logs')
    graph.start()
    try:
        player = subprocess.run(
            node_command(PLAYER, None, parameters={
                'bag': str(source), 'wait_for_subscribers_s': WAIT_SUBSCRIBERS_S,
                'min_subscribers': '2', 'min_latched_subscribers': '3',
                'start_delay_s': '1.5'}),
            env=ros_env_module, capture_output=True, text=True, timeout=SETTLE_S)
        assert player.returncode == 0, player.stderr[-3000:]
        expected = {n: sum(len(b) for b in run.edge_batches[n]) for n in ('pinion', 'gear')}

        def settled() -> bool:
            rec = load_run(recorded)
            return (te_node_counts(recorded) == expected and rec.te is not None
                    and len(rec.te) == offline.te_rad.size
                    and len(statuses(recorded, 'gear_twin/gear_diagnosis')) >= 4)

        wait_for(settled, SETTLE_S)
    finally:
        codes = graph.stop()
    assert all(c == 0 for c in codes.values()), (codes, [
        p.read_text()[-2000:] for p in (tmp / 'logs').glob('*.log')])
    return offline, recorded


def test_te_node_publishes_the_offline_te_of_the_runup_without_speed_warnings(replayed):
    offline, recorded = replayed
    te = load_run(recorded).te
    np.testing.assert_array_equal(te.edge_index, offline.edge_index)
    np.testing.assert_allclose(te.te_rad, offline.te_rad, rtol=0, atol=1e-15)
    messages = [s.message for s in statuses(recorded, 'gear_twin/te_node')]
    assert not [m for m in messages if 'rig config says' in m or 'contradicts' in m]


def test_every_live_window_of_the_runup_reads_the_pit(replayed):
    _, recorded = replayed
    windows = [s for s in statuses(recorded, 'gear_twin/gear_diagnosis') if s.value('window')]
    assert len(windows) == 3  # 30 revolutions, windows of 9
    assert [s.message for s in windows] == ['fault: pinion tooth 0'] * 3
    low = [float(s.value('pinion_speed_min_hz')) for s in windows]
    high = [float(s.value('pinion_speed_max_hz')) for s in windows]
    assert low == sorted(low) and high[-1] > 2 * low[0]  # windows of angle in a rising speed
