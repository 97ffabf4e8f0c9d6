"""Two processes over DDS: every message kind published by one is received equal by the other."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).parent


@pytest.mark.dds
def test_every_message_kind_crosses_dds_between_two_processes_unchanged(ros_env):
    sub = subprocess.Popen([sys.executable, str(HERE / 'dds_peer.py'), 'sub', '40'],
                           env=ros_env, stdout=subprocess.PIPE, text=True)
    pub = subprocess.Popen([sys.executable, str(HERE / 'dds_peer.py'), 'pub', '45'],
                           env=ros_env, stdout=subprocess.DEVNULL)
    try:
        out, _ = sub.communicate(timeout=60)
    finally:
        pub.kill()
        pub.wait()
    result = json.loads(out.strip().splitlines()[-1])
    assert result == {k: True for k in (
        'config', 'pinion_edges', 'gear_edges', 'te', 'true_te', 'spectrum', 'diagnostics')}
