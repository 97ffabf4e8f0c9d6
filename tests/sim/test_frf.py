"""TE frequency response: a torsional gear pair in closed form, the rig's peaks and modes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gear_twin_sim.dynamics.damping import modal_damping_matrix
from gear_twin_sim.dynamics.errors import ModelError
from gear_twin_sim.dynamics.frf import frf_peaks, linearised_model, te_frf, te_frf_model
from gear_twin_sim.dynamics.modal import modal_analysis
from gear_twin_sim.dynamics.system import DynamicSystem
from gear_twin_sim.mesh.model import MeshModel
from gear_twin_sim.scenario import Scenario, resolve


def test_torsional_gear_pair_follows_the_single_mode_closed_form() -> None:
    # J1 th1'' + rb1 k (rb1 th1 + rb2 th2 - e) = 0, J2 th2'' + rb2 k (...) = 0: the mesh
    # deflection obeys one oscillator, w_n^2 = k (rb1^2/J1 + rb2^2/J2), so with modal
    # damping zeta TE / TE_static = 1 / (1 - r^2 + 2 i zeta r), r = f / f_n.
    j1, j2, rb1, rb2, k, zeta = 2.9e-4, 1.47e-3, 0.0338, 0.0507, 2.0e8, 0.05
    mass = np.diag([j1, j2])
    u = np.array([rb1, rb2])
    stiffness = k * np.outer(u, u) + np.diag([1e-6, 0.0])  # a vanishing hold on th1
    damping = modal_damping_matrix(mass, stiffness, zeta)
    te = np.array([1.0, rb2 / rb1])
    model = linearised_model(mass, stiffness, damping, np.zeros((2, 2)), k * u,
                             np.vstack([te, te]))
    fn = math.sqrt(k * (rb1**2 / j1 + rb2**2 / j2)) / (2 * math.pi)
    f = np.linspace(0.0, 3 * fn, 301)
    r = f / fn
    expected = 1.0 / (1.0 - r**2 + 2j * zeta * r)
    got = model.response(f)[:, 1]
    assert np.abs(got - expected).max() < 1e-6 * np.abs(expected).max()
    peaks = frf_peaks(f[1:], np.abs(got[1:]))
    assert len(peaks) == 1
    assert peaks[0]['frequency_hz'] == pytest.approx(fn * math.sqrt(1 - 2 * zeta**2), rel=2e-3)
    assert peaks[0]['amplification'] == pytest.approx(
        1 / (2 * zeta * math.sqrt(1 - zeta**2)), rel=1e-3)
    assert peaks[0]['damping_ratio'] == pytest.approx(zeta, rel=0.05)


def test_half_power_damping_of_a_single_oscillator() -> None:
    f = np.geomspace(100.0, 10000.0, 3000)
    for zeta in (0.02, 0.1):
        r = f / 2000.0
        peaks = frf_peaks(f, np.abs(1.0 / (1.0 - r**2 + 2j * zeta * r)))
        assert len(peaks) == 1
        assert peaks[0]['damping_ratio'] == pytest.approx(zeta, rel=0.05)


def test_peaks_input_is_checked() -> None:
    with pytest.raises(ModelError):
        frf_peaks(np.array([1.0, 3.0, 2.0]), np.ones(3))
    with pytest.raises(ModelError):
        frf_peaks(np.arange(4.0), np.ones(3))


@pytest.fixture(scope='module')
def rig_system() -> DynamicSystem:
    resolved = resolve(Scenario())
    return DynamicSystem(resolved.rig, MeshModel.from_config(resolved.gear_config),
                         resolved.scenario.operating_point.torque_nm())


def test_rig_response_is_one_at_zero_frequency_and_solves_the_equations(
        rig_system: DynamicSystem) -> None:
    model = te_frf_model(rig_system)
    f = np.array([0.0, 300.0, 936.0, 2400.0, 7964.0])
    poles = model.response(f, 50.0)
    direct = model.direct_response(f, 50.0)
    assert np.abs(poles - direct).max() < 1e-8 * np.abs(direct).max()
    assert poles[0] == pytest.approx([1.0, 1.0], abs=1e-9)
    h = te_frf(rig_system, None, f, pinion_speed_hz=50.0)
    assert h == pytest.approx(poles[:, 1], rel=1e-9)
    # the gyroscopic terms enter: the response at speed differs from the one at rest
    rest = te_frf(rig_system, None, np.geomspace(1000, 3000, 50))
    spin = te_frf(rig_system, None, np.geomspace(1000, 3000, 50), pinion_speed_hz=50.0)
    assert np.abs(spin - rest).max() > 1e-4


def test_lightly_damped_peaks_sit_on_the_mesh_modes(rig_system: DynamicSystem) -> None:
    modes = modal_analysis(rig_system)
    f = np.geomspace(100.0, 12000.0, 6000)
    h = te_frf_model(rig_system, 0.01).response(f)
    body = frf_peaks(f, np.abs(h[:, 0]))
    encoder = frf_peaks(f, np.abs(h[:, 1]))
    for peak in body + encoder:
        if peak['amplification'] > 5.0:  # isolated peaks: half power works
            gap = np.abs(modes.frequency_hz / peak['frequency_hz'] - 1.0).min()
            assert gap < 5e-3
            assert peak['damping_ratio'] == pytest.approx(0.01, rel=0.15)
    body_f = np.array([p['frequency_hz'] for p in body])
    for fm in modes.frequency_hz[(modes.mesh_share > 0.05) & (modes.frequency_hz < 11000)]:
        assert np.abs(body_f / fm - 1.0).min() < 5e-3


def test_frf_command_gives_peaks_and_the_static_limit(capsys) -> None:
    import json

    from gear_twin_sim.cli import main

    assert main(['frf', '--json', '--fmin', '1', '--fmax', '10000', '--points', '600']) == 0
    out = json.loads(capsys.readouterr().out)
    assert out['load_stage'] == 7 and out['pinion_speed_hz'] == pytest.approx(30.0)
    assert len(out['frequency_hz']) == len(out['amplification']) == 600
    assert out['amplification'][0] == pytest.approx(1.0, abs=1e-3)  # 1 Hz: quasi-static
    assert out['peaks'] and all(800 < p['frequency_hz'] < 10000 for p in out['peaks'])
    for p in out['peaks']:
        share = p['mesh_strain_energy_share']
        assert share is None or 0.0 <= share <= 1.0


def test_frf_peaks_do_not_depend_on_the_grid_and_name_only_nearby_modes(
        rig_system: DynamicSystem, capsys) -> None:
    import json

    from gear_twin_sim.cli import main

    # The reference: the same curve on a dense grid (0.01 % steps) through the peak finder.
    f = np.geomspace(500.0, 8000.0, 30000)
    reference = frf_peaks(f, np.abs(te_frf(rig_system, None, f, 30.0)))
    major = [p for p in reference if p['amplification'] > 2.0]  # 906, 4138, 5468 Hz
    assert len(major) == 3
    assert main(['frf', '--json', '--fmax', '1e6', '--points', '50']) == 0  # 35 % steps
    out = json.loads(capsys.readouterr().out)
    found = np.array([p['frequency_hz'] for p in out['peaks']])
    for peak in major:
        i = int(np.argmin(np.abs(found / peak['frequency_hz'] - 1.0)))
        assert found[i] == pytest.approx(peak['frequency_hz'], rel=2e-3)
        assert out['peaks'][i]['damping_ratio'] == pytest.approx(peak['damping_ratio'], rel=0.02)
    assert any('coarser' in note for note in out['notes'])
    # On the default grid: a peak names a mode only when the mode is within 5 % of it; the
    # shoulder near 3.1 kHz has no mesh-coupled mode that close and names none.
    assert main(['frf', '--json']) == 0
    out = json.loads(capsys.readouterr().out)
    assert out['notes'] == []
    named = [p for p in out['peaks'] if p['mode_frequency_hz'] is not None]
    assert all(abs(p['mode_frequency_hz'] / p['frequency_hz'] - 1.0) <= 0.05 for p in named)
    shoulder = [p for p in out['peaks'] if 3000.0 < p['frequency_hz'] < 3300.0]
    assert len(shoulder) == 1 and shoulder[0]['mode_frequency_hz'] is None


def test_modes_json_has_one_shape_and_the_table_separates_whirl_and_share(capsys) -> None:
    import json
    import re

    from gear_twin_sim.cli import main

    assert main(['modes', '--speed-hz', '50', '--json']) == 0
    one = json.loads(capsys.readouterr().out)
    assert main(['modes', '--speed-hz', '0', '50', '--json']) == 0
    two = json.loads(capsys.readouterr().out)
    assert [row['pinion_speed_hz'] for row in one['campbell']] == [50.0]
    assert [row['pinion_speed_hz'] for row in two['campbell']] == [0.0, 50.0]
    assert one['campbell'][0]['modes'] == one['modes'] == two['campbell'][1]['modes']
    assert main(['modes', '--speed-hz', '0', '50']) == 0
    table = capsys.readouterr().out
    assert re.search(r' [FB] \d\.\d\d', table) and not re.search(r'[FB]\d', table)


@pytest.mark.parametrize('argv', [['--points', '2'], ['--fmin', '500', '--fmax', '100'],
                                  ['--speed-hz', '-1']])
def test_frf_command_refuses_bad_input_in_one_line(argv: list[str], capsys) -> None:
    from gear_twin_sim.cli import main

    assert main(['frf', *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith('gear-twin-sim frf: error:') and '\n' not in err


def test_mesh_stiffness_scale_doubles_the_averaged_mesh_stiffness(
        rig_system: DynamicSystem) -> None:
    # [mesh] stiffness_scale s divides every cell's linear and Lundberg compliance by s: at
    # the same load per cell (equal sharing, unmodified flanks) the tangent stiffness is s x
    from dataclasses import replace

    stiff = DynamicSystem(replace(rig_system.rig, mesh_stiffness_scale=2.0), rig_system.mesh,
                          rig_system.pinion_torque_nm)
    ratio = stiff.mean_mesh_moments()[0, 0] / rig_system.mean_mesh_moments()[0, 0]
    assert ratio == pytest.approx(2.0, rel=2e-3)
    # the 0.9 kHz peak's mode (mesh share rho = 0.16) rises, at most as sqrt(1 + rho (s - 1))
    # (Rayleigh quotient of the old shape)
    f = np.geomspace(300.0, 3000.0, 800)
    soft = frf_peaks(f, np.abs(te_frf(rig_system, None, f)))[0]['frequency_hz']
    hard = frf_peaks(f, np.abs(te_frf(stiff, None, f)))[0]['frequency_hz']
    assert 1.02 * soft < hard < 1.1 * soft
