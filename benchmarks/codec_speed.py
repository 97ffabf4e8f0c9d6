"""Codec throughput: encode and decode of edge and TE messages of 10^5 samples (JSON on stdout).

Usage: .venv/bin/python benchmarks/codec_speed.py [--samples N] [--repeat R]
Reports samples/s (best of R) for CDR bytes in both directions, and for decoding an rclpy
message object (what a non-raw subscriber hands over).
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable

import numpy as np

from gear_msgs_py import codecs
from gear_msgs_py.messages import EdgeBatch, TeBatch


def best_time(fn: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument('--samples', type=int, default=100_000)
    parser.add_argument('--repeat', type=int, default=20)
    args = parser.parse_args()
    n = args.samples
    rng = np.random.default_rng(0)
    edges = EdgeBatch('pinion', 0, rng.integers(0, 2**32, n, dtype=np.uint64).astype(np.uint32))
    te = TeBatch(np.arange(n), np.arange(n) / 75e3, rng.normal(size=n) * 1e-6)
    edge_bytes = codecs.encode_edges(edges)
    te_bytes = codecs.encode_te(te)

    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Float64MultiArray, UInt32MultiArray

    edge_msg = deserialize_message(edge_bytes, UInt32MultiArray)
    te_msg = deserialize_message(te_bytes, Float64MultiArray)
    result = {'samples_per_message': n}
    for name, fn in (
        ('edges_encode', lambda: codecs.encode_edges(edges)),
        ('edges_decode_bytes', lambda: codecs.decode_edges(edge_bytes)),
        ('edges_decode_rclpy_msg', lambda: codecs.decode_edges(edge_msg)),
        ('te_encode', lambda: codecs.encode_te(te)),
        ('te_decode_bytes', lambda: codecs.decode_te(te_bytes)),
        ('te_decode_rclpy_msg', lambda: codecs.decode_te(te_msg)),
    ):
        result[f'{name}_samples_per_s'] = n / best_time(fn, args.repeat)
    print(json.dumps(result, indent=2))


if __name__ == '__main__':
    main()
