"""The named uncertain rig parameters and how each one changes a rig file (docs/calibration.md).

Every parameter but ``modal_damping`` is a factor on entries of the rig TOML document
(data/fzg_rig.toml layout); ``modal_damping`` replaces ``[dynamics] modal_damping``. A factor
of 1 leaves the document unchanged, so the nominal point of a fit is the rig it starts from.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import tomli_w

from gear_msgs_py.rig_config import plain_json
from gear_twin_sim.dynamics.errors import ModelError


@dataclass(frozen=True)
class NamedParameter:
    """One named parameter.

    Attributes:
        name: its name on the command line and in reports.
        entries: the rig-file entries it changes (for the documentation and the report).
        default_bounds: search interval when ``--free NAME`` gives none.
        is_factor: True for a factor on the entries (nominal 1), False for an absolute value.
        valid_range: the values the rig file accepts (open at 0 and at infinity): a search
            interval must lie inside it.
    """

    name: str
    entries: str
    default_bounds: tuple[float, float]
    is_factor: bool = True
    valid_range: tuple[float, float] = (0.0, math.inf)


PARAMETERS: dict[str, NamedParameter] = {p.name: p for p in (
    NamedParameter('bearing_radial_scale', 'bearings[*].radial_n_per_m', (0.1, 10.0)),
    NamedParameter('pinion_shaft_diameter_scale',
                   'shafts[*] on the pinion shaft nodes: outer_diameter_m, inner_diameter_m',
                   (0.5, 2.5)),
    NamedParameter('gear_shaft_diameter_scale',
                   'shafts[*] on the gear shaft nodes: outer_diameter_m, inner_diameter_m',
                   (0.5, 2.0)),
    NamedParameter('drive_inertia_scale',
                   'disks[*] with mass_kg at the drive and load nodes ([torque]): mass_kg, '
                   'polar_inertia_kg_m2, diametral_inertia_kg_m2', (0.1, 10.0)),
    NamedParameter('mesh_stiffness_scale', '[mesh] stiffness_scale', (0.5, 2.0),
                   valid_range=(0.2, 5.0)),
    NamedParameter('modal_damping', '[dynamics] modal_damping', (0.01, 0.3), is_factor=False,
                   valid_range=(0.0, 1.0)),
    NamedParameter('loop_stiffness_scale',
                   'torsional_springs[*] joining the drive and load nodes: '
                   'stiffness_nm_per_rad', (0.1, 10.0)),
)}


def parameter(name: str) -> NamedParameter:
    """The named parameter ``name``.

    Raises:
        ModelError: no parameter has this name.
    """
    if name not in PARAMETERS:
        raise ModelError(f'unknown parameter {name!r}; known: {", ".join(PARAMETERS)}')
    return PARAMETERS[name]


def nominal_values(doc: Mapping[str, Any], names: list[str] | tuple[str, ...]) -> dict[str, float]:
    """The value of each named parameter in the rig document (1 for a factor)."""
    out = {}
    for name in names:
        p = parameter(name)
        out[name] = 1.0 if p.is_factor else float(doc['dynamics']['modal_damping'])
    return out


def _shaft_nodes(doc: Mapping[str, Any], shaft: str) -> set[int]:
    default = (1, 2, 3) if shaft == 'pinion' else (4, 5, 6)
    return {int(n) for n in doc.get('shaft_nodes', {}).get(shaft, default)}


def _check(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise ModelError(f'{name} must be a positive finite number, got {value!r}')
    return value


def apply_parameters(doc: Mapping[str, Any], values: Mapping[str, float]) -> dict[str, Any]:
    """A copy of the rig document with the named parameters applied.

    Args:
        doc: the parsed rig TOML (``RigModel.source``).
        values: parameter name -> factor (or the modal damping factor itself).

    Returns:
        The changed document (a normal rig document).

    Raises:
        ModelError: an unknown name, or a value that is not positive and finite.
    """
    out = copy.deepcopy(dict(doc))
    torque = out.get('torque', {})
    drive_nodes = {torque.get('drive_node'), torque.get('load_node')}
    for name, raw in values.items():
        parameter(name)
        value = _check(name, raw)
        if name == 'bearing_radial_scale':
            for bearing in out.get('bearings', []):
                bearing['radial_n_per_m'] = float(bearing['radial_n_per_m']) * value
        elif name in ('pinion_shaft_diameter_scale', 'gear_shaft_diameter_scale'):
            nodes = _shaft_nodes(out, name.split('_')[0])
            for shaft in out.get('shafts', []):
                if {shaft['node_i'], shaft['node_j']} <= nodes:
                    shaft['outer_diameter_m'] = float(shaft['outer_diameter_m']) * value
                    if 'inner_diameter_m' in shaft:
                        shaft['inner_diameter_m'] = float(shaft['inner_diameter_m']) * value
        elif name == 'drive_inertia_scale':
            for disk in out.get('disks', []):
                if disk.get('node') in drive_nodes and 'mass_kg' in disk:
                    for key in ('mass_kg', 'polar_inertia_kg_m2', 'diametral_inertia_kg_m2'):
                        disk[key] = float(disk[key]) * value
        elif name == 'mesh_stiffness_scale':
            mesh = dict(out.get('mesh', {}))
            mesh['stiffness_scale'] = float(mesh.get('stiffness_scale', 1.0)) * value
            out['mesh'] = mesh
        elif name == 'modal_damping':
            if value >= 1.0:
                raise ModelError(f'modal_damping must be in (0, 1), got {value}')
            out['dynamics'] = {**out.get('dynamics', {}), 'modal_damping': value}
        elif name == 'loop_stiffness_scale':
            for spring in out.get('torsional_springs', []):
                if {spring.get('node_a'), spring.get('node_b')} == drive_nodes:
                    spring['stiffness_nm_per_rad'] = float(spring['stiffness_nm_per_rad']) * value
    return out


def rig_toml(doc: Mapping[str, Any], header: str = '') -> str:
    """The TOML text of a rig document (written by tomli_w), after ``header`` as comment lines.

    Raises:
        ModelError: a value TOML cannot hold (None, an object).
    """
    lines = [f'# {line}' if line else '#' for line in header.splitlines()]
    try:
        body = tomli_w.dumps(plain_json(doc))
    except TypeError as exc:
        raise ModelError(f'cannot write the rig document as TOML: {exc}') from None
    return '\n'.join([*lines, body]) if lines else body
