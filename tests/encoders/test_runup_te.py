"""TE by the angular method (Eq. 6) while the speed changes: a 10 -> 50 Hz run-up.

Eq. 6 samples the gear angle at the pinion edges, i.e. in angle, and never uses the speed, so
it needs no change for a run-up; what changes is the quantisation bound, w1(t) Tc: one timer
tick is a larger angle at a higher speed. The analytic run-up below has a pinion turning
theta1(t) = theta0 + 2 pi (f0 t + a t^2 / 2) and a TE given as a function of the pinion angle
(mesh orders 16 and 32, as a gear pair's), so the true TE at pinion edge i, at the angle
2 pi (line_i) / N, is known in closed form; the gear angle is Eq. 6 read backwards,
theta2 = (Z1 / Z2) (theta1 - TE). The encoder model turns both into latched counts.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.interpolate import CubicHermiteSpline
from te_analytic import CONFIG, F_TIMER, N_LINES, RB1, Z1, Z2, split

from gear_encoders.calibration import learn_line_errors, without_orders
from gear_encoders.reconstruct import reconstruct
from gear_encoders.stream import StreamingReconstructor
from gear_encoders.stream_guard import StreamGuard
from gear_twin_sim.encoder_imperfections import EncoderImperfections
from gear_twin_sim.encoder_model import EncoderModel

F0, F1, RAMP_S = 10.0, 50.0, 0.3
THETA0 = 0.3
TE_ORDERS = ((16, 3e-5, 0.2), (32, 1e-5, 1.1))  # (pinion order, amplitude rad, phase)
RUNUP_CONFIG = dataclasses.replace(CONFIG, operating_point=dataclasses.replace(
    CONFIG.operating_point, pinion_speed_hz=F0, speed_profile=((0.0, F0), (RAMP_S, F1))))


def te_of_angle(theta1: np.ndarray) -> np.ndarray:
    """The TE (rad) as a function of the pinion angle."""
    return sum(a * np.sin(k * theta1 + p) for k, a, p in TE_ORDERS)


def te_rate(theta1: np.ndarray, omega1: np.ndarray) -> np.ndarray:
    """dTE/dt = TE'(theta1) omega1."""
    return omega1 * sum(a * k * np.cos(k * theta1 + p) for k, a, p in TE_ORDERS)


def pinion_motion(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pinion angle (rad) and speed (rad/s) of the uniform 10 -> 50 Hz ramp."""
    a = (F1 - F0) / RAMP_S
    return THETA0 + 2 * np.pi * (F0 * t + 0.5 * a * t * t), 2 * np.pi * (F0 + a * t)


@pytest.fixture(scope='module')
def runup():
    """Edge streams of the analytic run-up (ideal encoders, 80 MHz, 32 bit)."""
    t = np.arange(0.0, RAMP_S, 2e-6)
    theta1, omega1 = pinion_motion(t)
    te = te_of_angle(theta1)
    theta2 = 0.1 + (Z1 / Z2) * (theta1 - te)
    omega2 = (Z1 / Z2) * (omega1 - te_rate(theta1, omega1))
    pinion = EncoderModel(CONFIG.encoder('pinion'), CONFIG.timer).push(t, theta1, omega1)
    gear = EncoderModel(CONFIG.encoder('gear'), CONFIG.timer).push(t, theta2, omega2)
    return pinion, gear


def test_angular_method_error_stays_within_the_tick_bound_of_each_instant(runup):
    pinion, gear = runup
    result = reconstruct(pinion, gear, RUNUP_CONFIG)
    assert result.events == []
    first_line = np.floor(THETA0 * N_LINES / (2 * np.pi)) + 1
    theta1 = (first_line + result.edge_index) * 2 * np.pi / N_LINES  # exact edge angles
    error = result.te_rad - te_of_angle(theta1)
    error -= error.mean()
    # speed at each edge: the ramp's speed at the time it reaches that angle
    a = (F1 - F0) / RAMP_S
    revs = (theta1 - THETA0) / (2 * np.pi)
    speed_hz = np.sqrt(F0 * F0 + 2 * a * revs)
    bound = 2 * np.pi * speed_hz / F_TIMER  # w1(t) Tc, rad
    # the constant-speed acceptance of docs/encoders.md, here instant by instant
    assert np.max(np.abs(error) / bound) <= 1.4
    assert np.sqrt(np.mean((error / bound) ** 2)) <= 0.75
    # and the run's RMS against the 50 Hz bound (the CLI's acceptance, in um)
    assert np.sqrt(np.mean(error**2)) * RB1 <= 2 * np.pi * F1 / F_TIMER * RB1


def test_streaming_and_live_paths_give_the_offline_te_of_a_runup(runup):
    pinion, gear = runup
    offline = reconstruct(pinion, gear, RUNUP_CONFIG)
    # 10 ms batches at the mean speed (as the twin publishes), interleaved
    p_parts, g_parts = split(pinion, [750] * 200), split(gear, [500] * 200)
    stream = StreamingReconstructor(RUNUP_CONFIG)
    live = StreamGuard(RUNUP_CONFIG, check_config=True)
    outputs: dict[str, list] = {'stream': [], 'live': []}
    for p, g in zip(p_parts, g_parts, strict=True):
        for batch in (p, g):
            push = stream.push_pinion if batch.encoder == 'pinion' else stream.push_gear
            outputs['stream'].append(push(batch).te)
            update = live.push(batch)
            assert update.check is not None
            assert update.check.contradiction == '' and update.check.speed_off == ''
            outputs['live'].append(update.te)
    for parts in outputs.values():
        index = np.concatenate([te.edge_index for te in parts])
        te_rad = np.concatenate([te.te_rad for te in parts])
        np.testing.assert_array_equal(index, offline.edge_index)
        np.testing.assert_allclose(te_rad, offline.te_rad, rtol=0, atol=1e-15)


def test_a_constant_speed_config_warns_of_the_runup_but_the_te_is_the_same(runup):
    pinion, gear = runup
    constant = dataclasses.replace(CONFIG, operating_point=dataclasses.replace(
        CONFIG.operating_point, pinion_speed_hz=F0))
    live = StreamGuard(constant, check_config=True)
    off = []
    for p, g in zip(split(pinion, [750] * 200), split(gear, [500] * 200), strict=True):
        for batch in (p, g):
            update = live.push(batch)
            assert update.check.contradiction == ''  # a speed change is no contradiction
            off.append(update.check.speed_off)
    assert any(off) and 'says 10 Hz' in next(m for m in off if m)


@pytest.fixture(scope='module')
def simulated_runup():
    """The dynamic model, stage 7, healthy, 10 -> 50 Hz over 1 s."""
    from gear_twin_sim.simulation import Simulation, SimulationConfig

    sim = Simulation(SimulationConfig(load_stage=7, pit='none',
                                      speed_profile=((0.0, 10.0), (1.0, 50.0))))
    chunks = [sim.advance(0.1) for _ in range(10)]
    steps = chunks[0].steps.concatenate([c.steps for c in chunks])
    return sim, chunks, steps


@pytest.mark.slow
def test_te_of_a_simulated_runup_is_within_the_50_hz_tick_bound(simulated_runup):
    sim, chunks, steps = simulated_runup
    config = sim.rig_config() if callable(sim.rig_config) else sim.rig_config
    assert config.operating_point.speed_profile == ((0.0, 10.0), (1.0, 50.0))
    pinion = [c.edges['pinion'] for c in chunks]
    gear = [c.edges['gear'] for c in chunks]
    result = reconstruct(pinion, gear, config)
    assert result.events == []
    # reference: the TE the encoders see, on the Hermite interpolant of the solver steps
    ratio = Z2 / Z1
    t = result.time_s + int(pinion[0].edge_ticks[0]) / config.timer.frequency_hz
    inside = (t >= steps.time_s[0]) & (t <= steps.time_s[-1])
    theta1 = CubicHermiteSpline(steps.time_s, steps.pinion_encoder_angle_rad,
                                steps.pinion_encoder_speed_rad_s)(t[inside])
    theta2 = CubicHermiteSpline(steps.time_s, steps.gear_encoder_angle_rad,
                                steps.gear_encoder_speed_rad_s)(t[inside])
    error = result.te_rad[inside] - (theta1 - ratio * theta2)
    error_um = (error - error.mean()) * RB1 * 1e6
    bound_um = 2 * np.pi * 50.0 / F_TIMER * RB1 * 1e6  # 0.133 um
    assert np.sqrt(np.mean(error_um**2)) <= bound_um
    # the live path (te_node's core) gives exactly the offline TE on the simulated run-up
    live = StreamGuard(config, check_config=True)
    parts = []
    for p, g in zip(pinion, gear, strict=True):
        for batch in (p, g):
            update = live.push(batch)
            assert update.check.contradiction == '' and update.check.speed_off == ''
            parts.append(update.te)
    np.testing.assert_allclose(np.concatenate([te.te_rad for te in parts]), result.te_rad,
                               rtol=0, atol=1e-15)


def test_line_errors_learnt_in_a_runup_match_the_disk_errors():
    # the calibration test's disks (docs/encoders.md, "Calibration") on the 10 -> 50 Hz ramp:
    # the acceleration (8 % of the speed over the first revolution) must not be read as
    # line errors
    disk = EncoderImperfections(graduation_error_rms_rad=2e-5, eccentricity_rad=5e-5,
                                eccentricity_phase_rad=0.4)
    t = np.arange(0.0, RAMP_S, 2e-6)
    theta1, omega1 = pinion_motion(t)
    model = EncoderModel(CONFIG.encoder('pinion'), CONFIG.timer, disk, seed=3)
    edges = model.push(t, theta1, omega1)
    learnt = learn_line_errors([edges], 'pinion', N_LINES, Z1, 32)
    assert learnt.revolutions >= 8  # 9 revolutions in the ramp, the last one partly
    lines = int(np.floor(THETA0 * N_LINES / (2 * np.pi))) + 1 + np.arange(N_LINES)
    injected = EncoderModel(CONFIG.encoder('pinion'), CONFIG.timer, disk, seed=3).line_angles(
        lines) - lines * 2 * np.pi / N_LINES
    expected = without_orders(injected - injected.mean(), Z1)
    residual = learnt.errors_rad - expected
    assert np.sqrt(np.mean(residual**2)) <= 0.1 * np.sqrt(np.mean(expected**2))


def test_a_dropout_during_the_runup_is_counted_over_the_speed_change(runup):
    # 2000 pinion lines lost at ~40 Hz while the speed rises by 133 Hz/s: the mean interval of
    # the last revolution lags the speed, so it would count 1861 lines (139 too few);
    # the speed of the revolution's two halves, extrapolated over the dropout, counts them all
    pinion, gear = runup
    clean = reconstruct(pinion, gear, RUNUP_CONFIG)
    ticks = np.delete(pinion.edge_ticks, np.arange(15000, 17000))
    faulty = reconstruct(dataclasses.replace(pinion, edge_ticks=ticks), gear, RUNUP_CONFIG)
    assert [(e.kind, e.encoder, e.count) for e in faulty.events] == [('gap', 'pinion', 2000)]
    # the TE after the dropout is the TE without it, sample for sample
    common, i_clean, i_faulty = np.intersect1d(clean.edge_index, faulty.edge_index,
                                               return_indices=True)
    assert common.size >= clean.edge_index.size - 2001
    np.testing.assert_allclose(faulty.te_rad[i_faulty], clean.te_rad[i_clean], rtol=0,
                               atol=1e-12)
