"""Property checks over many positions and loads (hypothesis, derandomised)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from gear_twin_sim.gear_config import Pit, load_gear_config
from gear_twin_sim.mesh import MeshModel, kernels, quasi_static_te

CONFIG = load_gear_config()
BETA = math.radians(12.0)
HELICAL = MeshModel.from_config(replace(CONFIG, pair=replace(
    CONFIG.pair, helix_angle_rad=BETA, profile_shift=(0.0, 0.0),
    centre_distance_m=20 * 4.5e-3 / math.cos(BETA))).with_pits((
        Pit(member='pinion', tooth=2, max_depth_m=50e-6,
            vertices_roll_axial_m=((8e-3, -6e-3), (16e-3, -2e-3), (12e-3, 5e-3))),
        Pit(member='gear', tooth=5, max_depth_m=20e-6,
            vertices_roll_axial_m=((15e-3, 0.0), (20e-3, 0.0), (20e-3, 4e-3), (15e-3, 4e-3))),
    )))
ANGLES = st.floats(min_value=-20.0, max_value=20.0, allow_nan=False)


@settings(derandomize=True, max_examples=60, deadline=None)
@given(ANGLES)
def test_cells_tile_the_active_area_along_every_line(angle):
    """Split or not, the cells of a line cover exactly its part inside the active area."""
    cells = HELICAL.cells(angle)
    g = HELICAL.geometry
    tan_b = math.tan(g.base_helix_angle_rad)
    for pair in np.unique(cells.pair_index[cells.active]):
        mine = cells.active & (cells.pair_index == pair)
        centre = g.base_radius_m[0] * angle + g.pitch_point_m - pair * g.base_pitch_m
        z_low = max(-g.face_width_m / 2, (g.active_path_m[0] - centre) / tan_b)
        z_high = min(g.face_width_m / 2, (g.active_path_m[1] - centre) / tan_b)
        expected = (z_high - z_low) / math.cos(g.base_helix_angle_rad)
        assert math.isclose(cells.length_m[mine].sum(), expected, rel_tol=1e-9, abs_tol=1e-12)
        assert np.all(cells.length_m[mine] > 0.0)


@settings(derandomize=True, max_examples=30, deadline=None)
@given(ANGLES, st.floats(min_value=20.0, max_value=600.0))
def test_static_loads_balance_the_torque_and_never_pull(angle, torque):
    result = quasi_static_te(HELICAL, torque, np.array([angle]))
    g = HELICAL.geometry
    lengths = result.cells_float[0, kernels.F_LENGTH]
    total = float(np.sum(result.load_n_per_m[0] * lengths))
    normal_force = torque / (g.base_radius_m[0] * math.cos(g.base_helix_angle_rad))
    assert math.isclose(total, normal_force, rel_tol=1e-8)
    assert np.all(result.load_n_per_m[0] >= 0.0)
    assert result.te_um[0] > 0.0
