"""The fast solver against the reference solver: the accuracy budget of docs/performance.md.

Both integrate the same equation with the same scheme (average-acceleration Newmark, the
unilateral contact loop at every step, steps split at contact-line events) in different
coordinates, so on the reference scenarios (healthy, the paper pit, each fault kind, a run-up)
at the rig file's dt of 6.25 us with every mode:
- the mesh harmonics H1..H10 of the ground-truth TE agree within 0.5 %;
- the ground-truth TE differs by less than 1 % of its peak-to-peak (RMS);
- the diagnosis of the encoder TE (sideband counts, faulty wheel and tooth, verdict) is the
  same.
The harmonic amplitudes are fitted here by least squares in the rigid pinion angle, an
estimate independent of the diagnostics' spectrum.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gear_diagnostics.analysis import analyze_te
from gear_encoders.reconstruct import reconstruct
from gear_twin_sim.faults.registry import parse_fault
from gear_twin_sim.scenario import OperatingPoint, Scenario
from gear_twin_sim.simulation import Simulation, simulation_config

HARMONICS = 10
DURATION_S = 0.36  # 10.8 pinion revolutions at 30 Hz: three hunting periods of 16 / 24 teeth

FAULTS = {
    'healthy': (),
    'paper pit': ({'kind': 'pit', 'wheel': 'pinion', 'tooth': 0, 'preset': 'paper'},),
    'crack': ({'kind': 'crack', 'wheel': 'pinion', 'tooth': 3, 'depth_mm': 2.0},),
    'tooth break': ({'kind': 'tooth_break', 'wheel': 'gear', 'tooth': 5, 'height_mm': 1.0,
                     'width_fraction': 0.5},),
    'pitch error': ({'kind': 'pitch_error', 'wheel': 'pinion', 'tooth': 7, 'error_um': 8.0},),
    'eccentricity': ({'kind': 'eccentricity', 'wheel': 'gear', 'eccentricity_um': 10.0,
                      'phase_deg': 30.0},),
}


def _scenario(faults: tuple[dict, ...], profile: tuple = ()) -> Scenario:
    point = OperatingPoint(pinion_speed_hz=30.0, load_stage=7, speed_profile=profile)
    return Scenario(operating_point=point,
                    faults=tuple(parse_fault(dict(f), 'test') for f in faults))


def _runs(scenario: Scenario, duration_s: float) -> dict[str, object]:
    runs = {}
    for solver in ('fast', 'reference'):
        sim = Simulation(simulation_config(scenario, solver=solver))
        runs[solver] = (sim, sim.advance(duration_s))
    return runs


def _harmonics(angle_rad: np.ndarray, te_rad: np.ndarray, teeth: int) -> np.ndarray:
    """|TE| at mesh orders 1..HARMONICS, fitted over the whole pinion revolutions after 1/3."""
    keep = angle_rad >= angle_rad[-1] / 3.0
    angle = angle_rad[keep] - angle_rad[keep][0]
    inside = angle <= math.floor(angle[-1] / (2.0 * math.pi)) * 2.0 * math.pi
    angle, te = angle[inside], te_rad[keep][inside]
    columns = [np.ones_like(angle)]
    for k in range(1, HARMONICS + 1):
        columns += [np.cos(k * teeth * angle), np.sin(k * teeth * angle)]
    coef = np.linalg.lstsq(np.stack(columns, axis=1), te, rcond=None)[0]
    return np.hypot(coef[1::2], coef[2::2])


def _check_ground_truth(runs: dict[str, object]) -> None:
    (sim, fast), (_, ref) = runs['fast'], runs['reference']
    np.testing.assert_allclose(fast.true_te.time_s, ref.true_te.time_s, rtol=0, atol=1e-12)
    te_fast, te_ref = fast.true_te.te_rad, ref.true_te.te_rad
    assert np.sqrt(np.mean((te_fast - te_ref) ** 2)) < 0.01 * np.ptp(te_ref)
    teeth = sim.mesh.geometry.teeth[0]
    h_fast = _harmonics(ref.true_te.pinion_angle_rad, te_fast, teeth)
    h_ref = _harmonics(ref.true_te.pinion_angle_rad, te_ref, teeth)
    np.testing.assert_allclose(h_fast, h_ref, rtol=0.005)


@pytest.mark.slow
@pytest.mark.parametrize('name', list(FAULTS))
def test_fast_solver_meets_the_accuracy_budget_at_constant_speed(name):
    runs = _runs(_scenario(FAULTS[name]), DURATION_S)
    _check_ground_truth(runs)
    diagnoses = {}
    for solver, (sim, chunk) in runs.items():
        config = sim.rig_config()
        assert config.model.get('solver', 'reference') == solver
        te = reconstruct(chunk.edges['pinion'], chunk.edges['gear'], config).to_batch()
        diagnoses[solver] = analyze_te(te, config)
    fast, ref = diagnoses['fast'], diagnoses['reference']
    assert {k: v.count for k, v in fast.sidebands.items()} == \
        {k: v.count for k, v in ref.sidebands.items()}
    assert (fast.verdict, fast.faulty_wheel, fast.faulty_tooth) == \
        (ref.verdict, ref.faulty_wheel, ref.faulty_tooth)
    np.testing.assert_allclose(fast.harmonic_amplitudes, ref.harmonic_amplitudes, rtol=0.005)


@pytest.mark.slow
def test_fast_solver_meets_the_accuracy_budget_in_a_run_up_with_the_paper_pit():
    """10 -> 40 Hz in 0.3 s: F_e2, the gyroscopic term at each speed, events by time."""
    scenario = _scenario(FAULTS['paper pit'], ((0.0, 10.0), (0.3, 40.0)))
    runs = _runs(scenario, 0.3)
    assert runs['reference'][0].gyroscopic is not None
    _check_ground_truth(runs)
    (_, fast), (_, ref) = runs['fast'], runs['reference']
    for wheel in ('pinion', 'gear'):
        assert len(fast.edges[wheel]) == len(ref.edges[wheel])


def test_an_unknown_solver_is_refused():
    from gear_twin_sim.dynamics.errors import ModelError

    with pytest.raises(ModelError, match='solver must be one of fast, reference'):
        Simulation(simulation_config(_scenario(()), solver='euler'))
