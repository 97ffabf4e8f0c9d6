"""The rig structure as data: a TOML file of shafts, gear bodies, bearings and the loop.

The packaged default is data/fzg_rig.toml (the FZG back-to-back rig, every value documented
there and in docs/dynamic_model.md). Layout (paper Fig. 1): pinion shaft nodes 1-3 with the
pinion at node 2, gear shaft nodes 4-6 with the gear at node 5; each node has an axial position
`z_m`, from which the beam lengths follow.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Any

from gear_twin_sim.dynamics.assembly import Assembly
from gear_twin_sim.dynamics.elements import (
    Bearing,
    Material,
    RigidDisk,
    TimoshenkoBeam,
    TorsionalSpring,
)
from gear_twin_sim.dynamics.errors import ModelError

DEFAULT_RIG_NAME = 'fzg_rig.toml'
N_NODES = 6
#: Accepted ``[mesh] stiffness_scale`` (a factor on the mesh cells' stiffness, default 1).
MESH_SCALE_RANGE = (0.2, 5.0)


@dataclass(frozen=True)
class RigModel:
    """The structure of the 36-DOF model and where the mesh, torques and encoders attach."""

    name: str
    beams: tuple[TimoshenkoBeam, ...]
    disks: tuple[RigidDisk, ...]
    bearings: tuple[Bearing, ...]
    springs: tuple[TorsionalSpring, ...]
    pinion_node: int
    gear_node: int
    drive_node: int
    load_node: int
    pinion_encoder_node: int
    gear_encoder_node: int
    pinion_shaft_nodes: tuple[int, ...]
    gear_shaft_nodes: tuple[int, ...]
    modal_damping: float
    time_step_s: float
    source: Mapping[str, Any]
    mesh_stiffness_scale: float = 1.0
    n_nodes: int = N_NODES

    def assembly(self) -> Assembly:
        """Return the assembled M and K_c."""
        return Assembly([*self.beams, *self.disks, *self.bearings, *self.springs],
                        self.n_nodes)

    def rigid(self, factor: float = 1e4) -> RigModel:
        """Return this rig with shafts and bearings ``factor`` times stiffer (consistency check).

        Shaft bending and axial stiffness and every bearing stiffness grow; shaft torsion and
        the loop stay, so the torque path is unchanged and the mesh is the only lateral
        compliance left.
        """
        beams = tuple(replace(b, stiffening=b.stiffening * factor) for b in self.beams)
        bearings = tuple(replace(b, radial_n_per_m=b.radial_n_per_m * factor,
                                 axial_n_per_m=b.axial_n_per_m * factor,
                                 tilt_nm_per_rad=b.tilt_nm_per_rad * factor)
                         for b in self.bearings)
        return replace(self, beams=beams, bearings=bearings, name=self.name + ' (rigid)')


def _table(doc: Mapping[str, Any], key: str, origin: str) -> Mapping[str, Any]:
    value = doc.get(key)
    if not isinstance(value, Mapping):
        raise ModelError(f'{origin}: missing table [{key}]')
    return value


def _num(table: Mapping[str, Any], key: str, origin: str) -> float:
    if key not in table:
        raise ModelError(f'{origin}: missing value {key}')
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ModelError(f'{origin}: {key} must be a finite number, got {value!r}')
    return float(value)


def _node(table: Mapping[str, Any], key: str, origin: str, n_nodes: int = N_NODES) -> int:
    value = table.get(key)
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= n_nodes:
        raise ModelError(f'{origin}: {key} must be a node number 1..{n_nodes}, got {value!r}')
    return int(value)


def packaged_rig_name(path: str | Path) -> str | None:
    """The packaged file a bare name stands for (``fzg_rig_a`` -> ``fzg_rig_a.toml``), or None.

    A name without a directory separator and without the ``.toml`` suffix is a packaged rig
    name; anything else is a path.
    """
    text = str(path)
    if not text or '/' in text or '\\' in text or text.endswith('.toml'):
        return None
    return f'{text}.toml'


def _read(path: str | Path | None) -> tuple[dict[str, Any], str]:
    try:
        packaged = DEFAULT_RIG_NAME if path is None else packaged_rig_name(path)
        if packaged is not None:
            data = resources.files('gear_twin_sim.data').joinpath(packaged)
            if not data.is_file():
                raise ModelError(f'no packaged rig named {path!r} (data/{packaged} does not '
                                 f'exist); give a packaged name or a path to a rig TOML file')
            return tomllib.loads(data.read_text()), packaged
        return tomllib.loads(Path(path).read_text()), str(path)
    except OSError as exc:
        raise ModelError(f'cannot read rig file {path}: {exc.strerror}') from None
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f'rig file {path or DEFAULT_RIG_NAME} is not valid TOML: {exc}') from None


def load_rig_model(path: str | Path | None = None) -> RigModel:
    """Load and validate a rig structure file (None = the packaged FZG rig).

    Args:
        path: TOML file, a packaged rig name (``fzg_rig_paper_emulation``: data/<name>.toml),
            or None for data/fzg_rig.toml.

    Returns:
        The rig model.

    Raises:
        ModelError: the file cannot be read, or a value is missing or out of range.
    """
    doc, origin = _read(path)
    return rig_model_from_dict(doc, origin)


def rig_model_from_dict(doc: Mapping[str, Any], origin: str = 'rig') -> RigModel:
    """Build a rig model from the parsed TOML document (see data/fzg_rig.toml).

    Raises:
        ModelError: a value is missing or out of range.
    """
    mat_t = _table(doc, 'material', origin)
    material = Material(_num(mat_t, 'young_pa', origin), _num(mat_t, 'poisson', origin),
                        _num(mat_t, 'density_kg_m3', origin))
    nodes_t = _table(doc, 'nodes', origin)
    z = nodes_t.get('z_m')
    if not isinstance(z, list) or len(z) < 2:
        raise ModelError(f'{origin}: [nodes] z_m must list the axial position of every node '
                         f'(at least 2)')
    n_nodes = len(z)

    def pick(table: Mapping[str, Any], key: str, where: str) -> int:
        return _node(table, key, where, n_nodes)

    beams = []
    for i, b in enumerate(doc.get('shafts', [])):
        where = f'{origin} shafts[{i}]'
        ni, nj = pick(b, 'node_i', where), pick(b, 'node_j', where)
        length = abs(float(z[nj - 1]) - float(z[ni - 1]))
        beams.append(TimoshenkoBeam(str(b.get('name', f'shaft{i}')), ni, nj, length,
                                    _num(b, 'outer_diameter_m', where),
                                    float(b.get('inner_diameter_m', 0.0)), material))
    disks = []
    for i, d in enumerate(doc.get('disks', [])):
        where = f'{origin} disks[{i}]'
        name = str(d.get('name', f'disk{i}'))
        node = pick(d, 'node', where)
        if 'outer_diameter_m' in d:
            disks.append(RigidDisk.cylinder(name, node, _num(d, 'outer_diameter_m', where),
                                            float(d.get('inner_diameter_m', 0.0)),
                                            _num(d, 'width_m', where), material.density_kg_m3))
        else:
            disks.append(RigidDisk(name, node, _num(d, 'mass_kg', where),
                                   _num(d, 'polar_inertia_kg_m2', where),
                                   _num(d, 'diametral_inertia_kg_m2', where)))
    bearings = [
        Bearing(str(b.get('name', f'bearing{i}')), pick(b, 'node', f'{origin} bearings[{i}]'),
                _num(b, 'radial_n_per_m', origin), _num(b, 'axial_n_per_m', origin),
                float(b.get('tilt_nm_per_rad', 0.0)))
        for i, b in enumerate(doc.get('bearings', []))
    ]
    springs = []
    for i, s in enumerate(doc.get('torsional_springs', [])):
        where = f'{origin} torsional_springs[{i}]'
        node_b = s.get('node_b')
        springs.append(TorsionalSpring(
            str(s.get('name', f'spring{i}')), pick(s, 'node_a', where),
            _num(s, 'stiffness_nm_per_rad', where),
            None if node_b is None else pick(s, 'node_b', where), float(s.get('ratio', 1.0))))
    mesh_t = _table(doc, 'mesh', origin)
    load_t = _table(doc, 'torque', origin)
    enc_t = _table(doc, 'encoders', origin)
    dyn_t = _table(doc, 'dynamics', origin)
    zeta = _num(dyn_t, 'modal_damping', origin)
    if not 0.0 <= zeta < 1.0:
        raise ModelError(f'{origin}: modal_damping must be in [0, 1), got {zeta}')
    dt = _num(dyn_t, 'time_step_s', origin)
    if not 0.0 < dt < 1e-3:
        raise ModelError(f'{origin}: time_step_s must be in (0, 1e-3) s, got {dt}')
    shafts_t = _table(doc, 'shaft_nodes', origin)
    mesh_scale = _num(mesh_t, 'stiffness_scale', origin) if 'stiffness_scale' in mesh_t else 1.0
    if not MESH_SCALE_RANGE[0] <= mesh_scale <= MESH_SCALE_RANGE[1]:
        raise ModelError(f'{origin}: [mesh] stiffness_scale must be in {MESH_SCALE_RANGE[0]:g}..'
                         f'{MESH_SCALE_RANGE[1]:g}, got {mesh_scale}')
    return RigModel(
        name=str(doc.get('name', origin)), beams=tuple(beams), disks=tuple(disks),
        bearings=tuple(bearings), springs=tuple(springs),
        pinion_node=pick(mesh_t, 'pinion_node', origin),
        gear_node=pick(mesh_t, 'gear_node', origin),
        drive_node=pick(load_t, 'drive_node', origin),
        load_node=pick(load_t, 'load_node', origin),
        pinion_encoder_node=pick(enc_t, 'pinion_node', origin),
        gear_encoder_node=pick(enc_t, 'gear_node', origin),
        pinion_shaft_nodes=tuple(int(n) for n in shafts_t.get('pinion', (1, 2, 3))),
        gear_shaft_nodes=tuple(int(n) for n in shafts_t.get('gear', (4, 5, 6))),
        modal_damping=zeta, time_step_s=dt, source=dict(doc), mesh_stiffness_scale=mesh_scale,
        n_nodes=n_nodes,
    )
