"""Cutting a TE stream that arrives in batches into the windows ``split_windows`` gives offline.

The live diagnostics node feeds every TE batch it receives to a ``WindowAccumulator``; the
windows it returns are, sample for sample, those that ``windowing.split_windows`` returns for the
whole recorded stream. That is what makes ``gear-diagnostics analyze BAG`` reproduce the live
node's numbers exactly: one windowing rule, two ways of receiving the samples.
"""

from __future__ import annotations

import itertools

import numpy as np

from gear_diagnostics.errors import RecordError
from gear_msgs_py.messages import TeBatch


class WindowAccumulator:
    """Collect gap-free TE samples and release full windows every ``hop_samples``.

    A gap (edge_index not advancing by exactly 1) discards the partial window, as
    ``split_windows`` never lets a window span a gap. A step back in edge_index (a restarted
    upstream node) starts a new run too, and is counted in ``restarts``.

    Args:
        window_samples: samples per window (> 0).
        hop_samples: samples between window starts (default: no overlap).

    Raises:
        RecordError: non-positive window or hop.
    """

    def __init__(self, window_samples: int, hop_samples: int | None = None) -> None:
        hop = window_samples if hop_samples is None else hop_samples
        if int(window_samples) < 1 or int(hop) < 1:
            raise RecordError(f'window ({window_samples}) and hop ({hop}) samples must be >= 1')
        self.window_samples = int(window_samples)
        self.hop_samples = int(hop)
        self._index = np.empty(0, np.int64)
        self._time = np.empty(0, np.float64)
        self._te = np.empty(0, np.float64)
        self._skip = 0  # samples still to pass over before the next window starts (hop > window)
        self._last_index: int | None = None
        self.gaps = 0
        self.restarts = 0

    @property
    def pending(self) -> int:
        """Samples held towards the next window."""
        return len(self._index)

    def push(self, te: TeBatch) -> list[TeBatch]:
        """Add one batch; return the windows it completed, in order."""
        if len(te) == 0:
            return []
        index = te.edge_index
        cuts = np.flatnonzero(np.diff(index) != 1) + 1
        self.gaps += len(cuts)
        self.restarts += int(np.count_nonzero(np.diff(index) < 1))
        windows: list[TeBatch] = []
        bounds = [0, *cuts.tolist(), len(index)]
        for start, stop in itertools.pairwise(bounds):
            last = self._last_index
            if last is not None and start == 0 and index[0] != last + 1:
                self.gaps += 1
                self.restarts += int(index[0] <= last)
            if start > 0 or (last is not None and index[0] != last + 1):
                self._clear()
            self._last_index = int(index[stop - 1])
            skipped = min(self._skip, stop - start)
            self._skip -= skipped
            start += skipped
            self._index = np.concatenate((self._index, index[start:stop]))
            self._time = np.concatenate((self._time, te.time_s[start:stop]))
            self._te = np.concatenate((self._te, te.te_rad[start:stop]))
            windows.extend(self._release())
        return windows

    def _release(self) -> list[TeBatch]:
        out = []
        n, hop = self.window_samples, self.hop_samples
        first = 0
        while self.pending - first >= n:
            out.append(TeBatch(self._index[first:first + n], self._time[first:first + n],
                               self._te[first:first + n]))
            first += hop
        if first:
            self._skip = max(0, first - self.pending)
            keep = slice(min(first, self.pending), None)
            self._index, self._time, self._te = self._index[keep], self._time[keep], self._te[keep]
        return out

    def _clear(self) -> None:
        self._skip = 0
        self._index = self._index[:0]
        self._time = self._time[:0]
        self._te = self._te[:0]
