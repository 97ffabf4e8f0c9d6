"""Model updating: named parameters, the packaged paper-emulation rig, the surrogate, the fit.

The twin experiment makes "measured" bags with the twin itself on a changed rig (bearings
x 0.5, modal damping 0.06) and asks ``gear-twin-sim calibrate`` to find both from the packaged
rig: the truth is known by construction.
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from gear_twin_sim.calibration.parameters import apply_parameters, rig_toml
from gear_twin_sim.cli import main as sim_main
from gear_twin_sim.dynamics.errors import ModelError
from gear_twin_sim.dynamics.rig_model import load_rig_model, rig_model_from_dict
from gear_twin_sim.scenario import file_path

TRUE_BEARING_SCALE = 0.5
TRUE_DAMPING = 0.06


def _simulate(tmp: Path, name: str, *args: str) -> Path:
    out = tmp / name
    assert sim_main(['simulate', *args, '--out', str(out), '--no-progress', '--json']) == 0
    return out


@pytest.fixture(scope='module')
def measured(tmp_path_factory) -> dict[str, Path]:
    """Bags of the twin on a rig with halved bearings and 0.06 damping, and refused bags."""
    tmp = tmp_path_factory.mktemp('calibration')
    doc = apply_parameters(load_rig_model().source,
                           {'bearing_radial_scale': TRUE_BEARING_SCALE,
                            'modal_damping': TRUE_DAMPING})
    rig = tmp / 'measured_rig.toml'
    rig.write_text(rig_toml(doc))
    bags = {f'7_{f}': _simulate(tmp, f'b7_{f}', '--config', str(rig), '--load-stage', '7',
                                '--speed-hz', str(f), '--duration', '0.6')
            for f in (20, 30, 40)}
    bags['10_30'] = _simulate(tmp, 'b10_30', '--config', str(rig), '--load-stage', '10',
                              '--speed-hz', '30', '--duration', '0.6')
    bags['pitted'] = _simulate(tmp, 'pitted', '--load-stage', '7', '--speed-hz', '30',
                               '--pit', 'paper', '--duration', '0.45')
    bags['pair_a'] = _simulate(tmp, 'pair_a', '--gear-config', 'fzg_a', '--config', 'fzg_rig_a',
                               '--load-stage', '7', '--speed-hz', '30', '--duration', '0.45')
    bags['short'] = _simulate(tmp, 'short', '--load-stage', '7', '--speed-hz', '30',
                              '--duration', '0.15')
    bags['tmp'] = tmp
    return bags


def test_named_parameters_change_only_their_entries():
    source = load_rig_model().source
    doc = apply_parameters(source, {'bearing_radial_scale': 0.5, 'modal_damping': 0.07,
                                    'pinion_shaft_diameter_scale': 1.2,
                                    'loop_stiffness_scale': 2.0})
    for old, new in zip(source['bearings'], doc['bearings'], strict=True):
        assert math.isclose(new['radial_n_per_m'], 0.5 * old['radial_n_per_m'])
        assert new['axial_n_per_m'] == old['axial_n_per_m']
    for old, new in zip(source['shafts'], doc['shafts'], strict=True):
        factor = 1.2 if 'pinion' in old['name'] else 1.0
        assert math.isclose(new['outer_diameter_m'], factor * old['outer_diameter_m'])
    loop = next(s for s in doc['torsional_springs'] if s.get('node_b') is not None)
    assert math.isclose(loop['stiffness_nm_per_rad'], 2 * 6.4e3)
    motor = next(s for s in doc['torsional_springs'] if s.get('node_b') is None)
    assert motor['stiffness_nm_per_rad'] == 2.0
    assert doc['dynamics']['modal_damping'] == 0.07
    # the written text is a normal rig file
    rig = rig_model_from_dict(tomllib.loads(rig_toml(doc)))
    assert math.isclose(rig.bearings[0].radial_n_per_m, 2.0e8)
    with pytest.raises(ModelError, match='unknown parameter'):
        apply_parameters(source, {'bearing_scale': 1.0})
    with pytest.raises(ModelError, match='positive'):
        apply_parameters(source, {'bearing_radial_scale': -1.0})


def test_packaged_rig_names_resolve_and_unknown_names_are_refused():
    rig = load_rig_model('fzg_rig_paper_emulation')
    assert rig.beams[0].outer_diameter_m > 0.0624  # its pinion seat exceeds the root circle
    with pytest.raises(ModelError, match='no packaged rig named'):
        load_rig_model('no_such_rig')


def test_paper_emulation_rig_has_the_papers_mode(capsys):
    """Sec. 4.2: a mode at 5 Fm = 2400 Hz (30 Hz, 16 teeth) with a mesh share of 84 %."""
    assert sim_main(['modes', '--config', 'fzg_rig_paper_emulation', '--load-stage', '7',
                     '--json']) == 0
    modes = json.loads(capsys.readouterr().out)['modes']
    near = [m for m in modes if 2352.0 <= m['frequency_hz'] <= 2448.0]
    assert max(m['mesh_strain_energy_share'] for m in near) >= 0.84


def test_surrogate_is_quasi_static_at_low_speed_and_near_the_time_domain_model():
    from gear_encoders.reconstruct import reconstruct
    from gear_twin_sim.calibration.surrogate import TeSurrogate
    from gear_twin_sim.mesh.model import MeshModel
    from gear_twin_sim.simulation import Simulation, SimulationConfig
    from gear_twin_validation.calibrate_features import te_harmonics_um

    surrogate = TeSurrogate(load_rig_model().source, MeshModel.from_config())
    load = surrogate.at_load({}, 183.35)
    # far below every mode the dynamic amplification is 1 (a quasi-static run)
    assert np.allclose(load.harmonics_um(0.01, 16), load.harmonics_qs_um, rtol=1e-3)
    sim = Simulation(SimulationConfig(load_stage=7, pinion_speed_hz=30.0))
    chunk = sim.advance(0.1 + 6.05 / 30.0)
    te = reconstruct(chunk.edges['pinion'], chunk.edges['gear'], sim.rig_config())
    full = te_harmonics_um(te.te_rad, te.edge_index, te.time_s, sim.rig_config())
    predicted = load.harmonics_um(30.0, 16)
    # the fundamental and the strong harmonics agree; the weak ones near anti-resonances not
    assert abs(predicted[0] / full[0] - 1.0) < 0.05
    strong = full > 0.1 * full[0]
    assert np.all(np.abs(np.log(predicted[strong] / full[strong])) < np.log(1.3))


@pytest.mark.slow
def test_twin_experiment_recovers_bearings_and_damping(measured, capsys):
    bags = [str(measured[k]) for k in ('7_20', '7_30', '7_40', '10_30')]
    out = measured['tmp'] / 'calibrated.toml'
    code = sim_main(['calibrate', *bags, '--free', 'bearing_radial_scale=0.2:2',
                     '--free', 'modal_damping=0.02:0.2', '--iterations', '1', '--out', str(out),
                     '--json'])
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    p = report['parameters']
    assert abs(p['bearing_radial_scale']['value'] / TRUE_BEARING_SCALE - 1.0) < 0.10
    assert abs(p['modal_damping']['value'] / TRUE_DAMPING - 1.0) < 0.10
    assert not p['bearing_radial_scale']['at_bound']
    lo, hi = p['modal_damping']['ci95']
    assert lo < p['modal_damping']['value'] < hi
    assert report['residual_rms_log']['harmonics']['after'] < \
        report['residual_rms_log']['harmonics']['before']
    # the written file is a rig file the twin reads
    rig = load_rig_model(out)
    assert math.isclose(rig.modal_damping, p['modal_damping']['value'], rel_tol=1e-5)


@pytest.mark.parametrize(('bags', 'message'), [
    (('7_30', 'pitted'), 'diagnosed "fault"'),
    (('7_30', 'pair_a'), 'different gear pairs'),
    (('short',), 'no TE features'),
])
def test_refused_bags_exit_2_with_one_line(measured, capsys, bags, message):
    code = sim_main(['calibrate', *(str(measured[b]) for b in bags),
                     '--free', 'modal_damping', '--iterations', '0',
                     '--out', str(measured['tmp'] / 'refused.toml')])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert message in err[-1] and err[-1].startswith('gear-twin-sim calibrate: error:')
    assert not (measured['tmp'] / 'refused.toml').exists()


def test_unknown_free_parameter_exits_2(measured, capsys):
    assert sim_main(['calibrate', str(measured['7_30']), '--free', 'stiffness=1:2']) == 2
    assert 'unknown parameter' in capsys.readouterr().err


def test_paper_refuses_a_rig_that_does_not_load(tmp_path, capsys):
    from gear_diagnostics.cli import main as diag_main

    bad = tmp_path / 'bad_rig.toml'
    bad.write_text('name = "no tables"\n')
    for config in ('no_such_rig', str(bad)):
        assert diag_main(['paper', '--config', config, '--out', str(tmp_path / 'p'),
                          '--json']) == 2
        err = capsys.readouterr().err
        assert err.startswith('gear-diagnostics paper: error: --config')
    assert not (tmp_path / 'p').exists()


def test_a_bag_of_another_gear_pair_than_the_model_is_refused(measured, capsys):
    # FZG A and FZG C share z 16/24, m_n 4.5 mm and a = 91.5 mm but differ in face width
    # (20 vs 14 mm) and profile shift (DIN ISO 14635-1): the tooth counts alone cannot tell
    out = measured['tmp'] / 'pair.toml'
    bag = str(measured['pair_a'])
    common = ['--free', 'bearing_radial_scale=0.2:2', '--iterations', '0', '--out', str(out)]
    for gear in ([], ['--gear-config', 'fzg_c']):
        assert sim_main(['calibrate', bag, *gear, *common]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and 'another gear pair' in err[0]
        assert 'b 20 mm' in err[0] and 'b 14 mm' in err[0] and 'fzg_c' in err[0]
        assert not out.exists()
    assert sim_main(['calibrate', bag, '--gear-config', 'fzg_a', '--config', 'fzg_rig_a',
                     *common]) == 0
    assert out.exists()


def test_the_same_bag_twice_is_refused(measured, capsys):
    bag = measured['7_30']
    twice = f'{bag.parent}/./{bag.name}'  # another spelling of the same path
    assert sim_main(['calibrate', str(bag), twice, '--free', 'modal_damping',
                     '--iterations', '0', '--out', str(measured['tmp'] / 'twice.toml')]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'given twice' in err[0]


def test_bounds_outside_a_parameters_valid_range_are_refused_before_the_run(measured, capsys):
    for free, valid in (('mesh_stiffness_scale=0.1:10', '0.2..5'),
                        ('mesh_stiffness_scale=0.5:6', '0.2..5'),
                        ('modal_damping=0.1:1', '0..1')):
        assert sim_main(['calibrate', str(measured['7_30']), '--free', free]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1, err  # refused when the options are read: no progress line
        assert free.split('=')[0] in err[0] and valid in err[0]


def test_a_factor_interval_is_checked_against_the_start_rigs_own_value(measured, capsys):
    # a start rig with [mesh] stiffness_scale = 2: a factor of 3 would write 6, beyond the
    # 0.2..5 the rig file accepts, so 0.5:3 is refused and 0.5:2.5 (up to 5) would be taken
    rig = measured['tmp'] / 'stiff.toml'
    doc = tomllib.loads(Path(str(file_path('fzg_rig'))).read_text())
    doc['mesh'] = {**doc.get('mesh', {}), 'stiffness_scale': 2.0}
    rig.write_text(rig_toml(doc))
    assert sim_main(['calibrate', str(measured['7_30']), '--config', str(rig), '--free',
                     'mesh_stiffness_scale=0.5:3', '--iterations', '0', '--out',
                     str(measured['tmp'] / 'never.toml')]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'stiffness_scale = 2' in err[0] and '1..6' in err[0]
    assert 'inside 0.1:2.5' in err[0]


def test_a_parameter_the_features_do_not_change_is_not_identified(measured, capsys):
    # at constant speed the drive and load disks turn at a steady speed: their inertia does
    # not enter the mesh-frequency response the harmonics measure
    out = measured['tmp'] / 'inertia.toml'
    assert sim_main(['calibrate', str(measured['7_30']), '--free', 'bearing_radial_scale=0.2:2',
                     '--free', 'drive_inertia_scale', '--iterations', '0', '--out', str(out),
                     '--json']) == 0
    report = json.loads(capsys.readouterr().out)
    p = report['parameters']
    assert p['drive_inertia_scale']['ci95'] is None
    assert not p['drive_inertia_scale']['identified']
    assert report['not_identified'] == ['drive_inertia_scale']
    assert any('drive_inertia_scale' in n and 'not identified' in n for n in report['notes'])
    lo, hi = p['bearing_radial_scale']['ci95']
    assert lo < p['bearing_radial_scale']['value'] < hi and hi / lo > 1.01


def test_identified_columns_of_the_jacobian():
    from gear_twin_validation.calibrate import identified

    jac = np.array([[1.0, 0.0, 2.0, 1e-9], [0.5, 0.0, -1.0, 0.0], [0.2, 0.0, 0.0, 0.0]])
    assert identified(jac).tolist() == [True, False, True, False]
    assert identified(np.zeros((3, 2))).tolist() == [False, False]


def test_a_pass_that_moves_a_value_by_more_than_5_percent_is_not_converged():
    from gear_twin_validation.calibrate import convergence

    params = {'modal_damping': {'identified': True}, 'bearing_radial_scale': {'identified': True}}
    converged, note = convergence(params, {'modal_damping': 0.0919, 'bearing_radial_scale': 0.5},
                                  {'modal_damping': 0.0200, 'bearing_radial_scale': 0.501})
    assert not converged and 'not converged' in note and 'modal_damping +359.5%' in note
    assert 'bearing_radial_scale' not in note
    assert math.isclose(params['modal_damping']['change_last_pass'], 0.0919 / 0.02 - 1,
                        rel_tol=1e-9)
    converged, note = convergence(params, {'modal_damping': 0.1, 'bearing_radial_scale': 0.5},
                                  {'modal_damping': 0.098, 'bearing_radial_scale': 0.51})
    assert converged and note is None


def test_text_report_prints_the_change_and_the_notes():
    from gear_twin_validation.calibrate_commands import _text

    report = {'rig_file': 'r.toml', 'start_rig': 'fzg_rig', 'features': 10,
              'parameters': {'modal_damping': {'value': 0.0919, 'ci95': [0.048, 0.176],
                                               'lo': 0.02, 'hi': 0.2, 'at_bound': False,
                                               'change_last_pass': 3.595}},
              'notes': ['not converged: the last correction pass moved modal_damping +359.5%'],
              'correlation': {'not_separable': [], 'threshold': 0.9},
              'before_is': 'surrogate', 'after_is': 'surrogate', 'residual_rms_log': {}}
    text = _text(report)
    assert 'change_last_pass +359.5%' in text and 'note: not converged' in text


def test_three_free_parameters_give_no_sobol_warning(measured, capsys, recwarn):
    out = measured['tmp'] / 'three.toml'
    assert sim_main(['calibrate', str(measured['7_30']), '--free', 'modal_damping=0.02:0.2',
                     '--free', 'pinion_shaft_diameter_scale', '--free', 'bearing_radial_scale',
                     '--iterations', '0', '--out', str(out)]) == 0
    assert not [w for w in recwarn if 'Sobol' in str(w.message)]
    assert 'Sobol' not in capsys.readouterr().err


def test_the_default_output_never_overwrites_an_earlier_calibration(tmp_path, monkeypatch):
    from gear_twin_validation.calibrate_commands import DEFAULT_OUT, default_out

    monkeypatch.chdir(tmp_path)
    assert default_out() == DEFAULT_OUT  # nothing there yet
    first = tmp_path / DEFAULT_OUT
    first.parent.mkdir(parents=True)
    first.write_text('# an earlier calibration\n')
    assert default_out() == str(Path(DEFAULT_OUT).with_name('rig-2.toml'))
    (first.parent / 'rig-2.toml').write_text('# and another\n')
    assert default_out() == str(Path(DEFAULT_OUT).with_name('rig-3.toml'))
    assert first.read_text() == '# an earlier calibration\n'


@pytest.mark.slow
def test_a_fit_the_time_domain_model_finds_worse_than_the_start_is_not_written(tmp_path, capsys):
    # the reference run-up was simulated with the default rig (modal damping 0.1): started
    # there, the time-domain model fits it to rounding, and a fit may only be taken if that
    # model finds it better; otherwise the start rig is written and the fit reported beside it
    bag = Path(__file__).resolve().parents[2] / 'bags' / 'fzg_c_ls7_runup_10_50hz_healthy'
    out = tmp_path / 'rig.toml'
    assert sim_main(['calibrate', str(bag), '--free', 'modal_damping=0.02:0.2', '--out',
                     str(out), '--json']) == 0
    report = json.loads(capsys.readouterr().out)
    rms = report['residual_rms_log']
    assert rms['tracks']['after'] <= rms['tracks']['before']
    damping = tomllib.loads(out.read_text())['dynamics']['modal_damping']
    assert damping == pytest.approx(0.1, rel=0.01)  # the truth, kept or found
    entry = report['parameters']['modal_damping']
    assert entry['value'] == pytest.approx(damping, rel=1e-9)
    if report['kept'] == 'start':
        assert 'fitted' in entry and any('written unchanged' in n for n in report['notes'])
