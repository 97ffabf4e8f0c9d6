"""twin_sim_node runs a scenario file live, with its own gear and rig files, and changes to
another file at run time; a file it cannot be built with is refused with file, key and line."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
from graph_probe import Participant

from gear_twin_bringup.graph import SIM, node_command

DATA = Path(__file__).resolve().parents[2] / 'src' / 'gear_twin_sim' / 'gear_twin_sim' / 'data'


class ConfigProbe(Participant):
    """A test participant that keeps the twin's latched configs and sets its parameters."""

    def __init__(self, env: dict[str, str]) -> None:
        super().__init__(env, 'scenario_probe')
        self.configs = self.collect_configs()
        self.client = self.parameter_client(SIM.name)

    def set(self, name: str, value) -> object:
        return self.set_parameters(SIM.name, {name: value})[0]


@pytest.fixture
def files(tmp_path: Path) -> dict[str, Path]:
    gear = tmp_path / 'my_gear.toml'
    gear.write_text((DATA / 'fzg_c.toml').read_text())
    rig = tmp_path / 'my_rig.toml'
    rig.write_text((DATA / 'fzg_rig.toml').read_text())
    first = tmp_path / 'first.toml'
    first.write_text('[operating_point]\npinion_speed_hz = 40.0\nload_stage = 5\n'
                     '[gear_pair]\nfile = "my_gear.toml"\n[rig]\nfile = "my_rig.toml"\n'
                     '[encoders.pinion]\npulses_per_rev = 1000\n')
    second = tmp_path / 'second.toml'
    second.write_text('[operating_point]\npinion_speed_hz = 20.0\n')
    bad = tmp_path / 'bad.toml'
    bad.write_text('[operating_point]\n\nload_stage = 12\n')
    return {'gear': gear, 'rig': rig, 'first': first, 'second': second, 'bad': bad}


def test_the_twin_runs_a_scenario_file_with_its_own_files_and_changes_to_another(
        ros_env, files):
    proc = subprocess.Popen(node_command(SIM, None, parameters={
        'scenario_file': str(files['first'])}), env=ros_env, stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE, text=True)
    probe = ConfigProbe(ros_env)
    try:
        config = probe.wait_for(lambda: probe.configs and probe.configs[-1], 240,
                                'the first config')
        assert config.operating_point.pinion_speed_hz == 40.0
        assert config.operating_point.pinion_torque_nm == 94.1  # stage 5, paper Table 2
        assert config.encoder('pinion').pulses_per_rev == 1000
        assert config.encoder('gear').pulses_per_rev == 2500
        resolved = config.scenario.resolved
        assert resolved['gear_pair']['file'] == str(files['gear'])
        assert resolved['rig']['file'] == str(files['rig'])
        assert resolved['faults'] == []  # the file has none; the pit parameter was not given
        probe.wait_for(probe.client.services_are_ready, 120, 'the parameter services')
        seen = len(probe.configs)
        assert probe.set('scenario_file', str(files['second'])).successful
        config = probe.wait_for(lambda: len(probe.configs) > seen and probe.configs[-1], 240,
                                'the second config')
        assert config.operating_point.pinion_speed_hz == 20.0
        assert config.encoder('pinion').pulses_per_rev == 2500
        assert config.scenario.resolved['gear_pair']['file'] == 'fzg_c'
        refused = probe.set('scenario_file', str(files['bad']))
        assert not refused.successful
        assert (f"{files['bad']}: line 3: [operating_point] load_stage must be one of 4..10, "
                'got 12') in refused.reason
    finally:
        probe.close()
        proc.terminate()
        proc.wait(30)
