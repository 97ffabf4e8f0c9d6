"""The twin node's scenario parameters checked before ``gear-twin-sim graph`` starts the graph.

A value twin_sim cannot take (a pit that is neither 'none', 'paper' nor a file, a speed
profile with time going backwards, a load stage out of range, a rig file that does not exist)
would end the node at start-up, after the other nodes were started and possibly after a short
``--duration`` stopped the graph first. The same checks as the node's own
(``gear_twin_sim.node_parameters``, then the scenario's files, faults and speed-profile ramps
read by ``scenario.resolve``), on the values the node will start with (its declared
defaults, the parameter file's ``twin_sim`` section, the ``--set`` overrides), refuses such a
graph before any process starts.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import yaml

from gear_msgs_py.errors import ConfigError
from gear_twin_bringup.graph import SIM, is_single_quoted
from gear_twin_sim.errors import GearTwinSimError
from gear_twin_sim.node_parameters import (
    OVERRIDE_DEFAULTS,
    SOLVER_DEFAULTS,
    check_start_values,
    given_at_start,
    simulation_config,
)
from gear_twin_sim.scenario import resolve

#: Declared defaults of the scenario parameters (scenario_file: '' as the node declares it).
DEFAULTS: dict[str, object] = {'scenario_file': '', **OVERRIDE_DEFAULTS, **SOLVER_DEFAULTS}
KINDS = {int: 'an integer', float: 'a number', str: 'a string'}


def parameter_value(name: str, text: object) -> object:
    """A ``--set`` value as rclpy gives it to the node (YAML), checked against the type.

    Raises:
        ValueError: a value of another type than the parameter's default.
    """
    default = DEFAULTS[name]
    if not isinstance(text, str):
        value = text
    elif isinstance(default, str):
        value = yaml.safe_load(text) if is_single_quoted(text) else text
    else:
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError:
            value = text
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if type(value) is not type(default):
        raise ValueError(f'{SIM.name}.{name} must be {KINDS[type(default)]}, got {text!r}')
    return value


def twin_start_values(params_file: Path | None, overrides: Mapping[str, object]
                      ) -> dict[str, object]:
    """The scenario parameters twin_sim starts with: defaults, parameter file, overrides."""
    values = dict(DEFAULTS)
    if params_file is not None:
        data = yaml.safe_load(Path(params_file).read_text()) or {}
        for section in ('/**', SIM.name, f'/{SIM.name}'):
            params = (data.get(section) or {}).get('ros__parameters') or {}
            values.update({k: parameter_value(k, v) for k, v in params.items()
                           if k in DEFAULTS})
    values.update({k: parameter_value(k, v) for k, v in overrides.items() if k in DEFAULTS})
    return values


def check_twin_start(params_file: Path | None, overrides: Mapping[str, object]) -> None:
    """Refuse a graph whose twin would not start with these parameters.

    Raises:
        ValueError: naming the parameter and the reason (as the node would have ended with).
    """
    try:
        values = twin_start_values(params_file, overrides)
        check_start_values(values)
        config = simulation_config(values, given_at_start(values))
        if config.scenario is not None:
            resolve(config.scenario)  # files read, faults applied, the profile's ramps
    except (GearTwinSimError, ConfigError, ValueError, OSError, yaml.YAMLError) as exc:
        raise ValueError(f'{SIM.name} would not start: {exc}') from None
