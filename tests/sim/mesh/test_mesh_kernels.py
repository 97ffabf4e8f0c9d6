"""Cells at a rigid-body position: kinematics, tooth indices, compliance, separations, njit use."""

from __future__ import annotations

import math
from dataclasses import replace

import numba
import numpy as np
import pytest

from gear_twin_sim.gear_config import Modifications, Pit, load_gear_config
from gear_twin_sim.mesh import MeshModel, kernels
from gear_twin_sim.mesh.foundation import pair_linear_compliance


@pytest.fixture(scope='module')
def model():
    return MeshModel.from_config()


def expected_lines(g, angle):
    """Independent kinematics: pair n at s = r_b1 theta + s_I - n p_b, kept inside the path."""
    pairs = np.arange(-60, 60)
    s = g.base_radius_m[0] * angle + g.pitch_point_m - pairs * g.base_pitch_m
    keep = (s >= g.active_path_m[0]) & (s <= g.active_path_m[1])
    return pairs[keep], s[keep]


@pytest.mark.parametrize('angle', [0.0, 0.1, 0.25, -0.3, 2.0, 17.0])
def test_active_cells_sit_on_the_kinematic_contact_lines(model, angle):
    cells = model.cells(angle)
    pairs, s = expected_lines(model.geometry, angle)
    active = cells.active
    assert sorted(set(cells.pair_index[active])) == sorted(pairs)
    for pair, line in zip(pairs, s, strict=True):
        on_line = active & (cells.pair_index == pair)
        assert np.allclose(cells.line_coord_m[on_line], line, rtol=0, atol=1e-12)
        # a spur contact line spans the whole face
        assert cells.length_m[on_line].sum() == pytest.approx(14e-3, rel=1e-12)
        assert np.all(cells.pinion_tooth[on_line] == pair % 16)
        assert np.all(cells.gear_tooth[on_line] == pair % 24)


def test_seventeen_pitches_later_pinion_tooth_1_meets_gear_tooth_17(model):
    g = model.geometry
    cells = model.cells(17 * g.base_pitch_m / g.base_radius_m[0])
    at_pitch = cells.active & np.isclose(cells.line_coord_m, g.pitch_point_m, atol=1e-9)
    assert set(cells.pinion_tooth[at_pitch]) == {1}
    assert set(cells.gear_tooth[at_pitch]) == {17}


def test_cell_compliance_is_the_series_compliance_of_both_teeth(model):
    cells = model.cells(0.123)
    c = model.config
    s = cells.line_coord_m[cells.active]
    direct = pair_linear_compliance(model.geometry, c.materials, 'weber', c.pair.bore_radius_m, s)
    assert np.allclose(cells.compliance_m2_per_N[cells.active], direct, rtol=1e-4)


def test_crowning_separation_is_parabolic_across_the_face():
    config = load_gear_config()
    crowned = replace(config, modifications=(Modifications(crowning_m=10e-6), Modifications()))
    cells = MeshModel.from_config(crowned).cells(0.05)
    z = cells.axial_coord_m[cells.active]
    assert np.allclose(cells.separation_m[cells.active], 10e-6 * (2 * z / 14e-3) ** 2,
                       rtol=1e-12, atol=1e-18)


def test_linear_tip_relief_is_half_its_depth_half_way_along_its_length():
    config = load_gear_config()
    relief = Modifications(tip_relief_m=20e-6, tip_relief_length_m=4e-3)
    model = MeshModel.from_config(replace(config, modifications=(relief, Modifications())))
    g = model.geometry
    # pinion tooth 0 at s = s_E - 2 mm, i.e. 2 mm of roll below its tip
    angle = (g.active_path_m[1] - 2e-3 - g.pitch_point_m) / g.base_radius_m[0]
    cells = model.cells(angle)
    tooth0 = cells.active & (cells.pair_index == 0)
    assert np.allclose(cells.separation_m[tooth0], 10e-6, rtol=1e-9)
    others = cells.active & (cells.pair_index != 0)
    assert np.all(cells.separation_m[others] == 0.0)


def test_pitch_deviation_shifts_only_its_tooth():
    config = load_gear_config()
    deviation = tuple(5e-6 if k == 3 else 0.0 for k in range(16))
    modifications = (Modifications(cumulative_pitch_deviation_m=deviation), Modifications())
    model = MeshModel.from_config(replace(config, modifications=modifications))
    g = model.geometry
    cells = model.cells(3 * g.base_pitch_m / g.base_radius_m[0])
    active = cells.active
    assert np.all(cells.separation_m[active & (cells.pinion_tooth == 3)] == 5e-6)
    assert np.all(cells.separation_m[active & (cells.pinion_tooth != 3)] == 0.0)


def test_pit_depth_is_the_bezier_profile_inside_a_rectangular_footprint():
    config = load_gear_config()
    pit = Pit(member='gear', tooth=0, max_depth_m=100e-6,
              vertices_roll_axial_m=((18e-3, -7e-3), (22e-3, -7e-3), (22e-3, 0.0), (18e-3, 0.0)))
    model = MeshModel.from_config(config.with_pits((pit,)))
    g = model.geometry
    for gear_roll in (19e-3, 20e-3, 21.5e-3):
        angle = (g.line_of_action_m - gear_roll - g.pitch_point_m) / g.base_radius_m[0]
        cells = model.cells(angle)
        mine = cells.active & (cells.pair_index == 0)
        t = (gear_roll - 18e-3) / 4e-3
        bezier = 3 * t * (1 - t) ** 2 + 3 * t ** 2 * (1 - t)  # controls 0, 1, 1, 0; max 0.75
        inside = mine & (cells.axial_coord_m < 0.0)
        assert np.allclose(cells.separation_m[inside], 100e-6 * bezier / 0.75, rtol=1e-9)
        assert np.all(cells.separation_m[mine & (cells.axial_coord_m > 0.0)] == 0.0)


def test_cell_load_is_zero_for_inactive_cells_and_no_penetration(model):
    cells = model.cells(0.0)
    deflection = np.full(cells.max_cells, 10e-6)
    deflection[:3] = -1e-6
    load, stiffness = model.cell_load(deflection, cells)
    assert np.all(load[:3] == 0.0) and np.all(stiffness[:3] == 0.0)
    assert np.all(load[~cells.active] == 0.0) and np.all(stiffness[~cells.active] == 0.0)
    assert np.all(load[3:][cells.active[3:]] > 0.0)


def test_cell_load_rejects_a_wrong_sized_deflection(model):
    with pytest.raises(ValueError, match='shape'):
        model.cell_load(np.zeros(3), model.cells(0.0))


def test_non_finite_angle_is_rejected(model):
    with pytest.raises(ValueError, match='finite'):
        model.cells(math.nan)


@numba.njit
def _user_step(params, angle, deflection, cells_float, cells_int, load, stiffness):
    kernels.cells_kernel(params, angle, cells_float, cells_int)
    kernels.cell_load_kernel(params, deflection, cells_float, cells_int, load, stiffness)
    total = 0.0
    for c in range(load.shape[0]):
        total += load[c] * cells_float[kernels.F_LENGTH, c]
    return total


def test_kernels_are_callable_from_a_users_njit_loop(model):
    params = model.kernel_params()
    cells_float = np.zeros((kernels.N_FLOAT_FIELDS, model.max_cells))
    cells_int = np.zeros((kernels.N_INT_FIELDS, model.max_cells), dtype=np.int64)
    load = np.zeros(model.max_cells)
    stiffness = np.zeros(model.max_cells)
    deflection = np.full(model.max_cells, 20e-6)
    total = _user_step(params, 0.2, deflection, cells_float, cells_int, load, stiffness)
    cells = model.cells(0.2)
    expected, _ = model.cell_load(deflection, cells)
    assert total == pytest.approx(float(np.sum(expected * cells.length_m)), rel=1e-12)
    assert np.array_equal(cells_int, cells.raw_int)


def test_cells_are_split_exactly_at_the_pit_edges():
    from gear_twin_sim.gear_config import load_pits

    model = MeshModel.from_config(load_gear_config().with_pits(load_pits('paper')))
    g = model.geometry
    angle = (11.0e-3 - g.pitch_point_m) / g.base_radius_m[0]
    cells = model.cells(angle)
    tooth0 = cells.active & (cells.pair_index == 0)
    assert cells.length_m[tooth0].sum() == pytest.approx(14e-3, rel=1e-12)
    # triangle edges cross the roll-11 mm line at z = +-3.5 (13.6 - 11) / 3.8 mm
    half_chord = 3.5e-3 * (13.6 - 11.0) / 3.8
    z = cells.axial_coord_m[tooth0]
    half = 0.5 * cells.length_m[tooth0]
    edges = np.concatenate([z - half, z + half])
    assert np.min(np.abs(edges - half_chord)) < 1e-12
    assert np.min(np.abs(edges + half_chord)) < 1e-12
    inside = np.abs(z) < half_chord
    assert np.all(cells.separation_m[tooth0][inside] > 0.0)
    assert np.all(cells.separation_m[tooth0][~inside] == 0.0)
