"""twin_sim_node parameters: a valid runtime change rebuilds the twin and republishes the config;
an out-of-range or unusable value is rejected with a reason and leaves the node as it was."""

from __future__ import annotations

import subprocess
import time

import pytest
import rclpy
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

from gear_msgs_py import codecs, topics
from gear_msgs_py.ros_interop import raw_subscription
from gear_twin_sim.graph import SIM, node_command


def _spin_until(node, future_or_check, timeout=30.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.1)
        done = future_or_check() if callable(future_or_check) else future_or_check.done()
        if done:
            return True
    return False


@pytest.fixture
def sim_node(ros_env, monkeypatch):
    proc = subprocess.Popen(node_command(SIM, None, parameters={'pit': 'none'}), env=ros_env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    monkeypatch.setenv('ROS_DOMAIN_ID', ros_env['ROS_DOMAIN_ID'])
    rclpy.init()
    node = rclpy.create_node('param_test')
    configs = []
    sub = raw_subscription(node, topics.CONFIG, lambda d: configs.append(codecs.decode_config(d)))
    client = AsyncParameterClient(node, 'twin_sim')
    try:
        assert _spin_until(node, lambda: client.services_are_ready() and configs, 180)
        yield node, client, configs
    finally:
        node.destroy_subscription(sub)
        node.destroy_node()
        rclpy.shutdown()
        proc.terminate()
        proc.wait(20)


def _set(node, client, name, value):
    future = client.set_parameters([Parameter(name, value=value)])
    assert _spin_until(node, future)
    return future.result().results[0]


def test_runtime_speed_change_rebuilds_and_republishes_the_config(sim_node):
    node, client, configs = sim_node
    assert configs[-1].operating_point.pinion_speed_hz == 30.0
    result = _set(node, client, 'speed_hz', 20.0)
    assert result.successful
    assert _spin_until(node, lambda: configs[-1].operating_point.pinion_speed_hz == 20.0)


def test_rejected_values_leave_the_node_as_it_was_and_say_why(sim_node):
    node, client, configs = sim_node
    out_of_range = _set(node, client, 'load_stage', 11)
    assert not out_of_range.successful
    bad_pit = _set(node, client, 'pit', '/no/such/pit.toml')
    assert not bad_pit.successful and 'pit' in bad_pit.reason
    bad_json = _set(node, client, 'encoder_imperfections', '{not json')
    assert not bad_json.successful and 'JSON' in bad_json.reason
    future = client.get_parameters(['load_stage', 'pit', 'encoder_imperfections'])
    assert _spin_until(node, future)
    values = [v for v in future.result().values]
    assert (values[0].integer_value, values[1].string_value, values[2].string_value) == \
        (7, 'none', '')
    time.sleep(1.0)
    rclpy.spin_once(node, timeout_sec=0.5)
    assert len({c.to_json() for c in configs}) == 1  # no rebuild happened
