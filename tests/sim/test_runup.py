"""Run-ups in the dynamic model: the rigid motion, F_e2 and the state after a ramp.

The numbers the runs are checked against come from the profile alone (its integral) or from the
rig file's inertias and shaft dimensions (a hand calculation of the torque each shaft carries to
accelerate the inertia beyond it), not from the simulator.
"""

from __future__ import annotations

import math
import tomllib
from importlib import resources

import numpy as np
import pytest

from gear_msgs_py.bag import load_run
from gear_twin_sim.cli import main as sim_main
from gear_twin_sim.scenario import healthy_scenario, with_overrides
from gear_twin_sim.simulation import Simulation, simulation_config

RIG = tomllib.loads(resources.files('gear_twin_sim.data').joinpath('fzg_rig.toml').read_text())


def _sim(profile, torque_nm: float | None = None, **solver) -> Simulation:
    scenario = with_overrides(healthy_scenario(), speed_profile=profile,
                              pinion_torque_nm=torque_nm)
    return Simulation(simulation_config(scenario, **solver))


def _analytic_angle(f0: float, f1: float, ramp_s: float, t: np.ndarray) -> np.ndarray:
    """int_0^t 2 pi f: linear from f0 to f1 over the ramp, then held."""
    tr = np.minimum(t, ramp_s)
    on_ramp = 2.0 * math.pi * (f0 * tr + 0.5 * (f1 - f0) / ramp_s * tr * tr)
    return on_ramp + 2.0 * math.pi * f1 * np.maximum(t - ramp_s, 0.0)


@pytest.mark.parametrize(('f0', 'f1'), [(10.0, 30.0), (30.0, 10.0)])  # run-up, coast-down
def test_a_rigid_structure_run_up_turns_the_encoders_by_the_integral_of_the_profile(f0, f1):
    ramp = 0.4  # 314 rad/s^2: within what the light load allows (validation)
    # a light load (5 N m) keeps the elastic part (mesh deflection, twist) to some 1e-5 rad
    sim = _sim(((0.0, f0), (ramp, f1)), 5.0, rigid_structure=True)
    chunk = sim.advance(0.5)
    steps = chunk.steps
    exact = _analytic_angle(f0, f1, ramp, steps.time_s)
    assert np.allclose(steps.pinion_angle_rad, exact, rtol=1e-12, atol=1e-9)
    # total encoder angles = rigid + a small elastic part (a line pitch is 2.5e-3 rad)
    elastic_p = steps.pinion_encoder_angle_rad - exact
    elastic_g = steps.gear_encoder_angle_rad - exact / sim.system.ratio
    assert np.max(np.abs(elastic_p - elastic_p[0])) < 1e-4
    assert np.max(np.abs(elastic_g - elastic_g[0])) < 1e-4
    # the encoder speed follows the profile's speed
    speed = 2.0 * math.pi * np.interp(steps.time_s, [0.0, ramp], [f0, f1])
    assert np.mean(steps.pinion_encoder_speed_rad_s - speed) == pytest.approx(0.0, abs=0.05)
    # edges: one per line crossed, at the times the profile gives
    edges = chunk.edges['pinion']
    lines = sim.scenario.encoders.pinion.pulses_per_rev
    turned = _analytic_angle(f0, f1, ramp, np.array([0.5]))[0] + elastic_p[-1] - elastic_p[0]
    assert abs(len(edges) - turned * lines / (2.0 * math.pi)) <= 2
    ticks = np.unwrap(edges.edge_ticks.astype(float), period=2.0**32)
    t_edge = (ticks - ticks[0]) / sim.scenario.timer.frequency_hz
    angle = _analytic_angle(f0, f1, ramp, t_edge + _first_edge_time(sim, elastic_p[0]))
    line_angles = angle[0] + 2.0 * math.pi / lines * np.arange(len(edges))
    assert np.max(np.abs(angle - line_angles)) < 1e-4  # the elastic wobble, far below a line


def _first_edge_time(sim: Simulation, elastic0: float) -> float:
    """Time of the first pinion edge from the profile alone (line 1 at 2 pi / N)."""
    pitch = 2.0 * math.pi / sim.scenario.encoders.pinion.pulses_per_rev
    target = pitch * math.floor(elastic0 / pitch + 1.0) - elastic0
    return float(sim.motion.time_of_angle(target))


def _shaft(name: str) -> dict:
    return next(s for s in RIG['shafts'] if s['name'] == name)


def _free_end(shaft_name: str, disk_name: str) -> tuple[float, float]:
    """Inertia beyond the gear body on a free shaft end and that segment's torsional stiffness.

    The encoder disk plus half the segment's own polar inertia (rho I_p L / 2: the half of the
    shaft the end node carries); k = G I_p / L with G = E / (2 (1 + nu)).
    """
    material = RIG['material']
    shaft = _shaft(shaft_name)
    z = RIG['nodes']['z_m']
    length = abs(z[shaft['node_j'] - 1] - z[shaft['node_i'] - 1])
    polar = math.pi * shaft['outer_diameter_m'] ** 4 / 32.0
    disk = next(d for d in RIG['disks'] if d['name'] == disk_name)
    inertia = disk['polar_inertia_kg_m2'] + material['density_kg_m3'] * polar * length / 2.0
    shear = material['young_pa'] / (2.0 * (1.0 + material['poisson']))
    return inertia, shear * polar / length


@pytest.mark.parametrize('solver', ['fast', 'reference'])
def test_f_e2_twists_each_free_shaft_end_by_the_torque_that_accelerates_the_inertia_beyond_it(
        solver):
    f0, f1, ramp = 20.0, 40.0, 1.0
    alpha = 2.0 * math.pi * (f1 - f0) / ramp  # pinion rad/s^2
    ratio = 24 / 16
    j_p, k_p = _free_end('pinion shaft free side', 'pinion encoder')
    j_g, k_g = _free_end('gear shaft free side', 'gear encoder')
    # encoder TE - body TE = (theta3 - theta2) + ratio (theta6 - theta5): the pinion's free end
    # lags by J alpha / k, the gear's (accelerating at alpha / ratio, turning about -z) leads
    expected = -j_p * alpha / k_p + ratio * (j_g * alpha / ratio) / k_g
    shifts = []
    for profile in (((0.0, 30.0), (ramp, 30.0)), ((0.0, f0), (ramp, f1))):
        steps = _sim(profile, solver=solver).advance(0.8).steps
        inside = steps.time_s > 0.05
        shifts.append(np.mean(steps.encoder_te_rad[inside] - steps.te_rad[inside]))
    assert abs(shifts[0]) < 0.05 * abs(expected)  # no mean twist at a constant speed
    assert shifts[1] - shifts[0] == pytest.approx(expected, rel=0.05)


def _rigid_inertia_about_the_pinion() -> float:
    """J = sum of the polar inertias, the gear shaft's divided by (Z2/Z1)^2 (rig file alone)."""
    material = RIG['material']
    z = RIG['nodes']['z_m']
    ratio = 24 / 16
    gear_nodes = set(RIG['shaft_nodes']['gear'])

    def scale(node: int) -> float:
        return 1.0 / ratio**2 if node in gear_nodes else 1.0

    total = 0.0
    for disk in RIG['disks']:
        if 'polar_inertia_kg_m2' in disk:
            polar = disk['polar_inertia_kg_m2']
        else:  # a cylinder: rho pi w (D^4 - d^4) / 32
            polar = material['density_kg_m3'] * math.pi * disk['width_m'] * (
                disk['outer_diameter_m'] ** 4 - disk.get('inner_diameter_m', 0.0) ** 4) / 32.0
        total += polar * scale(disk['node'])
    for shaft in RIG['shafts']:
        length = abs(z[shaft['node_j'] - 1] - z[shaft['node_i'] - 1])
        polar = material['density_kg_m3'] * math.pi * shaft['outer_diameter_m'] ** 4 / 32.0
        total += polar * length * scale(shaft['node_i'])
    return total


def test_the_speed_control_supplies_the_inertial_torque_so_the_motor_spring_takes_no_twist():
    # without the motor's torque the whole rig's inertial torque J alpha would twist the soft
    # speed-control spring by J alpha / k: compare the slow part of the pinion encoder's
    # elastic angle of a run-up with that of a constant-speed run
    alpha = 2.0 * math.pi * 10.0 / 0.1
    motor = next(s['stiffness_nm_per_rad'] for s in RIG['torsional_springs']
                 if 'node_b' not in s)
    twist_without = _rigid_inertia_about_the_pinion() * alpha / motor
    assert twist_without > 1.0  # rad: 6.9e-3 kg m^2 x 628 rad/s^2 / 2 N m/rad
    runup = _sim(((0.0, 20.0), (0.1, 30.0))).advance(0.4).steps
    steady = _sim(((0.0, 30.0), (1.0, 30.0))).advance(0.4).steps
    for lo, hi in ((0.05, 0.1), (0.3, 0.4)):
        means = []
        for steps in (runup, steady):
            inside = (steps.time_s > lo) & (steps.time_s < hi)
            means.append(np.mean(steps.pinion_encoder_angle_rad[inside]
                                 - steps.pinion_angle_rad[inside]))
        assert abs(means[0] - means[1]) < 1e-3 * twist_without


def test_a_profile_held_at_its_last_value_ends_like_a_constant_speed_run():
    ramp, f1, end = 0.1, 30.0, 0.6
    runup = _sim(((0.0, 20.0), (ramp, f1))).advance(end).steps
    steady = _sim(((0.0, f1), (1.0, f1))).advance(end + 0.05).steps
    late = runup.time_s > end - 0.15
    # after the ramp the run-up's angle leads the steady run's by a fixed amount: compare at
    # the same rigid angle (mesh phase), i.e. shift the steady run's time
    omega = 2.0 * math.pi * f1
    shift = (runup.pinion_angle_rad[late] - omega * runup.time_s[late]) / omega
    assert np.ptp(shift) < 1e-12
    te_steady = np.interp(runup.time_s[late] + shift, steady.time_s, steady.te_rad)
    te_runup = runup.te_rad[late]
    assert np.ptp(te_steady) > 0.0
    assert np.sqrt(np.mean((te_runup - te_steady) ** 2)) < 0.02 * np.ptp(te_steady)
    assert np.mean(te_runup) == pytest.approx(np.mean(te_steady), rel=1e-3)


def test_a_flat_profile_is_the_constant_speed_run():
    flat = _sim(((0.0, 25.0), (1.0, 25.0))).advance(0.05).steps
    plain = Simulation(simulation_config(
        with_overrides(healthy_scenario(), pinion_speed_hz=25.0))).advance(0.05).steps
    assert np.allclose(flat.te_rad, plain.te_rad, rtol=0.0, atol=1e-15)
    assert np.allclose(flat.pinion_encoder_angle_rad, plain.pinion_encoder_angle_rad,
                       rtol=1e-14)


def test_a_run_up_chunked_gives_the_one_long_run():
    profile = ((0.0, 10.0), (0.05, 30.0))
    one = _sim(profile).advance(0.1)
    sim = _sim(profile)
    parts = [sim.advance(0.013) for _ in range(7)] + [sim.advance(0.1 - 7 * 0.013)]
    te = np.concatenate([p.steps.te_rad for p in parts])
    assert te.shape == one.steps.te_rad.shape
    assert np.allclose(te, one.steps.te_rad, rtol=0.0, atol=1e-15)
    ticks = np.concatenate([p.edges['pinion'].edge_ticks for p in parts])
    assert np.array_equal(ticks, one.edges['pinion'].edge_ticks)


def test_the_gyroscopic_term_acts_at_a_varying_speed_with_operators_per_speed_bin():
    # the full-DOF Newmark loop builds its operators per speed bin (the fast solver in modal
    # coordinates takes the speed of every step)
    runup = _sim(((0.0, 10.0), (0.05, 30.0)), solver='reference')
    assert runup.gyroscopic is not None
    assert np.allclose(runup.gyroscopic, -runup.gyroscopic.T)  # skew: it does no work
    runup.advance(0.06)
    speeds_hz = np.array(sorted(runup._operator_cache)) / (2.0 * math.pi)
    assert np.allclose(speeds_hz, np.arange(10.0, 31.0))  # one set per 1 Hz bin crossed
    steady = Simulation(simulation_config(with_overrides(healthy_scenario(),
                                                         pinion_speed_hz=30.0)))
    assert steady.gyroscopic is None  # by default a constant-speed run keeps the model of before
    spinning = Simulation(simulation_config(
        with_overrides(healthy_scenario(), pinion_speed_hz=30.0), gyroscopic=True))
    a, b = steady.advance(0.02).steps, spinning.advance(0.02).steps
    change = np.max(np.abs(a.te_rad - b.te_rad))
    assert 0.0 < change < 1e-3 * np.ptp(a.te_rad)  # a small coupling at 30 Hz


def test_simulate_with_a_profile_scenario_writes_a_bag_that_carries_it(tmp_path, capsys):
    scenario = tmp_path / 'run_up.toml'
    scenario.write_text('[operating_point]\nspeed_profile = [[0, 10], [0.2, 20]]\n'
                        'load_stage = 7\n')
    out = tmp_path / 'R'
    assert sim_main(['simulate', '--scenario', str(scenario), '--duration', '0.3',
                     '--no-progress', '--out', str(out)]) == 0
    capsys.readouterr()
    run = load_run(out)
    config = run.config
    op = config.operating_point
    assert op.speed_profile == ((0.0, 10.0), (0.2, 20.0)) and op.pinion_speed_hz == 10.0
    modes = config.model['modes']
    assert modes and all(m['frequency_hz'] > 0 and 0 <= m['mesh_strain_energy_share'] <= 1
                         for m in modes)
    # the strongest mesh mode of the averaged model lies in the kHz range (docs/dynamic_model.md)
    top = max(modes, key=lambda m: m['mesh_strain_energy_share'])
    assert 1e3 < top['frequency_hz'] < 2e4
    # the ground truth's rigid angle is the profile's integral
    exact = _analytic_angle(10.0, 20.0, 0.2, run.true_te.time_s)
    assert np.allclose(run.true_te.pinion_angle_rad, exact, rtol=1e-12, atol=1e-9)
