"""The fast pit evaluation of the mesh kernel gives the same dynamics as a plain reference.

`mesh.kernels.cells_kernel` skips the per-cell pit work for lines outside a pit's tooth and
bounding box. Here the separation of every cell of a pitted run is recomputed by a slow,
straightforward evaluation of Sec. 2.3 (point in polygon, profile chord, Bezier depth) written
in this test, and the run repeated with those separations: the TE must not change.
"""

from __future__ import annotations

from math import comb

import numpy as np
import pytest

from gear_twin_sim.dynamics import mesh_coupling, system
from gear_twin_sim.gear_config import Pit, load_pits
from gear_twin_sim.simulation import Simulation, SimulationConfig

PINION_TEETH = 16


def _bezier(t: np.ndarray, control: tuple[float, ...]) -> np.ndarray:
    n = len(control) - 1
    return sum(comb(n, i) * t ** i * (1 - t) ** (n - i) * c for i, c in enumerate(control))


def _reference_depth(pit: Pit, roll: np.ndarray, axial: np.ndarray) -> np.ndarray:
    """Depth of ``pit`` at points (roll, axial): in the polygon, Bezier across the chord."""
    vertices = pit.vertices_roll_axial_m
    below_count = np.zeros(roll.shape, dtype=int)
    low = np.full(roll.shape, -np.inf)
    high = np.full(roll.shape, np.inf)
    for (r0, z0), (r1, z1) in zip(vertices, vertices[1:] + vertices[:1], strict=True):
        crosses = (np.minimum(z0, z1) <= axial) & (axial < np.maximum(z0, z1))
        with np.errstate(divide='ignore', invalid='ignore'):
            r_cross = r0 + (axial - z0) * (r1 - r0) / (z1 - z0)
        is_below = crosses & (r_cross <= roll)
        below_count += is_below
        low = np.where(is_below, np.maximum(low, r_cross), low)
        high = np.where(crosses & (r_cross > roll), np.minimum(high, r_cross), high)
    inside = (below_count % 2 == 1) & np.isfinite(high)
    peak = np.max(_bezier(np.linspace(0.0, 1.0, 2001), pit.bezier_control))
    t = np.where(inside, (roll - low) / np.where(inside, high - low, 1.0), 0.0)
    return np.where(inside, pit.max_depth_m / peak * _bezier(t, pit.bezier_control), 0.0)


def _with_reference_separations(history: mesh_coupling.CellHistory,
                                pits: tuple[Pit, ...]) -> mesh_coupling.CellHistory:
    used = np.arange(history.line.shape[1]) < history.n_cells[:, None]
    tooth = history.pair % PINION_TEETH
    depth = np.zeros(history.line.shape)
    for pit in pits:
        on_tooth = used & (tooth == pit.tooth)
        depth[on_tooth] += _reference_depth(pit, history.line[on_tooth],
                                            history.axial[on_tooth])
    history.separation[used] = depth[used]
    return history


def test_pitted_run_te_equals_the_run_with_reference_pit_separations(
        monkeypatch: pytest.MonkeyPatch) -> None:
    duration_s = 0.2
    config = SimulationConfig(load_stage=7, pinion_speed_hz=30.0, pit='paper', encoders=False)
    fast = Simulation(config).advance(duration_s).steps.te_rad
    healthy = Simulation(SimulationConfig(load_stage=7, pinion_speed_hz=30.0,
                                          encoders=False)).advance(duration_s).steps.te_rad
    pits = load_pits('paper', (16, 24))
    assert pits and all(p.member == 'pinion' for p in pits)
    original = mesh_coupling.cell_history

    def reference(mesh, angles_rad, out=None):  # the healthy FZG C has no modifications
        return _with_reference_separations(original(mesh, angles_rad, out), pits)

    monkeypatch.setattr(mesh_coupling, 'cell_history', reference)  # contact-line events
    monkeypatch.setattr(system, 'cell_history', reference)         # every step's cells
    slow = Simulation(config).advance(duration_s).steps.te_rad
    assert fast.size == slow.size == round(duration_s / Simulation(config).dt_s) + 1
    np.testing.assert_allclose(fast, slow, rtol=1e-12, atol=0.0)
    # the pit is really in the run: its tooth meshes six times in 0.2 s and raises the TE
    assert np.ptp(fast) > 1.3 * np.ptp(healthy)
