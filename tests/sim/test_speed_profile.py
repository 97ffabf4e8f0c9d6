"""Speed profiles: the scenario field, its checks, the text form, the rig config and the motion."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from gear_msgs_py.errors import ConfigError
from gear_msgs_py.rig_config import (
    OperatingPoint,
    RigConfig,
    nominal_speed_range_hz,
    parse_speed_profile,
    profile_speed_hz,
)
from gear_msgs_py.rigid_motion import RigidMotion
from gear_twin_sim.cli import main as sim_main
from gear_twin_sim.scenario import (
    ScenarioError,
    healthy_scenario,
    parse_scenario,
    scenario_to_toml,
    with_overrides,
)


def _scenario(profile: str):
    return parse_scenario(f'[operating_point]\nload_stage = 7\nspeed_profile = {profile}\n',
                          's.toml')


def test_a_profile_sets_the_speed_at_t0_and_survives_the_toml_round_trip():
    scenario = _scenario('[[0, 10], [5, 50]]')
    op = scenario.operating_point
    assert op.speed_profile == ((0.0, 10.0), (5.0, 50.0))
    assert op.pinion_speed_hz == 10.0  # the file's (default 30 Hz) speed is replaced
    again = parse_scenario(scenario_to_toml(scenario), 'again.toml')
    assert again.operating_point == op
    assert 'speed_profile' not in scenario_to_toml(healthy_scenario())


@pytest.mark.parametrize(('profile', 'words'), [
    ('[[0, 10], [5, 50], [4, 20]]', 'times must increase strictly'),
    ('[[0, 10], [5, 50], [5, 20]]', 'times must increase strictly'),
    ('[[1, 10], [5, 50]]', 'must start at t = 0'),
    ('[[0, 10], [5, 150]]', 'point 1: speed must be in 0.5..100 Hz, got 150'),
    ('[[0, 10], [5, 100.00001]]', 'must be in 0.5..100 Hz, got 100.00001'),
    ('[[0, 0.1], [5, 50]]', 'must be in 0.5..100 Hz'),
    ('[[0, 10]]', 'at least 2 points'),
    ('[[0, "fast"], [5, 50]]', 'point 0: pinion_speed_hz must be a number'),
    ('[[0, 10, 3], [5, 50]]', 'must be a pair'),
    ('"0:10,5:50"', 'must be a list'),
])
def test_a_bad_profile_is_refused_naming_the_key_and_line(profile, words):
    with pytest.raises(ScenarioError) as err:
        _scenario(profile)
    message = str(err.value)
    assert message.startswith('s.toml: line 3: [operating_point] speed_profile')
    assert words in message


def test_scenario_check_reports_a_bad_profile_in_one_line(tmp_path, capsys):
    path = tmp_path / 'run_up.toml'
    path.write_text('[operating_point]\nspeed_profile = [[0, 10], [2, 50], [1, 60]]\n')
    assert sim_main(['scenario', '--check', str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and 'times must increase strictly' in err
    path.write_text('[operating_point]\nspeed_profile = [[0, 10], [5, 50]]\n')
    assert sim_main(['scenario', '--check', str(path)]) == 0
    assert 'speed_profile = [[0.0, 10.0], [5.0, 50.0]]' in capsys.readouterr().out


def test_the_timer_check_uses_the_profiles_highest_speed():
    # 100 counts between two edges at 100 Hz x 2500 lines needs a 25 MHz timer
    text = ('[operating_point]\nspeed_profile = [[0, 10], [1, 100]]\n'
            '[timer]\nfrequency_hz = 20e6\n')
    with pytest.raises(ScenarioError, match='at 100 Hz x 2500 lines'):
        parse_scenario(text, 's.toml')


@pytest.mark.parametrize('text', ['0:10,x', '0:10,5', '0:10,5:50:3', '1:10,5:50', '0:10,5:500',
                                  '0:10,0:20', 'fast'])
def test_the_speed_profile_flag_refuses_bad_text_with_exit_2(text, tmp_path, capsys):
    code = sim_main(['simulate', '--speed-profile', text, '--duration', '0.01',
                     '--no-progress', '--out', str(tmp_path / 'r')])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and '--speed-profile' in err
    assert not (tmp_path / 'r').exists()


def test_the_text_form():
    assert parse_speed_profile('0:10, 6:50') == ((0.0, 10.0), (6.0, 50.0))
    assert parse_speed_profile('') == ()
    with pytest.raises(ConfigError, match='speed_profile must be T:F pairs'):
        parse_speed_profile('0-10')


def test_the_node_parameter_is_checked_like_the_others():
    from gear_twin_sim.node_parameters import OVERRIDE_DEFAULTS, simulation_config

    values = {'scenario_file': '', **OVERRIDE_DEFAULTS, 'speed_profile': '0:20,2:40'}
    op = simulation_config(values).scenario.operating_point
    assert op.speed_profile == ((0.0, 20.0), (2.0, 40.0)) and op.pinion_speed_hz == 20.0
    with pytest.raises(ScenarioError, match='speed_profile times must increase'):
        simulation_config({**values, 'speed_profile': '0:20,2:40,1:30'})
    with pytest.raises(ScenarioError, match=r'0\.5\.\.100 Hz'):
        simulation_config({**values, 'speed_profile': '0:20,2:400'})


def test_the_rig_config_carries_the_profile_and_old_configs_decode_without_one():
    profile = ((0.0, 10.0), (5.0, 50.0))
    config = RigConfig.fzg_default(operating_point=OperatingPoint(10.0, 7, 183.35, profile))
    back = RigConfig.from_json(config.to_json())
    assert back.operating_point.speed_profile == profile
    assert nominal_speed_range_hz(back.operating_point) == (10.0, 50.0)
    plain = RigConfig.fzg_default()
    assert 'speed_profile' not in plain.to_json()  # the wire form of before
    assert RigConfig.from_json(plain.to_json()).operating_point.speed_profile == ()
    assert nominal_speed_range_hz(plain.operating_point) == (30.0, 30.0)
    # linear between the points, held at both ends
    assert np.allclose(profile_speed_hz(profile, [-1.0, 0.0, 2.5, 5.0, 9.0]),
                       [10.0, 10.0, 30.0, 50.0, 50.0])
    with pytest.raises(ConfigError, match='must start at t = 0'):
        OperatingPoint(10.0, 7, 183.35, ((1.0, 10.0), (5.0, 50.0)))


def test_the_rigid_angle_is_the_integral_of_the_profile_and_its_inverse_the_time():
    profile = ((0.0, 10.0), (0.3, 50.0), (0.5, 50.0), (0.9, 20.0))
    motion = RigidMotion(profile, 10.0)

    def omega(t: float) -> float:
        return 2.0 * math.pi * float(np.interp(t, *zip(*profile, strict=True)))

    times = np.array([0.0, 0.1, 0.3, 0.42, 0.5, 0.77, 0.9, 1.4])
    exact = [quad(omega, 0.0, t, points=[0.3, 0.5, 0.9], limit=200)[0] for t in times]
    assert np.allclose(motion.angle(times), exact, rtol=1e-12, atol=1e-12)
    assert np.allclose(motion.speed(times), [omega(t) for t in times], rtol=1e-12)
    assert np.allclose(motion.time_of_angle(motion.angle(times)), times, atol=1e-12)
    # mean acceleration across the breakpoint at 0.3 s: the change of speed over the interval
    assert motion.mean_accel(0.29, 0.31) == pytest.approx((omega(0.31) - omega(0.29)) / 0.02)
    assert motion.accel(1.4) == 0.0  # held after the last point
    # the per-step form: angle and speed at the step ends, the change of speed over each step
    ends = np.array([0.3, 0.31, 0.5, 0.91, 1.4])
    angle, speed, accel = motion.steps(ends, 0.02)
    assert np.allclose(angle, [quad(omega, 0.0, t, points=[0.3, 0.5, 0.9], limit=200)[0]
                               for t in ends], rtol=1e-12, atol=1e-12)
    assert np.allclose(speed, [omega(t) for t in ends], rtol=1e-12)
    assert np.allclose(accel, [(omega(t) - omega(t - 0.02)) / 0.02 for t in ends], rtol=1e-9)


def test_a_speed_override_replaces_the_profile_and_a_profile_the_speed():
    run_up = with_overrides(healthy_scenario(), speed_profile=((0, 10), (5, 50)))
    assert run_up.operating_point.pinion_speed_hz == 10.0
    steady = with_overrides(run_up, pinion_speed_hz=35.0)
    assert steady.operating_point.speed_profile == ()
    assert steady.operating_point.pinion_speed_hz == 35.0


def test_twin_sim_node_refuses_a_bad_profile_at_start_up_in_one_line(ros_env):
    import subprocess

    from gear_twin_bringup.graph import SIM, node_command

    done = subprocess.run(node_command(SIM, None, parameters={'speed_profile': '0:10,2:150'}),
                          env=ros_env, capture_output=True, text=True, timeout=240)
    assert done.returncode == 2, done.stderr[-2000:]
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in done.stderr, done.stderr[-2000:]
    assert 'speed_profile point 1: speed must be in 0.5..100 Hz, got 150' in lines[0]


def test_the_node_solver_parameter_reaches_the_simulation_and_is_checked():
    from gear_twin_sim.dynamics.errors import ModelError
    from gear_twin_sim.node_parameters import OVERRIDE_DEFAULTS, simulation_config

    values = {'scenario_file': '', **OVERRIDE_DEFAULTS, 'speed_profile': '0:20,2:40'}
    assert simulation_config(values).solver == 'fast'
    assert simulation_config({**values, 'solver': 'reference'}).solver == 'reference'
    with pytest.raises(ModelError, match="solver must be one of fast, reference, got 'slow'"):
        simulation_config({**values, 'solver': 'slow'})


def test_a_ramp_too_steep_for_the_mesh_is_refused_with_the_shortest_ramp(tmp_path, capsys):
    import tomllib
    from importlib import resources

    from gear_twin_sim.scenario import resolve

    rig = tomllib.loads(resources.files('gear_twin_sim.data').joinpath('fzg_rig.toml')
                        .read_text())
    # J referred to the pinion: disks and shaft segments, the gear shaft's over (24/16)^2
    rho = rig['material']['density_kg_m3']
    z = rig['nodes']['z_m']
    gear_nodes = set(rig['shaft_nodes']['gear'])
    inertia = 0.0
    for disk in rig['disks']:
        polar = disk.get('polar_inertia_kg_m2')
        if polar is None:
            polar = rho * math.pi * disk['width_m'] * (
                disk['outer_diameter_m'] ** 4 - disk.get('inner_diameter_m', 0.0) ** 4) / 32
        inertia += polar / (1.5**2 if disk['node'] in gear_nodes else 1.0)
    for shaft in rig['shafts']:
        length = abs(z[shaft['node_j'] - 1] - z[shaft['node_i'] - 1])
        polar = rho * math.pi * shaft['outer_diameter_m'] ** 4 / 32 * length
        inertia += polar / (1.5**2 if shaft['node_i'] in gear_nodes else 1.0)
    # half the stage-7 pinion torque (paper Table 2) may go to accelerating the rig
    shortest = 2.0 * math.pi * 40.0 / (0.5 * 183.35 / inertia)  # s, for 10 -> 50 Hz
    steep = with_overrides(healthy_scenario(), speed_profile=((0, 10), (0.9 * shortest, 50)))
    with pytest.raises(ScenarioError) as err:
        resolve(steep)
    assert f'ramp over at least {shortest:.3g} s' in str(err.value)
    assert str(err.value).startswith('[operating_point] speed_profile: point 1: 10 -> 50 Hz')
    resolve(with_overrides(healthy_scenario(), speed_profile=((0, 10), (1.1 * shortest, 50))))
    # a step in the profile, the same on the command line
    capsys.readouterr()
    assert sim_main(['simulate', '--speed-profile', '0:10,1e-9:50', '--duration', '0.01',
                     '--no-progress', '--out', str(tmp_path / 'r')]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and 'the mesh could unload' in err



def test_twin_sim_node_refuses_a_coast_down_below_what_its_encoders_follow_at_that_load(
        ros_env):
    import subprocess

    from gear_twin_bringup.graph import SIM, node_command

    # a coast-down to 0.5 Hz at stage 7: the shafts' vibration would turn a shaft backwards
    # near the end (below ~1.2 Hz), which the single-channel encoder model refuses
    parameters = {'speed_profile': '0:30,1:0.5', 'pit': 'none', 'real_time': 'false',
                  'duration_s': '2.0', 'exit_when_done': 'true'}
    done = subprocess.run(node_command(SIM, None, parameters=parameters), env=ros_env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 2, done.stderr[-2000:]
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in done.stderr, done.stderr[-2000:]
    assert 'the lowest pinion speed 0.5 Hz is below what the twin can run at 183.35 N m' \
        in lines[0]


def test_the_lowest_speed_the_node_takes_scales_with_the_load():
    from gear_twin_sim.node_parameters import OVERRIDE_DEFAULTS, simulation_config

    values = {'scenario_file': '', **OVERRIDE_DEFAULTS, 'pit': 'none'}
    with pytest.raises(ScenarioError, match='speed_hz 1 Hz is below'):
        simulation_config({**values, 'speed_hz': 1.0})  # stage 7
    assert simulation_config({**values, 'speed_hz': 1.0, 'load_stage': 4}).scenario
    with pytest.raises(ScenarioError, match=r'at 372\.7 N m'):
        simulation_config({**values, 'speed_hz': 2.0, 'load_stage': 10})


def test_simulate_refuses_that_speed_before_it_simulates(tmp_path, capsys):
    from gear_twin_sim.cli import main

    # the same floor as the node's (1.3 Hz x T / 183.35 N m), not a failure 0.87 s into the run
    out = tmp_path / 'slow'
    assert main(['simulate', '--speed-profile', '0:5,1:0.5', '--duration', '1.2',
                 '--out', str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [err[-1]] and 'the lowest pinion speed 0.5 Hz is below' in err[-1]
    assert not out.exists()
    assert main(['simulate', '--speed-hz', '1', '--duration', '0.1', '--out', str(out)]) == 2
    assert '--speed-hz 1 Hz is below' in capsys.readouterr().err
