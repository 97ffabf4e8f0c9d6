"""The twin_sim node's scenario parameters and the simulation they give (pure, no rclpy).

One place for what the node (gear_twin_sim.node) and the graph's pre-start check
(gear_twin_bringup: ``gear-twin-sim graph --set``) do with the node's parameter values, so that
a value the twin cannot take is refused the same way by both.
"""

from __future__ import annotations

from pathlib import Path

from gear_msgs_py.errors import ConfigError
from gear_msgs_py.rig_config import parse_speed_profile
from gear_twin_sim.dynamics.errors import ModelError
from gear_twin_sim.encoder_imperfections import imperfections_from_json
from gear_twin_sim.scenario import (
    ScenarioError,
    default_scenario,
    load_scenario,
    with_overrides,
)
from gear_twin_sim.simulation import SOLVERS, Simulation, SimulationConfig
from gear_twin_sim.simulation import simulation_config as config_of_scenario
from gear_twin_sim.validation import check_scenario_speed

#: Parameters that override the scenario (file or default) when given, with their defaults
#: (which are the default scenario's values).
OVERRIDE_DEFAULTS: dict[str, object] = {
    'gear_file': '', 'rig_file': '', 'load_stage': 7, 'pinion_torque_nm': 0.0, 'speed_hz': 30.0,
    'pit': 'paper', 'encoder_imperfections': '', 'seed': 0, 'speed_profile': ''}
OVERRIDE_PARAMETERS = tuple(OVERRIDE_DEFAULTS)
#: Parameters of the simulation that are not part of the scenario (always applied).
SOLVER_DEFAULTS: dict[str, object] = {'solver': 'fast'}
SCENARIO_PARAMETERS = ('scenario_file', *OVERRIDE_PARAMETERS, *SOLVER_DEFAULTS)


def new_twin(values: dict[str, object], given: set[str] | None = None) -> Simulation:
    """Build the twin of these node parameter values (everything checked: files, values, model).

    Args:
        values: every scenario parameter's value.
        given: the override parameters that were given (None: all of them).

    Raises:
        ValueError: a value the simulator cannot take (its message says which and why).
    """
    return Simulation(simulation_config(values, given))


def simulation_config(values: dict[str, object], given: set[str] | None = None
                      ) -> SimulationConfig:
    """Build the simulation config from node parameter values.

    The scenario file (or the default scenario) with the given override parameters applied.

    Raises:
        ValueError: a value the simulator cannot take (unknown pit file, bad JSON, ...).
    """
    path = str(values.get('scenario_file', ''))
    base = load_scenario(path) if path else default_scenario()
    given = set(OVERRIDE_PARAMETERS) if given is None or not path else set(given)
    changes: dict[str, object] = {}
    if 'pit' in given:
        pit = str(values['pit'])
        if pit not in ('none', 'paper') and not Path(pit).is_file():
            raise ValueError(f"pit must be 'none', 'paper' or an existing TOML file, got "
                             f'{pit!r}')
        changes['pit'] = pit
    if 'encoder_imperfections' in given:
        changes['encoder_imperfections'] = imperfections_from_json(
            str(values['encoder_imperfections']))
    torque = float(values['pinion_torque_nm'])
    if 'pinion_torque_nm' in given and torque > 0:
        changes['pinion_torque_nm'] = torque
    elif 'load_stage' in given or 'pinion_torque_nm' in given:
        changes['load_stage'] = int(values['load_stage'])
    if 'speed_hz' in given:
        changes['pinion_speed_hz'] = float(values['speed_hz'])
    if 'speed_profile' in given:
        try:
            profile = parse_speed_profile(str(values.get('speed_profile', '')),
                                          'speed_profile')
        except ConfigError as exc:
            raise ScenarioError(str(exc)) from None
        if profile or 'speed_hz' not in given:
            changes['speed_profile'] = profile
    if 'seed' in given:
        changes['seed'] = int(values['seed'])
    for name, key in (('gear_file', 'gear_pair_file'), ('rig_file', 'rig_file')):
        if name in given and str(values[name]):
            changes[key] = str(values[name])
    solver = str(values.get('solver', SOLVER_DEFAULTS['solver']))
    if solver not in SOLVERS:
        raise ModelError(f'solver must be one of {", ".join(SOLVERS)}, got {solver!r}')
    scenario = with_overrides(base, **changes)
    check_scenario_speed(scenario)
    return config_of_scenario(scenario, solver=solver)


def check_start_values(values: dict[str, object]) -> None:
    """Refuse start-up values that contradict each other (as the simulate command does).

    A speed_hz other than its default beside a speed profile: the profile gives the speed, so
    one of the two would be ignored (at run time a set of both in one call is the way to
    replace a profile by a constant speed, and a set of speed_hz alone is refused).

    Raises:
        ScenarioError: naming both values.
    """
    profile = str(values.get('speed_profile', '')).strip()
    speed = values.get('speed_hz', OVERRIDE_DEFAULTS['speed_hz'])
    if profile and speed != OVERRIDE_DEFAULTS['speed_hz']:
        raise ScenarioError(f'speed_hz {speed} and speed_profile {profile!r} are both given: '
                            'the profile gives the speed; give one of them')


def given_at_start(values: dict[str, object]) -> set[str]:
    """The override parameters a node starting with these values takes as given.

    Those not at their default, so that a parameter file listing the defaults (like
    config/twin.yaml) leaves a scenario file's values alone.
    """
    return {n for n in OVERRIDE_PARAMETERS if values.get(n, OVERRIDE_DEFAULTS[n]) !=
            OVERRIDE_DEFAULTS[n]}
