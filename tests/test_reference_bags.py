"""Reproducibility of simulated runs (bags/README.md).

On one machine the same inputs give the same bytes. Across machines the documented commands
remake the reference bags in bags/ with decoded contents equal to the committed ones within
the tolerances of ``bag_compare``, and with the same diagnoses.
"""

from __future__ import annotations

import dataclasses
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from bag_compare import (
    BagContents,
    config_differences,
    content_differences,
    diagnoses,
    edge_differences,
    read_contents,
)

from gear_msgs_py.messages import EdgeBatch
from gear_twin_sim.cli import main as sim_main

REPO = Path(__file__).resolve().parents[1]
README = (REPO / 'bags' / 'README.md').read_text()
COMMANDS = re.findall(r'`gear-twin-sim (simulate [^`]+)`', README)
PITTED = REPO / 'bags' / 'fzg_c_ls7_30hz_paper_pit'
HEALTHY = REPO / 'bags' / 'fzg_c_ls7_30hz_healthy'
SHORT_RUN = ['simulate', '--load-stage', '5', '--speed-hz', '25', '--duration', '0.2',
             '--pit', 'paper', '--seed', '3', '--no-progress', '--encoder-imperfections',
             '{"timer_jitter_rms_s": 2e-8, "graduation_error_rms_rad": 1e-5}']


RUNUP = REPO / 'bags' / 'fzg_c_ls7_runup_10_50hz_healthy'


def test_the_readme_documents_the_three_reference_bags():
    assert len(COMMANDS) == 3
    for command in COMMANDS:
        out = command.split('--out ')[1].split()[0]
        assert (REPO / out / 'metadata.yaml').exists(), out


def test_the_same_run_twice_on_one_machine_gives_the_same_bytes(tmp_path, capsys):
    """Once in this process and once in a fresh one (its own hash seed, its own BLAS set-up)."""
    here, there = tmp_path / 'here' / 'run', tmp_path / 'there' / 'run'
    assert sim_main([*SHORT_RUN, '--out', str(here)]) == 0
    capsys.readouterr()
    child = subprocess.run([str(Path(sys.executable).parent / 'gear-twin-sim'), *SHORT_RUN,
                            '--out', str(there)], capture_output=True, text=True, timeout=600)
    assert child.returncode == 0, child.stderr[-2000:]
    made = (here / 'run.mcap').read_bytes()
    assert len(made) > 10_000  # a real run: config, edges (with jitter) and ground truth
    assert made == (there / 'run.mcap').read_bytes()


@pytest.mark.parametrize('command', COMMANDS)
def test_the_documented_command_remakes_the_bag_within_the_tolerances(command, tmp_path,
                                                                      capsys):
    args = command.split()
    out = REPO / args[args.index('--out') + 1]
    args[args.index('--out') + 1] = str(tmp_path / out.name)
    assert sim_main(args) == 0
    capsys.readouterr()
    made = tmp_path / out.name
    assert content_differences(read_contents(made), read_contents(out)) == []
    assert diagnoses(made, HEALTHY) == diagnoses(out, HEALTHY)


# --- the comparison itself ------------------------------------------------------------------


@pytest.fixture(scope='module')
def pitted() -> BagContents:
    return read_contents(PITTED)


def _with_ticks(contents: BagContents, wheel: str, positions: np.ndarray, shift: int
                ) -> BagContents:
    stream = contents.edges[wheel]
    ticks = stream.edge_ticks.astype(np.int64)
    ticks[positions] += shift
    moved = EdgeBatch(wheel, stream.first_index, ticks % (1 << stream.counter_bits),
                      stream.counter_bits)
    return dataclasses.replace(contents, edges={**contents.edges, wheel: moved})


def _with_config(contents: BagContents, key: str, factor: float) -> BagContents:
    model = dict(contents.config['model'])
    model[key] = model[key] * factor
    return dataclasses.replace(contents, config={**contents.config, 'model': model})


def test_a_bag_equals_itself(pitted):
    assert content_differences(pitted, read_contents(PITTED)) == []


def test_one_edge_two_ticks_off_is_a_difference(pitted):
    for shift in (2, -2):
        found = content_differences(_with_ticks(pitted, 'pinion', np.array([1000]), shift),
                                    pitted)
        assert found == ['pinion edges: 2 ticks apart (first at index 1000) > 1']


def test_edges_one_tick_off_are_equal_up_to_1e_4_of_them(pitted):
    n = len(pitted.edges['gear'])
    assert n == 150_000  # 3 s at 30 Hz / 1.5, 2500 lines: 15 edges may be one tick off
    rng = np.random.default_rng(1)
    positions = rng.choice(n, 16, replace=False)
    allowed = _with_ticks(pitted, 'gear', positions[:15], 1)
    assert content_differences(allowed, pitted) == []
    too_many = _with_ticks(pitted, 'gear', positions, -1)
    assert content_differences(too_many, pitted) == [
        'gear edges: 16 of 150000 differ (> 0.0001 of them)']


def test_one_tick_across_the_counter_wrap_is_one_tick():
    ref = EdgeBatch('pinion', 0, np.array([5, 2**32 - 1, 7], dtype=np.uint32))
    made = EdgeBatch('pinion', 0, np.array([5, 0, 7], dtype=np.uint32))
    assert edge_differences(made, ref) == ['pinion edges: 1 of 3 differ (> 0.0001 of them)']
    assert edge_differences(ref, ref) == []


def test_a_config_float_off_by_1e_6_relative_is_a_difference(pitted):
    value = pitted.config['model']['loop_pretwist_rad']
    assert isinstance(value, float) and value != 0
    assert content_differences(_with_config(pitted, 'loop_pretwist_rad', 1 + 1e-10),
                               pitted) == []
    found = content_differences(_with_config(pitted, 'loop_pretwist_rad', 1 + 1e-6), pitted)
    assert len(found) == 1 and found[0].startswith('config.model.loop_pretwist_rad: ')
    assert 'relative 1e-06 > 1e-09' in found[0]


def test_mesh_shares_of_the_modes_are_equal_within_1e_6_absolute():
    """A run-up's config carries the model's modes; a share is a fraction 0..1."""
    modes = read_contents(RUNUP).config['model']['modes']
    assert len(modes) == 36 and all(0.0 <= m['mesh_strain_energy_share'] <= 1.0 for m in modes)
    made = {'modes': [{'frequency_hz': 900.0, 'mesh_strain_energy_share': 4e-31}]}
    near = {'modes': [{'frequency_hz': 900.0, 'mesh_strain_energy_share': 5e-31}]}
    assert config_differences(made, near) == []  # 25 % relative, 1e-31 absolute: noise
    far = {'modes': [{'frequency_hz': 900.0, 'mesh_strain_energy_share': 0.15 + 2e-6}]}
    ref = {'modes': [{'frequency_hz': 900.0, 'mesh_strain_energy_share': 0.15}]}
    (found,) = config_differences(far, ref)
    assert found.startswith('config.modes[0].mesh_strain_energy_share: ')
    # the frequency keeps the relative rule
    (found,) = config_differences({'modes': [{'frequency_hz': 900.001}]},
                                  {'modes': [{'frequency_hz': 900.0}]})
    assert found.startswith('config.modes[0].frequency_hz: ')


def test_config_strings_and_integers_must_be_equal():
    assert config_differences({'a': 1, 'b': 'x'}, {'a': 1, 'b': 'x'}) == []
    assert config_differences({'a': 2}, {'a': 1}) == ['config.a: 2 != 1']
    assert config_differences({'a': 1.0}, {'a': 1}) == ['config.a: 1.0 != 1']
    assert config_differences({'b': 'y'}, {'b': 'x'}) == ["config.b: 'y' != 'x'"]
    assert config_differences({'a': [1.0]}, {'a': [1.0, 2.0]}) == ['config.a: 1 items != 2']


def test_other_messages_or_another_ground_truth_are_differences(pitted):
    fewer = dataclasses.replace(pitted, messages=pitted.messages[:-1])
    assert content_differences(fewer, pitted)[0].startswith('messages: ')
    truth = pitted.true_te
    te = truth.te_rad.copy()
    te[10] += 1e-8 * np.max(np.abs(te))
    off = dataclasses.replace(pitted, true_te=dataclasses.replace(truth, te_rad=te))
    found = content_differences(off, pitted)
    assert len(found) == 1 and found[0].startswith('true_te.te_rad: ')


def test_the_diagnoses_tell_the_pitted_bag_from_the_healthy_one():
    pitted, healthy = diagnoses(PITTED, HEALTHY), diagnoses(HEALTHY, HEALTHY)
    assert len(pitted) == len(healthy) == 10  # the whole record and nine 0.3-s windows
    assert all(d == ('fault', 'pinion', 0) for d in pitted)  # the pit is on tooth 0
    assert all(d == ('healthy', None, None) for d in healthy)
    assert pitted != healthy
