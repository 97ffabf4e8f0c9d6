"""The reference bags in bags/ are remade byte for byte by the commands in bags/README.md."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from gear_twin_sim.cli import main as sim_main

REPO = Path(__file__).resolve().parents[1]
README = (REPO / 'bags' / 'README.md').read_text()
COMMANDS = re.findall(r'`gear-twin-sim (simulate [^`]+)`', README)


def test_the_readme_documents_both_reference_bags():
    assert len(COMMANDS) == 2
    for command in COMMANDS:
        out = command.split('--out ')[1].split()[0]
        assert (REPO / out / 'metadata.yaml').exists(), out


@pytest.mark.parametrize('command', COMMANDS)
def test_the_documented_command_remakes_the_bag_byte_for_byte(command, tmp_path, capsys):
    args = command.split()
    out = args[args.index('--out') + 1]
    name = Path(out).name  # the MCAP's metadata record names its own file: keep the name
    args[args.index('--out') + 1] = str(tmp_path / name)
    assert sim_main(args) == 0
    capsys.readouterr()
    made = tmp_path / name / f'{name}.mcap'
    assert made.read_bytes() == (REPO / out / f'{name}.mcap').read_bytes()
