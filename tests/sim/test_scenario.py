"""The scenario file: one description of a run (docs/scenario.md).

Reading and writing, the errors (file, key and line), the `scenario` command, `--scenario` in
simulate/static/modes with today's flags as overrides, twin_sim_node's parameters, and the
acceptance: a run of the default scenario's file decodes equal to the run of today's flags.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from bag_compare import content_differences, read_contents

from gear_msgs_py.bag import load_run
from gear_msgs_py.rig_config import RigConfig
from gear_twin_sim.cli import main as cli_main
from gear_twin_sim.scenario import (
    ScenarioError,
    default_scenario,
    load_scenario,
    parse_scenario,
    resolve,
    scenario_from_dict,
    scenario_to_toml,
    with_overrides,
)

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / 'src' / 'gear_twin_sim' / 'gear_twin_sim' / 'data'


def _line(text: str, needle: str) -> int:
    """The 1-based line of ``text`` that holds ``needle`` (exactly one)."""
    lines = [n for n, line in enumerate(text.splitlines(), start=1) if needle in line]
    assert len(lines) == 1, (needle, lines)
    return lines[0]


def _default_text() -> str:
    return scenario_to_toml(default_scenario())


def test_the_default_scenario_is_the_papers_case_and_reads_back_equal():
    text = _default_text()
    scenario = parse_scenario(text, 'default.toml')
    assert scenario == default_scenario()
    op = scenario.operating_point
    assert (op.pinion_speed_hz, op.load_stage, op.seed) == (30.0, 7, 0)
    assert op.torque_nm() == 183.35  # paper Table 2, load stage 7
    (fault,) = scenario.faults
    assert (fault.kind, fault.wheel, fault.tooth) == ('pit', 'pinion', 0)
    assert (scenario.gear_pair_file, scenario.rig_file) == ('fzg_c', 'fzg_rig')
    assert scenario.timer.frequency_hz == 80e6 and scenario.timer.counter_bits == 32
    assert scenario.encoders.pinion.pulses_per_rev == scenario.encoders.gear.pulses_per_rev == 2500


def test_resolving_fills_in_the_rig_files_encoder_nodes_and_applies_the_pit():
    resolved = resolve(default_scenario())
    # data/fzg_rig.toml [encoders]: pinion_node = 3, gear_node = 6 (the free-end bearings)
    assert (resolved.scenario.encoders.pinion.node, resolved.scenario.encoders.gear.node) == (3, 6)
    (pit,) = resolved.gear_config.pits
    assert (pit.member, pit.tooth, pit.max_depth_m) == ('pinion', 0, 380e-6)  # Fig. 9
    again = parse_scenario(scenario_to_toml(resolved.scenario), 'resolved.toml')
    assert again == resolved.scenario


@pytest.mark.parametrize('old,new,key,reason', [
    ('load_stage = 7', 'load_stage = 3', 'load_stage = 3',
     '[operating_point] load_stage must be one of 4..10, got 3'),
    ('pinion_speed_hz = 30.0', 'pinion_speed_hz = 300.0', 'pinion_speed_hz',
     '[operating_point] pinion_speed_hz must be in 0.5..100 Hz'),
    ('seed = 0', 'seed = 0\nspeed = 30', 'speed = 30', '[operating_point] speed: unknown key'),
    ('counter_bits = 32', 'counter_bits = 4', 'counter_bits',
     '[timer] counter_bits must be an integer in 8..64, got 4'),
    ('wheel = "pinion"', 'wheel = "ring"', 'wheel =', "[[faults]] 0: key 'wheel'"),
    ('kind = "pit"', 'kind = "rust"', 'kind =', "[[faults]] 0: key 'kind': unknown fault kind"),
])
def test_an_error_names_the_file_the_key_and_its_line(tmp_path, old, new, key, reason):
    text = _default_text()
    assert old in text
    text = text.replace(old, new, 1)
    path = tmp_path / 'run.toml'
    path.write_text(text)
    with pytest.raises(ScenarioError) as caught:
        load_scenario(path)
    message = str(caught.value)
    assert message.startswith(f'{path}: line {_line(text, key)}: '), message
    assert reason in message


def test_the_second_encoder_section_is_told_apart_from_the_first(tmp_path):
    text = _default_text()
    head, tail = text.split('[encoders.gear]')
    text = head + '[encoders.gear]' + tail.replace('pulses_per_rev = 2500', 'pulses_per_rev = 0')
    path = tmp_path / 'run.toml'
    path.write_text(text)
    with pytest.raises(ScenarioError, match=rf'line {_line(text, "pulses_per_rev = 0")}: '
                                            r'\[encoders.gear\] pulses_per_rev'):
        load_scenario(path)


def test_a_fault_that_does_not_fit_the_pair_is_named_with_its_line(tmp_path):
    text = _default_text().replace('tooth = 0', 'tooth = 16')  # the pinion has teeth 0..15
    path = tmp_path / 'run.toml'
    path.write_text(text)
    with pytest.raises(ScenarioError) as caught:
        resolve(load_scenario(path))
    assert str(caught.value).startswith(f'{path}: line {_line(text, "tooth = 16")}: '
                                        '[[faults]] 0: ')
    assert 'tooth 16 does not exist on the pinion (16 teeth' in str(caught.value)


def test_stage_and_torque_together_are_refused_and_a_torque_alone_is_taken():
    with pytest.raises(ScenarioError, match='load_stage or pinion_torque_nm, not both'):
        scenario_from_dict({'operating_point': {'load_stage': 7, 'pinion_torque_nm': 100.0}})
    scenario = scenario_from_dict({'operating_point': {'pinion_torque_nm': 100.0}})
    assert scenario.operating_point.load_stage is None
    assert scenario.operating_point.torque_nm() == 100.0


def test_a_relative_file_is_taken_from_the_scenarios_folder(tmp_path):
    (tmp_path / 'gears').mkdir()
    gear = tmp_path / 'gears' / 'mine.toml'
    gear.write_text((DATA / 'fzg_c.toml').read_text())
    path = tmp_path / 'run.toml'
    path.write_text('[gear_pair]\nfile = "gears/mine.toml"\n')
    assert load_scenario(path).gear_pair_file == str(gear)
    path.write_text('[gear_pair]\nfile = "gears/nope.toml"\n')
    with pytest.raises(ScenarioError, match=r"line 2: \[gear_pair\] file: 'gears/nope.toml' is "
                                            'neither a packaged name'):
        load_scenario(path)


def test_overrides_replace_the_scenarios_values():
    scenario = with_overrides(default_scenario(), load_stage=9, pinion_speed_hz=40.0, pit='none',
                              encoder_imperfections={'eccentricity_rad': 3e-4})
    assert scenario.operating_point.torque_nm() == 302.0  # paper Table 2, stage 9
    assert scenario.operating_point.pinion_speed_hz == 40.0 and scenario.healthy
    assert scenario.encoders.gear.imperfections == {'eccentricity_rad': 3e-4}
    torque = with_overrides(scenario, pinion_torque_nm=50.0).operating_point
    assert (torque.load_stage, torque.torque_nm()) == (None, 50.0)


# ---- the command line --------------------------------------------------------------------

def test_scenario_default_prints_a_file_that_check_resolves(tmp_path, capsys):
    assert cli_main(['scenario', '--default']) == 0
    text = capsys.readouterr().out
    path = tmp_path / 's.toml'
    path.write_text(text)
    assert load_scenario(path) == default_scenario()
    assert cli_main(['scenario', '--check', str(path)]) == 0
    resolved = parse_scenario(capsys.readouterr().out)
    assert (resolved.encoders.pinion.node, resolved.encoders.gear.node) == (3, 6)


def test_scenario_check_prints_one_error_line(tmp_path, capsys):
    path = tmp_path / 's.toml'
    text = _default_text().replace('load_stage = 7', 'load_stage = 11')
    path.write_text(text)
    assert cli_main(['scenario', '--check', str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f'gear-twin-sim scenario: error: {path}: line {_line(text, "load_stage = 11")}: '
                   '[operating_point] load_stage must be one of 4..10, got 11']


def _simulate(out: Path, *args: str) -> None:
    assert cli_main(['simulate', *args, '--duration', '0.05', '--no-progress',
                     '--out', str(out)]) == 0


def test_the_default_scenario_file_simulates_as_todays_flags(tmp_path, capsys):
    """Acceptance: `scenario --default > s.toml; simulate --scenario s.toml` decodes equal to
    `simulate --load-stage 7 --speed-hz 30 --pit paper` (same messages, config, edges, truth)."""
    assert cli_main(['scenario', '--default']) == 0
    path = tmp_path / 's.toml'
    path.write_text(capsys.readouterr().out)
    _simulate(tmp_path / 'A', '--scenario', str(path))
    _simulate(tmp_path / 'B', '--load-stage', '7', '--speed-hz', '30', '--pit', 'paper')
    a, b = read_contents(tmp_path / 'A'), read_contents(tmp_path / 'B')
    assert content_differences(a, b) == []
    assert a.config == b.config
    for wheel in ('pinion', 'gear'):
        assert np.array_equal(a.edges[wheel].edge_ticks, b.edges[wheel].edge_ticks)
    assert np.array_equal(a.true_te.te_rad, b.true_te.te_rad)
    assert a.config['scenario']['pits'] and a.config['scenario']['resolved']['faults'] == [
        {'kind': 'pit', 'wheel': 'pinion', 'tooth': 0, 'preset': 'paper'}]


def test_encoder_line_counts_come_from_the_scenario(tmp_path, capsys):
    """1000 lines on the pinion at 30 Hz for 0.05 s: 1.5 revolutions, 1500 edges; the gear
    (24/16 slower) keeps 2500 lines: one revolution, 2500 edges."""
    path = tmp_path / 's.toml'
    path.write_text('[encoders.pinion]\npulses_per_rev = 1000\n[operating_point]\nseed = 1\n')
    _simulate(tmp_path / 'run', '--scenario', str(path))
    capsys.readouterr()
    run = load_run(tmp_path / 'run')
    assert run.config.encoder('pinion').pulses_per_rev == 1000
    assert run.config.encoder('gear').pulses_per_rev == 2500
    assert run.edges['pinion'].edge_ticks.size == pytest.approx(1500, abs=2)
    assert run.edges['gear'].edge_ticks.size == pytest.approx(2500, abs=2)
    resolved = run.config.scenario.resolved
    assert resolved['operating_point']['seed'] == 1 and resolved['faults'] == []
    # the bag's config gives the scenario back
    assert scenario_from_dict(resolved).encoders.pinion.pulses_per_rev == 1000


def test_flags_override_the_scenario_file(tmp_path, capsys):
    path = tmp_path / 's.toml'
    path.write_text(_default_text().replace('load_stage = 7', 'load_stage = 5'))
    assert cli_main(['static', '--scenario', str(path), '--positions', '16', '--json']) == 0
    from_file = json.loads(capsys.readouterr().out)
    assert (from_file['load_stage'], from_file['pinion_torque_Nm']) == (5, 94.1)  # Table 2
    assert from_file['pits'] == 1 and from_file['mesh_periods'] == 48  # hunting: lcm(16, 24)
    assert cli_main(['static', '--scenario', str(path), '--load-stage', '8', '--pit', 'none',
                     '--positions', '16', '--json']) == 0
    flags = json.loads(capsys.readouterr().out)
    assert (flags['load_stage'], flags['pinion_torque_Nm'], flags['pits']) == (8, 239.25, 0)


def test_config_is_the_rig_and_gear_config_the_gear_in_every_command(capsys):
    assert cli_main(['geometry', '--gear-config', 'fzg_c', '--config', 'fzg_rig', '--json']) == 0
    assert json.loads(capsys.readouterr().out)['base_pitch_mm'] == pytest.approx(
        np.pi * 4.5 * np.cos(np.radians(20.0)))  # p_b = pi m cos(alpha), ISO 21771
    for command in (['geometry'], ['static', '--load-stage', '7'], ['modes']):
        assert cli_main([*command, '--config', 'fzg_c']) == 2  # a gear file is not a rig
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(f'gear-twin-sim {command[0]}: error: ')
        assert "'fzg_c' is a packaged gear pair, not a rig" in err[0]
        assert cli_main([*command, '--gear-config', 'nope']) == 2
        err = capsys.readouterr().err.strip()
        # the names offered are those of the section's own kind (fzg_c.toml has [gear_pair])
        assert "'nope' is neither a packaged name (fzg_a, fzg_c) nor" in err
        assert cli_main([*command, '--config', 'nope']) == 2
        err = capsys.readouterr().err.strip()
        assert 'fzg_rig' in err and 'fzg_c' not in err


# ---- twin_sim_node's parameters ----------------------------------------------------------

NODE_DEFAULTS = {'scenario_file': '', 'gear_file': '', 'rig_file': '', 'load_stage': 7,
                 'pinion_torque_nm': 0.0, 'speed_hz': 30.0, 'pit': 'paper',
                 'encoder_imperfections': '', 'seed': 0}


def test_node_parameters_override_a_scenario_file_only_when_given(tmp_path):
    from gear_twin_sim.node_parameters import simulation_config

    path = tmp_path / 's.toml'
    path.write_text('[operating_point]\npinion_speed_hz = 40.0\nload_stage = 9\n')
    values = {**NODE_DEFAULTS, 'scenario_file': str(path), 'seed': 5}
    scenario = simulation_config(values, {'seed'}).scenario
    assert scenario.operating_point == type(scenario.operating_point)(40.0, 9, None, 5)
    assert scenario.healthy  # the file has no fault; the pit parameter was not given
    without_file = simulation_config(NODE_DEFAULTS, set()).scenario
    assert without_file == default_scenario()  # the parameters' defaults are the default scenario
    rig = str(DATA / 'fzg_rig.toml')
    given = simulation_config({**values, 'gear_file': 'fzg_c', 'rig_file': rig, 'pit': 'paper'},
                              {'gear_file', 'rig_file', 'pit'}).scenario
    assert given.rig_file == rig and len(given.faults) == 1


def test_a_bag_without_the_resolved_scenario_still_decodes():
    config = RigConfig.fzg_default()
    data = config.to_dict()
    assert 'resolved' not in data['scenario']  # the wire form of before
    assert RigConfig.from_json(config.to_json()).scenario.resolved == {}
