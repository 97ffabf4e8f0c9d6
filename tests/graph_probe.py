"""A test-side ROS participant beside a live graph: publishes raw bytes on any contract topic,
collects /diagnostics statuses and TE, sets node parameters, and waits for what a node says.

Waits key on state with generous timeouts, never on time: a loaded machine only makes them
take longer.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

from gear_msgs_py import codecs, topics
from gear_msgs_py.messages import DiagnosticStatusData, TeBatch
from gear_msgs_py.rig_config import RigConfig
from gear_msgs_py.ros_interop import raw_publisher, raw_subscription


def events_of(status: DiagnosticStatusData) -> list[str]:
    """The texts of a status's ``events`` value (the node's most recent notable events)."""
    try:
        events = json.loads(status.value('events') or '[]')
    except ValueError:
        return []
    return [e for e in events if isinstance(e, str)] if isinstance(events, list) else []


class Participant:
    """One rclpy node in the test process, in the DDS domain of ``env``."""

    def __init__(self, env: Mapping[str, str], name: str = 'reliability_probe') -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(env['ROS_DOMAIN_ID']))
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.statuses: list[DiagnosticStatusData] = []
        self.te: dict[str, list[TeBatch]] = {}
        self._pubs: dict[str, object] = {}
        self._params: dict[str, AsyncParameterClient] = {}
        self._subs = [raw_subscription(self.node, topics.DIAGNOSTICS, self._on_diagnostics)]

    def _on_diagnostics(self, data: bytes) -> None:
        self.statuses.extend(codecs.decode_diagnostics(data))

    def collect_te(self, name: str) -> list[TeBatch]:
        """Subscribe to the TE topic ``name`` (fully qualified); return the list it fills."""
        batches = self.te.setdefault(name, [])
        self._subs.append(raw_subscription(self.node, topics.TE,
                                           lambda d: batches.append(codecs.decode_te(d)), name))
        return batches

    def publisher(self, topic: topics.Topic, name: str) -> object:
        """The publisher of ``topic`` under the fully qualified ``name`` (made once)."""
        if name not in self._pubs:
            self._pubs[name] = raw_publisher(self.node, topic, name)
        return self._pubs[name]

    def publish(self, topic: topics.Topic, name: str, data: bytes) -> None:
        """Publish raw CDR bytes (valid or not) on ``name``."""
        self.publisher(topic, name).publish(data)
        self.spin(0.0)

    def spin(self, seconds: float) -> None:
        """Process callbacks for ``seconds``."""
        end = time.monotonic() + seconds
        while True:
            self.executor.spin_once(timeout_sec=0.02)
            if time.monotonic() >= end:
                return

    def wait_for(self, check: Callable[[], object], timeout: float = 30.0, what: str = ''
                 ) -> object:
        """Spin until ``check()`` is truthy; return its value (AssertionError on timeout)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            value = check()
            if value:
                return value
            self.executor.spin_once(timeout_sec=0.05)
        last = [f'{s.name}: {s.message}' for s in self.statuses[-5:]]
        raise AssertionError(f'timed out after {timeout} s waiting for {what or check}; '
                             f'last statuses {last}')

    def wait_subscribed(self, topic: topics.Topic, name: str, count: int = 1) -> None:
        """Wait until ``name`` has ``count`` subscribers (so volatile messages are not lost)."""
        pub = self.publisher(topic, name)
        self.wait_for(lambda: pub.get_subscription_count() >= count, 60.0)

    def status_since(self, start: int, name: str, text: str, level: int | None = None
                     ) -> DiagnosticStatusData | None:
        """First status of ``name`` after position ``start`` whose message contains ``text``."""
        for status in self.statuses[start:]:
            if status.name == name and text in status.message and (
                    level is None or status.level == level):
                return status
        return None

    def said_since(self, start: int, name: str, text: str, level: int | None = None
                   ) -> DiagnosticStatusData | None:
        """First status of ``name`` after position ``start`` that tells of ``text``: in its
        message, or in an event of its ``events`` value that no status before ``start`` held
        (a node keeps its recent events in every status, so one missed message loses none)."""
        old = {e for s in self.statuses[:start] if s.name == name for e in events_of(s)}
        for status in self.statuses[start:]:
            if status.name != name or (level is not None and status.level != level):
                continue
            if text in status.message or any(text in e for e in events_of(status)
                                             if e not in old):
                return status
        return None

    def collect_configs(self) -> list[RigConfig]:
        """Subscribe to the latched rig config; return the list it fills (oldest first)."""
        configs: list[RigConfig] = []
        self._subs.append(raw_subscription(self.node, topics.CONFIG,
                                           lambda d: configs.append(codecs.decode_config(d))))
        return configs

    def collect_edge_spans(self, topic: topics.Topic = topics.PINION_EDGES
                           ) -> list[tuple[int, int]]:
        """Subscribe to an edge stream; return the list of (first_index, next_index) it fills."""
        spans: list[tuple[int, int]] = []

        def on_edges(data: bytes) -> None:
            batch = codecs.decode_edges(data)
            spans.append((batch.first_index, batch.next_index))

        self._subs.append(raw_subscription(self.node, topic, on_edges))
        return spans

    def parameter_client(self, node_name: str) -> AsyncParameterClient:
        """The parameter client of the node ``node_name`` (made once)."""
        client = self._params.get(node_name)
        if client is None:
            client = self._params[node_name] = AsyncParameterClient(self.node, node_name)
        return client

    def set_parameters(self, node_name: str, values: Mapping[str, object],
                       timeout: float = 120.0) -> list[object]:
        """Set parameters of the node ``node_name``; return the SetParametersResults."""
        client = self.parameter_client(node_name)
        self.wait_for(client.services_are_ready, timeout, f'parameter services of {node_name}')
        future = client.set_parameters([Parameter(k, value=v) for k, v in values.items()])
        self.wait_for(future.done, timeout, f'set_parameters on {node_name}')
        return list(future.result().results)

    def get_parameters(self, node_name: str, names: list[str], timeout: float = 60.0
                       ) -> list[object]:
        """The ParameterValues of ``names`` on the node ``node_name``."""
        client = self.parameter_client(node_name)
        self.wait_for(client.services_are_ready, timeout, f'parameter services of {node_name}')
        future = client.get_parameters(names)
        self.wait_for(future.done, timeout, f'get_parameters on {node_name}')
        return list(future.result().values)

    def expect(self, name: str, text: str, level: int, act: Callable[[], None],
               timeout: float = 20.0) -> DiagnosticStatusData:
        """Do ``act`` and wait for a status of ``name`` at ``level`` whose message has ``text``."""
        start = len(self.statuses)
        act()
        return self.wait_for(lambda: self.status_since(start, name, text, level), timeout)

    def close(self) -> None:
        """Destroy the node and the context."""
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)
