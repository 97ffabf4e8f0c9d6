"""The live node's window accumulator gives exactly the offline split_windows windows."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from gear_diagnostics.live_windows import WindowAccumulator
from gear_diagnostics.windowing import split_windows
from gear_msgs_py.messages import TeBatch


def stream(lengths: list[int], jumps: list[int]) -> TeBatch:
    parts, start = [], 0
    for length, jump in zip(lengths, jumps, strict=False):
        parts.append(np.arange(start, start + length))
        start += length + jump
    index = np.concatenate(parts)
    return TeBatch(index, index / 75e3, np.sin(index * 0.01))


@given(
    lengths=st.lists(st.integers(1, 400), min_size=1, max_size=6),
    jumps=st.lists(st.integers(1, 50), min_size=6, max_size=6),
    window=st.integers(1, 300),
    hop=st.integers(1, 400),
    chunks=st.lists(st.integers(1, 500), min_size=1, max_size=20),
)
@settings(max_examples=150, deadline=None)
def test_streamed_windows_equal_offline_windows_for_any_chunking(lengths, jumps, window, hop,
                                                                  chunks):
    te = stream(lengths, [j if j > 0 else 1 for j in jumps])
    # jumps of exactly 0 would not be gaps; stream() uses jump >= 1 so every jump is a gap
    expected = split_windows(te, window, hop)
    acc = WindowAccumulator(window, hop)
    got, pos, k = [], 0, 0
    while pos < len(te):
        n = chunks[k % len(chunks)]
        k += 1
        got.extend(acc.push(TeBatch(te.edge_index[pos:pos + n], te.time_s[pos:pos + n],
                                    te.te_rad[pos:pos + n])))
        pos += n
    assert len(got) == len(expected)
    for a, b in zip(got, expected, strict=True):
        assert a == b


def test_a_restart_going_back_in_edge_index_starts_a_new_run():
    acc = WindowAccumulator(10)
    first = acc.push(TeBatch(np.arange(25), np.zeros(25), np.zeros(25)))
    again = acc.push(TeBatch(np.arange(3, 18), np.zeros(15), np.zeros(15)))
    assert [w.edge_index[0] for w in first] == [0, 10]
    assert [w.edge_index[0] for w in again] == [3]
    assert acc.restarts == 1 and acc.gaps == 1
