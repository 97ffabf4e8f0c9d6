"""twin_sim_node parameters: a valid runtime change rebuilds the twin and republishes the config;
a value the twin cannot be built with (out of range, a pit file that is not TOML, an encoder
imperfection that is null or a string) is refused with a reason, and the old scenario runs on:
the same edge streams continue without a restart and no new config is published."""

from __future__ import annotations

import itertools
import subprocess

import pytest
from graph_probe import Participant

from gear_msgs_py import codecs
from gear_twin_bringup.graph import SIM, node_command

TWIN_STATUS = 'gear_twin/twin_sim'
KEPT = 'not set, the running scenario is kept'


class TwinProbe(Participant):
    """A test participant: the twin's configs, pinion edge spans and statuses, its parameters."""

    def __init__(self, env: dict[str, str]) -> None:
        super().__init__(env, 'sim_param_probe')
        self.configs = self.collect_configs()
        self.edges = self.collect_edge_spans()  # (first_index, next_index) of pinion batches
        self.client = self.parameter_client(SIM.name)

    def _on_diagnostics(self, data: bytes) -> None:
        self.statuses += [s for s in codecs.decode_diagnostics(data) if s.name == TWIN_STATUS]

    def set(self, name: str, value) -> object:
        return self.set_parameters(SIM.name, {name: value})[0]

    def get(self, names: list[str]) -> list:
        return self.get_parameters(SIM.name, names)


@pytest.fixture(scope='module')
def twin(ros_env_module):
    """One paced twin (healthy gear) for the module; the speed change runs last."""
    proc = subprocess.Popen(node_command(SIM, None, parameters={'pit': 'none'}),
                            env=ros_env_module, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    probe = TwinProbe(ros_env_module)
    try:
        probe.wait_for(lambda: probe.client.services_are_ready() and probe.configs
                       and probe.edges, 240, 'the twin publishing')
        yield proc, probe
    finally:
        probe.close()
        proc.terminate()
        proc.wait(30)


def _bad_toml(tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp('pit') / 'broken_pit.toml'
    path.write_text('[[pits]\nwheel = "pinion"\n')
    return str(path)


REFUSED = [
    ('encoder_imperfections', '{"timer_jitter_rms_s": null}',
     'encoder_imperfections: timer_jitter_rms_s must be a number, got None'),
    ('pit', _bad_toml, 'broken_pit.toml is not valid TOML'),
    ('encoder_imperfections', '{"eccentricity_rad": "x"}',
     "encoder_imperfections: eccentricity_rad must be a number, got 'x'"),
    ('pit', '/no/such/pit.toml', "pit must be 'none', 'paper' or an existing TOML file"),
    ('encoder_imperfections', '{not json', 'encoder_imperfections is not JSON'),
]


@pytest.mark.parametrize('name, value, words', REFUSED,
                         ids=['null jitter', 'bad TOML pit', 'string eccentricity',
                              'missing pit file', 'not JSON'])
def test_a_set_the_twin_cannot_be_built_with_is_refused_and_the_old_scenario_runs_on(
        twin, tmp_path_factory, name, value, words):
    proc, probe = twin
    value = value(tmp_path_factory) if callable(value) else value
    configs, statuses = len(probe.configs), len(probe.statuses)
    before = probe.get(['pit', 'encoder_imperfections'])
    result = probe.set(name, value)
    assert not result.successful
    assert result.reason.startswith(f'{name} {KEPT}: ') and words in result.reason, result.reason
    assert probe.get(['pit', 'encoder_imperfections']) == before
    # the same streams go on: 50 more batches (0.5 s simulated), each starting where the last
    # ended, none back at 0 (a rebuild restarts the streams at index 0)
    mark = len(probe.edges)
    probe.wait_for(lambda: len(probe.edges) >= mark + 50, 120, 'edges after the refused set')
    pairs = probe.edges[mark - 1:]
    assert all(b[0] == a[1] for a, b in itertools.pairwise(pairs)), pairs[:5]
    assert len(probe.configs) == configs  # no new config, no rebuild
    # and /diagnostics says what was refused
    said = probe.wait_for(lambda: [s for s in probe.statuses[statuses:] if words in s.message
                                   and words in s.value('events')], 60, 'the refusal status')
    assert said[0].level == 1
    assert proc.poll() is None


def test_rejected_values_leave_the_node_as_it_was_and_say_why(twin):
    proc, probe = twin
    out_of_range = probe.set('load_stage', 11)
    assert not out_of_range.successful and 'range' in out_of_range.reason
    values = probe.get(['load_stage', 'pit', 'encoder_imperfections'])
    assert (values[0].integer_value, values[1].string_value, values[2].string_value) == \
        (7, 'none', '')
    assert len({c.to_json() for c in probe.configs}) == 1  # no rebuild happened so far
    assert proc.poll() is None


def test_runtime_speed_change_rebuilds_and_republishes_the_config(twin):
    _, probe = twin
    assert probe.configs[-1].operating_point.pinion_speed_hz == 30.0
    mark = len(probe.edges)
    result = probe.set('speed_hz', 20.0)
    assert result.successful
    probe.wait_for(lambda: probe.configs[-1].operating_point.pinion_speed_hz == 20.0, 60,
                   'the new config')
    probe.wait_for(lambda: any(first == 0 for first, _ in probe.edges[mark:]), 60,
                   'the new streams from index 0')
    probe.wait_for(lambda: any('scenario changed' in s.value('events')
                               for s in probe.statuses), 30, 'the rebuild event')
