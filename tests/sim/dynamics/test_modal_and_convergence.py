"""Modal analysis, pseudo-modal damping and the time-step convergence of the TE spectrum."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from gear_twin_sim.cli import main as cli_main
from gear_twin_sim.dynamics.damping import modal_damping_matrix
from gear_twin_sim.dynamics.errors import ModelError
from gear_twin_sim.dynamics.modal import modal_analysis
from gear_twin_sim.dynamics.rig_model import load_rig_model
from gear_twin_sim.dynamics.system import DynamicSystem
from gear_twin_sim.mesh.model import MeshModel
from gear_twin_sim.simulation import Simulation, SimulationConfig


@pytest.fixture(scope='module')
def system() -> DynamicSystem:
    return DynamicSystem(load_rig_model(), MeshModel.from_config(), 183.35)


def test_strain_energy_shares_of_mesh_and_elements_add_up_to_one(system: DynamicSystem) -> None:
    modes = modal_analysis(system)
    total = sum(modes.shares.values())
    elastic = modes.frequency_hz > 10.0
    np.testing.assert_allclose(total[elastic], 1.0, rtol=1e-8)
    assert np.all(np.diff(modes.frequency_hz) >= 0.0)


def test_torsional_rigid_body_mode_is_held_only_by_the_motor_spring(system: DynamicSystem) -> None:
    modes = modal_analysis(system)
    # lowest mode: the whole loop turning on the motor's speed-control spring
    k_motor = 2.0
    shape = modes.shapes[:, 0]
    assert modes.shares['motor speed control'][0] > 0.99
    inertia = shape @ system.mass @ shape  # = 1 (mass normalised)
    theta1 = shape[5]
    assert (2 * math.pi * modes.frequency_hz[0]) ** 2 == pytest.approx(
        k_motor * theta1**2 / inertia, rel=1e-3)


def test_pseudo_modal_damping_gives_each_mode_its_factor(system: DynamicSystem) -> None:
    k_bar = system.stiffness + system.mesh_stiffness_matrix(system.mean_mesh_moments())
    zeta = np.linspace(0.02, 0.2, system.assembly.n_dofs)
    c = modal_damping_matrix(system.mass, k_bar, zeta)
    modes = modal_analysis(system)
    modal_c = modes.shapes.T @ c @ modes.shapes
    omega = 2 * math.pi * modes.frequency_hz
    np.testing.assert_allclose(np.diag(modal_c)[1:], 2 * zeta[1:] * omega[1:], rtol=1e-6)
    off = modal_c - np.diag(np.diag(modal_c))
    assert np.abs(off).max() < 1e-6 * np.abs(np.diag(modal_c)).max()
    with pytest.raises(ModelError, match='modal damping factors'):
        modal_damping_matrix(system.mass, k_bar, [0.1, 0.1])


def test_modes_cli_lists_ascending_modes_with_mesh_share(capsys: pytest.CaptureFixture) -> None:
    assert cli_main(['modes', '--load-stage', '7', '--json']) == 0
    data = json.loads(capsys.readouterr().out)
    freqs = [m['frequency_hz'] for m in data['modes']]
    assert freqs == sorted(freqs) and len(freqs) == 36
    assert all(0.0 <= m['mesh_strain_energy_share'] <= 1.0 + 1e-9 for m in data['modes'])
    assert {'mesh', 'back-to-back loop'} <= set(data['modes'][10]['shares'])


def _mesh_harmonics(dt: float, speed_hz: float = 30.0) -> np.ndarray:
    hunting_s = 3.0 / speed_hz  # 3 pinion revolutions, 48 mesh periods
    steps = round(hunting_s / dt)  # dt adjusted to whole steps per hunting period (no leakage)
    sim = Simulation(SimulationConfig(load_stage=7, pinion_speed_hz=speed_hz,
                                      time_step_s=hunting_s / steps, encoders=False))
    sim.advance(hunting_s)
    te = sim.advance(hunting_s).steps.te_um[-steps:]
    spectrum = np.abs(np.fft.rfft(te - te.mean())) * 2 / te.size
    return spectrum[48 * np.arange(1, 7)]


# 30 Hz: the paper's operating point; 45 Hz: the speed with the largest dt error (docs 5.3)
@pytest.mark.parametrize('speed_hz', [30.0, 45.0])
def test_halving_the_default_time_step_changes_mesh_harmonics_by_under_one_percent(
        speed_hz: float) -> None:
    dt = load_rig_model().time_step_s
    coarse, fine = _mesh_harmonics(dt, speed_hz), _mesh_harmonics(dt / 2, speed_hz)
    assert np.all(np.abs(coarse - fine) / fine < 0.01)
    assert coarse[0] > 1.0  # um: a real mesh-frequency TE, not an empty signal
