"""The fast solver's two-set form of the modal gyroscopic matrix (fast_solver.gyroscopic_split)."""

from __future__ import annotations

import numpy as np

from gear_twin_sim.dynamics.fast_solver import gyroscopic_split


def _force(rows: np.ndarray, cols: np.ndarray, block: np.ndarray, pair: bool,
           v: np.ndarray) -> np.ndarray:
    """G_q v from the split, as the kernel forms it."""
    f = np.zeros(v.size)
    f[rows] = block @ v[cols]
    if pair:
        f[cols] = -block.T @ v[rows]
    return f


def test_bipartite_skew_matrix_is_split_and_gives_the_dense_product() -> None:
    rng = np.random.default_rng(3)
    m = 9
    x = np.array([0, 3, 4, 8])
    y = np.array([1, 2, 6])  # mode 5 and 7 uncoupled
    gq = np.zeros((m, m))
    a = rng.standard_normal((x.size, y.size))
    gq[np.ix_(x, y)] = a
    gq[np.ix_(y, x)] = -a.T
    coupled = np.flatnonzero(np.any(gq != 0.0, axis=1))
    rows, cols, block, pair = gyroscopic_split(gq, coupled)
    assert pair
    assert {frozenset(rows), frozenset(cols)} == {frozenset(x), frozenset(y)}
    v = rng.standard_normal(m)
    np.testing.assert_allclose(_force(rows, cols, block, pair, v), gq @ v, rtol=1e-12,
                               atol=1e-12)


def test_odd_cycle_falls_back_to_the_dense_block() -> None:
    gq = np.zeros((3, 3))
    for i, j in ((0, 1), (1, 2), (2, 0)):  # a triangle cannot be two-coloured
        gq[i, j] = 1.0 + i
        gq[j, i] = -(1.0 + i)
    coupled = np.arange(3)
    rows, cols, block, pair = gyroscopic_split(gq, coupled)
    assert not pair
    v = np.array([0.3, -1.2, 2.0])
    np.testing.assert_allclose(_force(rows, cols, block, pair, v), gq @ v, rtol=1e-12)


def test_non_skew_matrix_falls_back_to_the_dense_block() -> None:
    gq = np.array([[0.0, 2.0], [1.0, 0.0]])
    rows, cols, block, pair = gyroscopic_split(gq, np.arange(2))
    assert not pair
    v = np.array([1.5, -0.5])
    np.testing.assert_allclose(_force(rows, cols, block, pair, v), gq @ v, rtol=1e-12)
