"""Per-line encoder calibration by synchronous averaging: learnt errors, line phase, TE gain."""

from __future__ import annotations

import numpy as np
import pytest
from te_analytic import CONFIG, RB1, Harmonics, analytic_run, tick_bound_rad

from gear_encoders.calibration import (
    EncoderCalibration,
    LineErrors,
    learn_line_errors,
    line_phase,
    without_orders,
)
from gear_encoders.errors import CalibrationError, EncoderDataError
from gear_encoders.reconstruct import reconstruct
from gear_twin_sim.encoder_imperfections import EncoderImperfections
from gear_twin_sim.encoder_model import EncoderModel

DISK = EncoderImperfections(graduation_error_rms_rad=2e-5, eccentricity_rad=5e-5,
                            eccentricity_phase_rad=0.4)
DISKS = {'pinion': DISK, 'gear': DISK}
TE = Harmonics(480.0, tuple(a * 1e-6 / RB1 for a in (3.0, 1.0, 0.5)), (0.0, 1.0, 2.0))


def _first_line(theta0: float) -> int:
    return int(np.floor(theta0 * 2500 / (2 * np.pi))) + 1


def _learn(run):
    return [learn_line_errors([getattr(run, name)], name, 2500, teeth, 32)
            for name, teeth in (('pinion', 16), ('gear', 24))]


@pytest.fixture(scope='module')
def healthy():
    return analytic_run(30.0, 0.4, TE, dt_s=4e-6, imperfections=DISKS, seed=3)


def test_learnt_line_errors_match_the_disk_errors_outside_the_mesh_orders(healthy):
    pinion, gear = _learn(healthy)
    assert pinion.revolutions >= 10 and gear.revolutions >= 6
    for learnt, name, teeth, theta0 in ((pinion, 'pinion', 16, 0.3), (gear, 'gear', 24, 0.1)):
        model = EncoderModel(CONFIG.encoder(name), CONFIG.timer, DISK, seed=3)
        lines = _first_line(theta0) + np.arange(2500)
        injected = model.line_angles(lines) - lines * 2 * np.pi / 2500
        expected = without_orders(injected - injected.mean(), teeth)
        residual = learnt.errors_rad - expected
        assert np.sqrt(np.mean(residual**2)) <= 0.1 * np.sqrt(np.mean(expected**2))


def test_line_phase_finds_where_a_new_stream_starts_on_the_disk(healthy):
    pinion, gear = _learn(healthy)
    later = analytic_run(30.0, 0.3, TE, dt_s=4e-6, theta1_0=1.7, theta2_0=2.9,
                         imperfections=DISKS, seed=3)
    assert line_phase(pinion, [later.pinion], 32) == _first_line(1.7) - _first_line(0.3)
    assert line_phase(gear, [later.gear], 32) == _first_line(2.9) - _first_line(0.1)


def test_calibration_removes_most_of_the_encoder_error_from_the_te(healthy):
    pinion, gear = _learn(healthy)
    later = analytic_run(30.0, 0.3, TE, dt_s=4e-6, theta1_0=1.7, theta2_0=2.9,
                         imperfections=DISKS, seed=3)
    calibration = EncoderCalibration(pinion, gear, line_phase(pinion, [later.pinion], 32),
                                     line_phase(gear, [later.gear], 32))

    def error_rms(result):
        error = result.te_rad - later.te.value(later.pinion_edge_times(result.edge_index))
        return np.sqrt(np.mean((error - error.mean()) ** 2))

    raw = error_rms(reconstruct(later.pinion, later.gear, CONFIG))
    corrected = error_rms(reconstruct(later.pinion, later.gear, CONFIG, calibration=calibration))
    assert raw >= 10 * tick_bound_rad(30.0)  # the encoder errors dominate quantisation
    assert corrected <= raw / 5


def test_a_too_short_run_cannot_calibrate():
    run = analytic_run(30.0, 0.05)
    with pytest.raises(CalibrationError, match='complete revolutions'):
        learn_line_errors([run.pinion], 'pinion', 2500, 16, 32)


def test_a_calibration_survives_json_and_bad_documents_are_rejected(healthy):
    pinion, gear = _learn(healthy)
    calibration = EncoderCalibration(pinion, gear)
    back = EncoderCalibration.from_json(calibration.to_json())
    np.testing.assert_array_equal(back.pinion.errors_rad, pinion.errors_rad)
    np.testing.assert_array_equal(back.gear.errors_rad, gear.errors_rad)
    assert (back.gear.teeth, back.pinion.revolutions) == (24, pinion.revolutions)
    with pytest.raises(CalibrationError, match='not a gear_twin/encoder_calibration'):
        EncoderCalibration.from_json('{}')
    with pytest.raises(CalibrationError, match='not valid JSON'):
        EncoderCalibration.from_json('{')


def test_a_calibration_for_another_line_count_is_rejected(healthy):
    pinion, gear = _learn(healthy)
    short = LineErrors('gear', gear.errors_rad[:1000], gear.revolutions, 24)
    with pytest.raises(EncoderDataError, match='has 1000 lines'):
        reconstruct(healthy.pinion, healthy.gear, CONFIG,
                    calibration=EncoderCalibration(pinion, short))
