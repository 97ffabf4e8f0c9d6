"""Faults and modifications in the quasi-static TE: pit, tip relief, helical overlap."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from gear_twin_sim.gear_config import MeshOptions, Modifications, load_gear_config, load_pits
from gear_twin_sim.mesh import MeshModel, kernels, mesh_period_angles, quasi_static_te

TORQUE_KS7 = 183.35


@pytest.fixture(scope='module')
def fzg_config():
    return load_gear_config()


@pytest.fixture(scope='module')
def pit_pair(fzg_config):
    """Healthy and pitted models and their results over one pinion revolution."""
    healthy = MeshModel.from_config(fzg_config)
    pitted = MeshModel.from_config(fzg_config.with_pits(load_pits('paper', (16, 24))))
    angles = mesh_period_angles(healthy, 16 * 64, 16)
    return (healthy, pitted, quasi_static_te(healthy, TORQUE_KS7, angles),
            quasi_static_te(pitted, TORQUE_KS7, angles))


def test_a_cell_inside_the_380_um_pit_carries_no_load(pit_pair):
    _, pitted, _, _ = pit_pair
    g = pitted.geometry
    # Paper pit: triangle roll 9.8..13.6 mm, base |z| <= 3.5 mm at 9.8 mm, apex at 13.6 mm.
    # Put pinion tooth 0 at roll 11.0 mm: the chord there spans |z| < 3.5 (13.6-11)/3.8 mm.
    angle = (11.0e-3 - g.pitch_point_m) / g.base_radius_m[0]
    single = quasi_static_te(pitted, TORQUE_KS7, np.array([angle]))
    cells_f, cells_i = single.cells_float[0], single.cells_int[0]
    tooth0 = (cells_i[kernels.C_ACTIVE] == 1) & (cells_i[kernels.C_PAIR] == 0)
    z = cells_f[kernels.F_AXIAL]
    half_chord = 3.5e-3 * (13.6 - 11.0) / 3.8
    inside = tooth0 & (np.abs(z) < half_chord - 0.5e-3)
    outside = tooth0 & (np.abs(z) > half_chord + 0.5e-3)
    assert inside.sum() >= 4 and outside.sum() >= 4
    assert np.all(cells_f[kernels.F_SEPARATION][inside] > 100e-6)
    assert np.all(single.load_n_per_m[0][inside] == 0.0)
    assert np.all(single.load_n_per_m[0][outside] > 0.0)
    # the remaining contact still carries the whole torque
    total = np.sum(single.load_n_per_m[0] * cells_f[kernels.F_LENGTH])
    assert total == pytest.approx(TORQUE_KS7 / g.base_radius_m[0], rel=1e-8)


def test_pit_lowers_stiffness_only_while_its_tooth_meshes_on_the_pit(pit_pair):
    healthy_model, _, healthy, pitted = pit_pair
    g = healthy_model.geometry
    angles = healthy.pinion_angle_rad
    # Independent kinematics: pinion tooth 0 meshes as pairs n = 0 and n = 16 in this window
    # (n = 16 at angles near 2 pi); its contact line sits at s = r_b1 theta + s_I - n p_b.
    roll = np.stack([g.base_radius_m[0] * angles + g.pitch_point_m - n * g.base_pitch_m
                     for n in (0, 16)])
    touches_pit = np.any((roll >= 9.8e-3) & (roll <= 13.6e-3), axis=0)
    # where the triangle's chord is wider than one 0.58 mm cell, some cell lies inside it
    on_pit = np.any((roll > 9.8e-3) & (roll < 13.2e-3), axis=0)
    change = pitted.mesh_stiffness_n_per_m - healthy.mesh_stiffness_n_per_m
    off = ~touches_pit
    assert np.all(np.abs(change[off]) <= 1e-9 * healthy.mesh_stiffness_n_per_m[off])
    assert np.all(change[on_pit] < 0.0)
    te_change = pitted.te_um - healthy.te_um
    assert np.all(te_change[on_pit] > 0.0)
    assert np.allclose(te_change[off], 0.0, atol=1e-9)
    assert 0 < on_pit.sum() < 0.1 * on_pit.size


def test_pitted_te_repeats_once_per_pinion_revolution(fzg_config):
    model = MeshModel.from_config(fzg_config.with_pits(load_pits('paper')))
    angles = np.linspace(-0.2, 0.2, 41)
    first = quasi_static_te(model, TORQUE_KS7, angles)
    later = quasi_static_te(model, TORQUE_KS7, angles + 2 * math.pi)
    elsewhere = quasi_static_te(model, TORQUE_KS7, angles + 5 * model.mesh_period_rad)
    assert np.allclose(first.te_um, later.te_um, atol=1e-9)
    assert np.max(first.te_um) > np.max(elsewhere.te_um) + 1.0


def test_tip_relief_lowers_te_peak_to_peak_at_its_design_load(fzg_config):
    g = MeshModel.from_config(fzg_config).geometry
    # Long linear relief from each tip down to the single-contact boundary, depth about the
    # KS7 single-pair deflection difference.
    length = g.active_path_m[1] - (g.active_path_m[0] + g.base_pitch_m)
    relief = Modifications(tip_relief_m=15e-6, tip_relief_length_m=length)
    relieved = MeshModel.from_config(replace(fzg_config, modifications=(relief, relief)))
    angles = mesh_period_angles(relieved, 200)
    plain = quasi_static_te(MeshModel.from_config(fzg_config), TORQUE_KS7, angles)
    modified = quasi_static_te(relieved, TORQUE_KS7, angles)
    assert np.ptp(modified.te_um) < 0.6 * np.ptp(plain.te_um)


def wide_pair(helix_deg, cells=24):
    """Unshifted 16/24, m 4.5, b 40 mm; helix_deg with overlap ratio 1: sin(beta) = pi m / b."""
    config = load_gear_config()
    beta = math.radians(helix_deg)
    mt = 4.5e-3 / math.cos(beta)
    pair = replace(config.pair, helix_angle_rad=beta, face_width_m=40e-3, profile_shift=(0, 0),
                   centre_distance_m=20 * mt)
    return MeshModel.from_config(replace(config, pair=pair,
                                         mesh=MeshOptions(cells_per_line=cells)))


UNIT_OVERLAP_HELIX_DEG = math.degrees(math.asin(math.pi * 4.5e-3 / 40e-3))


def test_helical_gear_with_unit_overlap_has_far_smaller_te_peak_to_peak():
    spur, helical = wide_pair(0.0), wide_pair(UNIT_OVERLAP_HELIX_DEG)
    assert helical.geometry.overlap_ratio == pytest.approx(1.0, rel=1e-12)
    torque = TORQUE_KS7 * 40 / 14
    spur_te = quasi_static_te(spur, torque, mesh_period_angles(spur, 100))
    helical_te = quasi_static_te(helical, torque, mesh_period_angles(helical, 100))
    assert np.ptp(helical_te.te_um) < 0.2 * np.ptp(spur_te.te_um)


def test_helical_contact_length_is_nearly_constant_with_unit_overlap():
    helical = wide_pair(UNIT_OVERLAP_HELIX_DEG, cells=96)
    result = quasi_static_te(helical, 500.0, mesh_period_angles(helical, 64))
    # total contact length of an integer-overlap helical pair: eps_a b / cos(beta_b)
    g = helical.geometry
    expected = g.transverse_contact_ratio * g.face_width_m / math.cos(g.base_helix_angle_rad)
    assert np.allclose(result.contact_length_m, expected, rtol=0.02)


@pytest.mark.parametrize('case', ['helical', 'pit'])
def test_doubling_cells_converges_within_1_percent_for_helical_and_pit(fzg_config, case):
    if case == 'helical':
        # overlap ratio 0.49: contact lines enter and leave the active area obliquely
        coarse, fine = wide_pair(10.0, 24), wide_pair(10.0, 48)
        torque, periods = 500.0, 1
    else:
        pitted = fzg_config.with_pits(load_pits('paper'))
        coarse = MeshModel.from_config(pitted)
        fine = MeshModel.from_config(replace(pitted, mesh=MeshOptions(cells_per_line=48)))
        torque, periods = TORQUE_KS7, 3
    # the pit sits on pinion tooth 0: look at the three mesh periods around it
    angles = mesh_period_angles(coarse, 100 * periods, periods) - coarse.mesh_period_rad
    a, b = quasi_static_te(coarse, torque, angles), quasi_static_te(fine, torque, angles)
    assert np.mean(b.mesh_stiffness_n_per_m) == pytest.approx(
        np.mean(a.mesh_stiffness_n_per_m), rel=0.01)
    assert np.ptp(b.te_um) == pytest.approx(np.ptp(a.te_um), rel=0.01)
