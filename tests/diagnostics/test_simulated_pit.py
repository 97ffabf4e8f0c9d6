"""Integration with the simulator's quasi-static TE (paper pit on pinion tooth 0, Fig. 9)."""

import numpy as np
import pytest

from gear_diagnostics.analysis import analyze_te
from gear_msgs_py.messages import TeBatch
from gear_msgs_py.rig_config import RigConfig
from gear_twin_sim.gear_config import load_gear_config, load_pits
from gear_twin_sim.mesh.model import MeshModel
from gear_twin_sim.mesh.static import load_stage_torque_nm, quasi_static_te

N1 = 2500
RIG = RigConfig.fzg_default()


def simulated(pitted: bool, load_stage: int):
    config = load_gear_config(None)
    if pitted:
        config = config.with_pits(load_pits('paper', (16, 24)))
    model = MeshModel.from_config(config)
    angles = np.arange(N1) * 2 * np.pi / N1
    result = quasi_static_te(model, load_stage_torque_nm(load_stage), angles)
    # Pinion-only fault: the TE repeats every pinion revolution; 30 revolutions = 1 s at 30 Hz.
    te_rad = np.tile(result.te_um * 1e-6 / model.geometry.base_radius_m[0], 30)
    e = np.arange(te_rad.size)
    return analyze_te(TeBatch(e, e / (N1 * 30.0), te_rad), RIG)


@pytest.fixture(scope='module')
def runs():
    return {(p, s): simulated(p, s) for p in (False, True) for s in (4, 10)}


def test_paper_pit_is_found_on_pinion_tooth_0_and_healthy_gear_is_healthy(runs):
    for stage in (4, 10):
        pit, healthy = runs[True, stage], runs[False, stage]
        assert (pit.verdict, pit.faulty_wheel, pit.faulty_tooth) == ('fault', 'pinion', 0)
        assert pit.sidebands['4-5'].count == 15 and pit.sidebands['5-6'].count == 15
        assert healthy.verdict == 'healthy'


def test_grid_mean_esd_reproduces_fig_14_and_the_peak_variant_does_not(runs):
    # Fig. 14: higher with the pit at every load stage, slightly rising with load.
    for stage in (4, 10):
        assert runs[True, stage].mean_esd > runs[False, stage].mean_esd
        assert runs[True, stage].mean_esd_peaks < runs[False, stage].mean_esd_peaks
    for pitted in (False, True):
        assert runs[pitted, 10].mean_esd > runs[pitted, 4].mean_esd


def test_severity_grows_with_load_as_the_pit_opens_more_contact_loss(runs):
    assert runs[True, 10].location.severity_m > runs[True, 4].location.severity_m


@pytest.fixture(scope='module')
def dynamic():
    from gear_encoders.reconstruct import reconstruct
    from gear_twin_sim.simulation import Simulation, SimulationConfig

    out = {}
    for pit in ('none', 'paper'):
        simulation = Simulation(SimulationConfig(load_stage=7, pit=pit))
        chunk = simulation.advance(0.31)  # 9.3 pinion revolutions at 30 Hz
        config = simulation.rig_config()
        te = reconstruct(chunk.edges['pinion'], chunk.edges['gear'], config).to_batch()
        out[pit] = (te, config)
    return out


def test_dynamic_run_through_the_encoders_pit_found_and_15_sidebands_after_baselining(dynamic):
    healthy = analyze_te(*dynamic['none'])
    pitted = analyze_te(*dynamic['paper'], baseline=healthy)
    assert healthy.verdict == 'healthy'
    assert (pitted.verdict, pitted.faulty_wheel, pitted.faulty_tooth) == ('fault', 'pinion', 0)
    assert pitted.sidebands['4-5'].count == 15 and pitted.sidebands['5-6'].count == 15
