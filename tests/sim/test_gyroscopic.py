"""Gyroscopic matrices: spinning disk and Timoshenko shaft against closed forms, the rig's G1."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import eig

from gear_twin_sim.dynamics.assembly import Assembly
from gear_twin_sim.dynamics.elements import (
    DOFS_PER_NODE,
    PHI,
    PSI,
    THETA,
    Bearing,
    Material,
    RigidDisk,
    TimoshenkoBeam,
    U,
    V,
    W,
)
from gear_twin_sim.dynamics.modal import spinning_modes, whirl_index
from gear_twin_sim.dynamics.system import DynamicSystem
from gear_twin_sim.mesh.model import MeshModel
from gear_twin_sim.scenario import Scenario, resolve

STEEL = Material(2.1e11, 0.3, 7850.0)


def _eigen(m: np.ndarray, k: np.ndarray, g: np.ndarray, omega: float):
    """Eigenvalues and shapes of M x'' + Omega G x' + K x = 0 with Im lambda > 0, ascending."""
    n = m.shape[0]
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -np.linalg.solve(m, k)
    a[n:, n:] = -np.linalg.solve(m, omega * g)
    lam, vec = eig(a)
    keep = lam.imag > 1e-6
    order = np.argsort(lam.imag[keep])
    return lam[keep][order], vec[:n, keep][:, order]


def test_disk_on_tilt_spring_whirls_as_eulers_equations() -> None:
    # I_d w^2 -+ I_p Omega w - k_t = 0: forward root above, backward below sqrt(k_t / I_d)
    ip, idia, kt = 0.02, 0.012, 3.0e4
    disk = RigidDisk('disk', 1, 5.0, ip, idia)
    bearing = Bearing('b', 1, 1e12, 1e12, kt)
    asm = Assembly([disk, bearing], n_nodes=1)
    keep = [PHI, PSI]
    m, k, g = (a[np.ix_(keep, keep)] for a in (asm.mass, asm.stiffness, asm.gyroscopic))
    omega = 2 * math.pi * 400.0
    lam, shapes = _eigen(m, k, g, omega)
    forward = (ip * omega + math.sqrt((ip * omega) ** 2 + 4 * idia * kt)) / (2 * idia)
    backward = (-ip * omega + math.sqrt((ip * omega) ** 2 + 4 * idia * kt)) / (2 * idia)
    assert lam.imag == pytest.approx([backward, forward], rel=1e-9)
    assert np.abs(lam.real).max() < 1e-9 * forward  # conservative: no growth, no decay
    full = np.zeros((DOFS_PER_NODE, 2), complex)
    full[keep] = shapes
    index = whirl_index(full, np.diag([1.0, 1, 1, idia, idia, ip]), {1: 1.0})
    assert index == pytest.approx([-1.0, 1.0], abs=1e-6)


def _spinning_timoshenko_hz(length: float, d: float, mat: Material, spin: float) -> tuple:
    """First (backward, forward) whirl of a simply supported spinning Timoshenko shaft.

    With r = v + i w, beta = psi + i theta_y (theta_y = -phi, the slope rotation of w),
    r = R sin(kz) e^{i w t}, beta = B cos(kz) e^{i w t}, k = pi / L:
    (kGA k^2 - rho A w^2)(E I k^2 + kGA - rho I w^2 + rho I_p Omega w) = (kGA k)^2;
    w > 0 is a forward, w < 0 a backward whirl (Friswell et al. 2010, spinning beams).
    """
    area = math.pi * d**2 / 4
    inertia = math.pi * d**4 / 64
    nu = mat.poisson
    kappa = 6 * (1 + nu) / (7 + 6 * nu)
    kga = kappa * mat.shear_pa * area
    rho, e = mat.density_kg_m3, mat.young_pa
    k = math.pi / length
    a = np.poly1d([-rho * area, 0.0, kga * k * k])
    b = np.poly1d([-rho * inertia, rho * 2 * inertia * spin, e * inertia * k * k + kga])
    roots = (a * b - (kga * k) ** 2).roots
    roots = roots[np.abs(roots.imag) < 1e-6 * np.abs(roots)].real
    forward = roots[roots > 0].min()
    backward = -roots[roots < 0].max()
    return backward / (2 * math.pi), forward / (2 * math.pi)


def test_simply_supported_spinning_shaft_splits_as_closed_form() -> None:
    length, d, n_el = 0.4, 0.06, 24  # stubby: shear, rotary inertia and gyroscopics matter
    le = length / n_el
    beams = [TimoshenkoBeam(f'b{i}', i + 1, i + 2, le, d, 0.0, STEEL) for i in range(n_el)]
    asm = Assembly(beams, n_nodes=n_el + 1)
    drop = {node * DOFS_PER_NODE + dof for node in range(n_el + 1) for dof in (U, THETA)}
    drop |= {node * DOFS_PER_NODE + dof for node in (0, n_el) for dof in (V, W)}
    keep = np.array(sorted(set(range(asm.n_dofs)) - drop))
    m, k, g = (a[np.ix_(keep, keep)] for a in (asm.mass, asm.stiffness, asm.gyroscopic))
    assert np.abs(g + g.T).max() == 0.0
    rest = _spinning_timoshenko_hz(length, d, STEEL, 0.0)[0]
    spin = 2 * math.pi * 5 * rest  # far above the first critical speed: a large split
    backward, forward = _spinning_timoshenko_hz(length, d, STEEL, spin)
    lam, _ = _eigen(m, k, g, spin)
    f = lam.imag / (2 * math.pi)
    assert f[0] == pytest.approx(backward, rel=2e-3)
    assert f[1] == pytest.approx(forward, rel=2e-3)
    assert (f[1] - f[0]) == pytest.approx(forward - backward, rel=1e-2)
    assert (forward - backward) / rest > 0.1  # the case does test the coupling


def test_gyroscopic_force_does_no_work() -> None:
    beam = TimoshenkoBeam('b', 1, 2, 0.1, 0.03, 0.01, STEEL)
    g = beam.gyroscopic()
    rng = np.random.default_rng(3)
    xdot = rng.normal(size=(12, 20))
    power = np.einsum('ip,ij,jp->p', xdot, g, xdot)
    assert np.abs(power).max() < 1e-12 * np.abs(g).max()
    assert np.allclose(g, -g.T, rtol=0, atol=0)


def test_beam_gyroscopic_matrix_is_the_cylindrical_nelson_ross_matrix() -> None:
    # ROSS ShaftElement.G() for a cylindrical element (conicity terms zero), DOF order
    # [x, y, z, alpha, beta, theta] per node = {v, w, u, phi, psi, theta}:
    # 2 rho I / (210 L (1 + Phi)^2) times g1 = 252, g2 = g3 = (21 - 105 Phi) L,
    # g4 = g6 = (28 + 35 Phi + 70 Phi^2) L^2, g5 = (7 + 35 Phi - 35 Phi^2) L^2
    beam = TimoshenkoBeam('b', 1, 2, 0.08, 0.04, 0.01, STEEL)
    p, L = beam.shear_parameter, beam.length_m
    g1, g2 = 252.0, (21 - 105 * p) * L
    g4, g5 = (28 + 35 * p + 70 * p**2) * L**2, (7 + 35 * p - 35 * p**2) * L**2
    g3, g6 = g2, g4
    ross = np.array([
        [0, g1, 0, -g2, 0, 0, 0, -g1, 0, -g3, 0, 0],
        [-g1, 0, 0, 0, -g2, 0, g1, 0, 0, 0, -g3, 0],
        [0] * 12,
        [g2, 0, 0, 0, g4, 0, -g2, 0, 0, 0, -g5, 0],
        [0, g2, 0, -g4, 0, 0, 0, -g2, 0, g5, 0, 0],
        [0] * 12,
        [0, -g1, 0, g2, 0, 0, 0, g1, 0, g3, 0, 0],
        [g1, 0, 0, 0, g2, 0, -g1, 0, 0, 0, g3, 0],
        [0] * 12,
        [g3, 0, 0, 0, -g5, 0, -g3, 0, 0, 0, g6, 0],
        [0, g3, 0, g5, 0, 0, 0, -g3, 0, -g6, 0, 0],
        [0] * 12,
    ]) * STEEL.density_kg_m3 * beam.second_moment_m4 * 2 / (210 * L * (1 + p) ** 2)
    g = beam.gyroscopic()
    assert np.abs(g - ross).max() < 1e-12 * np.abs(ross).max()


@pytest.fixture(scope='module')
def rig_system() -> DynamicSystem:
    resolved = resolve(Scenario())
    return DynamicSystem(resolved.rig, MeshModel.from_config(resolved.gear_config),
                         resolved.scenario.operating_point.torque_nm())


def test_gear_shaft_spins_backwards_at_the_ratio(rig_system: DynamicSystem) -> None:
    sysm = rig_system
    g = sysm.gyroscopic
    gear = next(d for d in sysm.rig.disks if d.node == sysm.rig.gear_node)
    pinion = next(d for d in sysm.rig.disks if d.node == sysm.rig.pinion_node)
    pin_base = DOFS_PER_NODE * (sysm.rig.pinion_node - 1)
    gear_base = DOFS_PER_NODE * (sysm.rig.gear_node - 1)
    beams = [b for b in sysm.rig.beams if sysm.rig.gear_node in (b.node_i, b.node_j)]
    beam_part = sum(b.gyroscopic()[PHI if b.node_i == sysm.rig.gear_node else 6 + PHI,
                                   PSI if b.node_i == sysm.rig.gear_node else 6 + PSI]
                    for b in beams)
    assert sysm.ratio == pytest.approx(1.5)
    assert g[gear_base + PHI, gear_base + PSI] == pytest.approx(
        -(gear.polar_inertia_kg_m2 + beam_part) / sysm.ratio, rel=1e-12)
    assert g[pin_base + PHI, pin_base + PSI] > pinion.polar_inertia_kg_m2
    assert np.allclose(g, -g.T, rtol=0, atol=0)


def test_rig_modes_at_rest_equal_the_undamped_modes(rig_system: DynamicSystem) -> None:
    from gear_twin_sim.dynamics.modal import modal_analysis

    rest = modal_analysis(rig_system)
    spinning = spinning_modes(rig_system, 0.0)
    assert spinning.frequency_hz == pytest.approx(rest.frequency_hz, rel=1e-6)
    assert spinning.damping_ratio == pytest.approx(rig_system.rig.modal_damping, abs=1e-6)
    assert spinning.mesh_share == pytest.approx(rest.mesh_share, abs=1e-6)


def test_pinion_shaft_first_bending_pair_splits_forward_up(rig_system: DynamicSystem) -> None:
    # the pinion shaft's first bending pair (at rest 1.55 / 1.57 kHz, both > 0.99 pinion
    # shaft) splits into a backward whirl below and a forward whirl above at 3000 rpm; the
    # undamped gyroscopic problem is conservative (purely imaginary eigenvalues)
    rest = spinning_modes(rig_system, 0.0, damping=0.0)
    fast = spinning_modes(rig_system, 50.0, damping=0.0)
    assert np.abs(fast.damping_ratio).max() < 1e-8
    pair = np.flatnonzero((rest.frequency_hz > 1400) & (rest.frequency_hz < 1700))
    assert pair.size == 2
    low, high = fast.frequency_hz[pair]
    assert fast.whirl()[pair[0]] == 'backward' and fast.whirl()[pair[1]] == 'forward'
    assert low < rest.frequency_hz[pair[0]] and high > rest.frequency_hz[pair[1]]


def test_isolated_pinion_shaft_splits_about_two_percent_at_3000_rpm() -> None:
    # ROSS (ShaftElement/DiskElement gyroscopic matrices) splits this shaft's first bending
    # pair by about +-2 % at 3000 rpm with the same inputs; the split is linear in speed
    rig = resolve(Scenario()).rig
    nodes = set(rig.pinion_shaft_nodes)
    parts = [e for e in (*rig.beams, *rig.disks, *rig.bearings)
             if {getattr(e, 'node_i', getattr(e, 'node', 0)),
                 getattr(e, 'node_j', getattr(e, 'node', 0))} <= nodes]
    asm = Assembly(parts, n_nodes=max(nodes))
    keep = [i for i in range(asm.n_dofs) if i % DOFS_PER_NODE != THETA]  # free torsion out
    m, k, g = (a[np.ix_(keep, keep)] for a in (asm.mass, asm.stiffness, asm.gyroscopic))
    rest = _eigen(m, k, g, 0.0)[0].imag
    bending = np.flatnonzero(rest > 2 * math.pi * 1000)[:2]  # the first bending pair
    assert rest[bending[1]] == pytest.approx(rest[bending[0]], rel=1e-9)  # isotropic
    f50 = _eigen(m, k, g, 2 * math.pi * 50.0)[0].imag[bending]
    f25 = _eigen(m, k, g, 2 * math.pi * 25.0)[0].imag[bending]
    change = f50 / rest[bending] - 1.0
    assert -0.03 < change[0] < -0.01 and 0.01 < change[1] < 0.03
    assert (f50[1] - f50[0]) / (f25[1] - f25[0]) == pytest.approx(2.0, rel=0.02)


def test_modes_command_at_rest_is_unchanged_and_campbell_tracks_whirl(capsys) -> None:
    import json

    from gear_twin_sim.cli import main

    assert main(['modes', '--json']) == 0
    rest = json.loads(capsys.readouterr().out)
    assert set(rest) == {'load_stage', 'pinion_torque_nm', 'modes'}
    assert main(['modes', '--campbell', '0:50:3', '--json']) == 0
    table = json.loads(capsys.readouterr().out)['campbell']
    assert [row['pinion_speed_hz'] for row in table] == pytest.approx([0.0, 25.0, 50.0])
    f0 = [m['frequency_hz'] for m in table[0]['modes']]
    assert f0 == pytest.approx([m['frequency_hz'] for m in rest['modes']], rel=1e-6)
    for i, mode in enumerate(table[2]['modes']):
        if mode['whirl'] == 'forward':
            assert mode['frequency_hz'] > table[1]['modes'][i]['frequency_hz'] > f0[i]
        elif mode['whirl'] == 'backward':
            assert mode['frequency_hz'] < table[1]['modes'][i]['frequency_hz'] < f0[i]
    assert main(['modes', '--campbell', '0:50']) == 2
    assert main(['modes', '--speed-hz', '500']) == 2
