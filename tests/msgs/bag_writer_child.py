"""Child process for the kill test: writes edge batches forever, reporting each flush."""

from __future__ import annotations

import sys

import numpy as np

from gear_msgs_py.bag import BagWriter
from gear_msgs_py.messages import EdgeBatch
from gear_msgs_py.rig_config import RigConfig


def batch(i: int) -> EdgeBatch:
    """Return the i-th deterministic batch (the test rebuilds it to compare)."""
    ticks = (np.arange(750, dtype=np.uint64) * 1067 + i).astype(np.uint32)
    return EdgeBatch('pinion', 750 * i, ticks)


def main() -> None:
    writer = BagWriter(sys.argv[1], flush_interval_s=3600.0)
    writer.write_config(RigConfig.fzg_default(), 0)
    i = 0
    while True:
        writer.write_edges(batch(i), 10_000_000 * (i + 1))
        i += 1
        if i % 20 == 0:
            writer.flush()
            print(f'flushed {i}', flush=True)


if __name__ == '__main__':
    main()
