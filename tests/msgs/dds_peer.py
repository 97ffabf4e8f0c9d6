"""Child process of the DDS test: `pub` publishes one sample of every message kind repeatedly;
`sub` receives each kind raw, decodes it and prints which kinds equal the expected samples."""

from __future__ import annotations

import json
import sys
import time

import numpy as np
import rclpy

from gear_msgs_py import codecs, topics
from gear_msgs_py.messages import DiagnosticStatusData, EdgeBatch, Spectrum, TeBatch, TrueTeBatch
from gear_msgs_py.rig_config import RigConfig
from gear_msgs_py.ros_interop import raw_publisher, raw_subscription

N = 200_000  # as large as a live TE window


def samples() -> dict[str, tuple[topics.Topic, object, bytes]]:
    """Return topic, object and CDR bytes of one deterministic sample per kind."""
    rng = np.random.default_rng(7)
    ticks = rng.integers(0, 2**32, N, dtype=np.uint64).astype(np.uint32)
    objs = {
        'config': (topics.CONFIG, RigConfig.fzg_default()),
        'pinion_edges': (topics.PINION_EDGES, EdgeBatch('pinion', 123, ticks)),
        'gear_edges': (topics.GEAR_EDGES, EdgeBatch('gear', 456, ticks[::-1].copy())),
        'te': (topics.TE, TeBatch(np.arange(N), np.linspace(0, 1, N), rng.normal(size=N))),
        'true_te': (topics.TRUE_TE, TrueTeBatch(rng.normal(size=N), rng.normal(size=N),
                                                rng.normal(size=N), rng.normal(size=N))),
        'spectrum': (topics.SPECTRUM, Spectrum.of_window(np.arange(1000.0), rng.random(1000), 9)),
        'diagnostics': (topics.DIAGNOSTICS, [DiagnosticStatusData(
            'gear_twin/diagnostics', 1, 'warn', 'fzg', (('verdict', 'fault'),))]),
    }
    out = {}
    for key, (topic, obj) in objs.items():
        if topic.kind == 'diagnostics':
            data = codecs.encode_diagnostics(obj, 42)
        else:
            data = codecs.ENCODERS[topic.kind](obj)
        out[key] = (topic, obj, data)
    return out


def publish(seconds: float) -> None:
    rclpy.init()
    node = rclpy.create_node('contract_pub')
    items = [(raw_publisher(node, topic), data) for topic, _, data in samples().values()]
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        for pub, data in items:
            pub.publish(data)
        time.sleep(0.2)
    rclpy.shutdown()


def subscribe(seconds: float) -> None:
    rclpy.init()
    node = rclpy.create_node('contract_sub')
    expected = samples()
    result: dict[str, bool] = {}

    def make(key: str):
        topic, obj, _ = expected[key]

        def callback(data: bytes) -> None:
            if key not in result:
                decoded = codecs.decode(topic.kind, data)
                result[key] = bool(decoded == obj)
        return callback

    subs = [raw_subscription(node, t, make(k)) for k, (t, _, _) in expected.items()]
    end = time.monotonic() + seconds
    while len(result) < len(expected) and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.1)
    print(json.dumps(result), flush=True)
    del subs
    rclpy.shutdown()


if __name__ == '__main__':
    {'pub': publish, 'sub': subscribe}[sys.argv[1]](float(sys.argv[2]))
