"""Suite-wide set-up: DDS isolation and the environment child processes need.

Every test run gets its own ROS_DOMAIN_ID (from the pid, so parallel runs and xdist workers do
not meet) and discovery is restricted to localhost, before anything imports rclpy.
"""

from __future__ import annotations

import itertools
import os
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
VENV_PREFIX = Path(sys.prefix)

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('AMENT_PREFIX_PATH', str(VENV_PREFIX))
os.environ['ROS_DOMAIN_ID'] = str(1 + (os.getpid() * 7) % 100)
_domains = itertools.count()


def fresh_domain_id() -> int:
    """Return a ROS_DOMAIN_ID no other test of this run uses (1..101)."""
    return 1 + (os.getpid() * 7 + 13 * next(_domains) + 1) % 101


@pytest.fixture
def ros_env(tmp_path: Path) -> dict[str, str]:
    """Environment for child processes that use DDS: own domain, localhost only."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(fresh_domain_id())
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_LOG_DIR'] = str(tmp_path / 'ros_log')
    env['PYTHONUNBUFFERED'] = '1'
    return env


@pytest.fixture(scope='module')
def ros_env_module(tmp_path_factory) -> dict[str, str]:
    """Like ``ros_env``, shared by the tests of one module (one graph per module)."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(fresh_domain_id())
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_LOG_DIR'] = str(tmp_path_factory.mktemp('ros_log'))
    env['PYTHONUNBUFFERED'] = '1'
    return env
