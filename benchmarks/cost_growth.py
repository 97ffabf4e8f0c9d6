"""Cost growth of the twin's solver: cost per step against mesh, DOF count, duration and faults.

Usage: .venv/bin/python benchmarks/cost_growth.py [--repeats 3] [--quick]
Prints one JSON object. Every case is a fresh `Simulation` of the default FZG C case (load
stage 7, 30 Hz, packaged rig and gear) built through the public scenario API, with one thing
changed:

- ``cells_per_line``: the gear file's ``[mesh] cells_per_line`` (cells across the face width
  per contact line), in a temporary copy of the packaged fzg_c.toml;
- ``dof``: the packaged 6-node rig (36 DOF) against variants whose shaft segments are split
  into more Timoshenko elements (8, 10 and 12 nodes: 48, 60 and 72 DOF), same masses, bearings,
  loop and mesh nodes, written to temporary rig files;
- ``duration``: 0.1, 0.2, 0.4 and 0.8 s simulated in one ``advance`` call (should be linear);
- ``faults``: 0, 1, 2 and 4 paper pits on pinion teeth spread round the wheel.

Each case is timed as the best of ``--repeats`` fresh runs after construction (construction,
compilation and the quasi-static start are not counted): CPU seconds of this process per step
(``cpu_us_per_step``, what one core costs, less disturbed by other jobs on a shared machine)
and wall seconds per step. The solver measured is whatever `Simulation` uses by default; its
name is in the JSON (``--solver`` times others: `SimulationConfig.solver`).
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import tempfile
import time
import tomllib
from collections.abc import Callable
from dataclasses import fields, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from gear_twin_sim.calibration.parameters import rig_toml
from gear_twin_sim.dynamics import rig_model
from gear_twin_sim.faults.pit import PitFault, preset_pit
from gear_twin_sim.scenario import Scenario
from gear_twin_sim.simulation import Simulation, SimulationConfig, simulation_config

CELLS_PER_LINE = (8, 12, 16, 24, 32, 48)
#: beam elements per (drive-side, free-side) segment of each shaft: 6, 8, 10 and 12 nodes
SHAFT_ELEMENTS = ((1, 1), (2, 1), (2, 2), (2, 3))
DURATIONS_S = (0.1, 0.2, 0.4, 0.8)
PIT_COUNTS = (0, 1, 2, 4)
TIMED_S = 0.1
WARM_S = 0.005


def _packaged_text(name: str) -> str:
    return resources.files('gear_twin_sim').joinpath('data', name).read_text()


def refined_rig(elements: tuple[int, int]) -> dict[str, Any]:
    """The packaged rig with each shaft's drive- and free-side segment split into elements.

    The six original nodes keep their numbers (disks, bearings, springs, torque, mesh and
    encoders stay where they are); the added beam nodes are numbered 7 onwards. Beam mass is
    distributed by the elements themselves, so the added nodes carry no lumped mass.
    """
    doc = tomllib.loads(_packaged_text('fzg_rig.toml'))
    z = list(doc['nodes']['z_m'])
    diameters = {frozenset((s['node_i'], s['node_j'])): s['outer_diameter_m']
                 for s in doc['shafts']}
    shaft_nodes: dict[str, list[int]] = {}
    shafts: list[dict[str, Any]] = []
    for shaft in ('pinion', 'gear'):
        old = doc['shaft_nodes'][shaft]
        ids = [old[0]]
        for side, (a, b) in enumerate(itertools.pairwise(old)):
            count = elements[min(side, 1)]
            chain = [a]
            for k in range(1, count):
                z.append(round(z[a - 1] + (z[b - 1] - z[a - 1]) * k / count, 12))
                chain.append(len(z))
            chain.append(b)
            ids.extend(chain[1:])
            shafts.extend({'name': f'{shaft} shaft element {i}-{j}', 'node_i': i, 'node_j': j,
                           'outer_diameter_m': diameters[frozenset((a, b))]}
                          for i, j in itertools.pairwise(chain))
        shaft_nodes[shaft] = ids
    doc['nodes']['z_m'] = z
    doc['shaft_nodes'] = shaft_nodes
    doc['shafts'] = shafts
    doc['name'] = f"{doc['name']} ({len(z)} nodes)"
    return doc


def _gear_file(directory: Path, cells: int) -> str:
    text = _packaged_text('fzg_c.toml')
    doc = tomllib.loads(text)
    old = doc['mesh']['cells_per_line']
    text = text.replace(f'cells_per_line = {old}', f'cells_per_line = {cells}')
    if tomllib.loads(text)['mesh']['cells_per_line'] != cells:
        raise RuntimeError('could not set cells_per_line in a copy of fzg_c.toml')
    path = directory / f'fzg_c_{cells}_cells.toml'
    path.write_text(text)
    return str(path)


def _rig_file(directory: Path, elements: tuple[int, int]) -> str | None:
    doc = refined_rig(elements)
    nodes = len(doc['nodes']['z_m'])
    if _rig_nodes_fixed():
        # the rig loader still holds a fixed node count: set it in this process only
        rig_model.N_NODES = nodes
    if elements == (1, 1):
        return None
    path = directory / f'fzg_rig_{nodes}_nodes.toml'
    path.write_text(rig_toml(doc))
    return str(path)


def _rig_nodes_fixed() -> bool:
    return not hasattr(rig_model.RigModel, 'n_nodes') and 'n_nodes' not in getattr(
        rig_model.RigModel, '__dataclass_fields__', {})


def _scenario(gear: str | None = None, rig: str | None = None, pits: int = 0) -> Scenario:
    if rig is None and _rig_nodes_fixed():
        rig_model.N_NODES = 6
    base = Scenario()
    teeth = [round(i * 16 / max(pits, 1)) for i in range(pits)]
    faults = tuple(PitFault(wheel='pinion', tooth=t, pit=preset_pit('paper', 'pinion', t),
                            preset='paper') for t in teeth)
    changes: dict[str, Any] = {'faults': faults}
    if gear is not None:
        changes['gear_pair_file'] = gear
    if rig is not None:
        changes['rig_file'] = rig
    return replace(base, **changes)


def _solver_options(solver: str | None) -> dict[str, Any]:
    """``simulation_config`` keywords of a solver name (None: the default solver)."""
    if solver is None:
        return {}
    if 'solver' not in {f.name for f in fields(SimulationConfig)}:
        raise SystemExit('this Simulation has one solver only: leave out --solver')
    return {'solver': solver}


def time_case(make: Callable[[], Scenario], duration_s: float, repeats: int,
              solver: str | None = None) -> dict[str, Any]:
    """Best of ``repeats`` fresh runs of ``duration_s`` (construction not counted)."""
    best_cpu = best_wall = math.inf
    steps = 0
    sim = None
    for _ in range(repeats):
        sim = Simulation(simulation_config(make(), **_solver_options(solver)))
        sim.advance(WARM_S)
        before = sim.step_count
        wall0, cpu0 = time.perf_counter(), time.process_time()
        sim.advance(duration_s)
        wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
        steps = sim.step_count - before
        best_cpu, best_wall = min(best_cpu, cpu), min(best_wall, wall)
    assert sim is not None
    return {
        'steps': steps,
        'dof': int(sim.system.assembly.n_dofs),
        'cells_per_line': int(sim.gear_config.mesh.cells_per_line),
        'pits': len(sim.pits),
        'cpu_us_per_step': best_cpu / steps * 1e6,
        'wall_us_per_step': best_wall / steps * 1e6,
        'cpu_s': best_cpu,
        'real_time_factor_cpu': sim.dt_s * steps / best_cpu,
        'solver': str(getattr(sim.config, 'solver', 'reference (newmark.run_steps)')),
    }


def _ratio(rows: list[dict[str, Any]], key: str = 'cpu_us_per_step') -> list[float]:
    return [r[key] / rows[0][key] for r in rows]


def axes(args: argparse.Namespace, tmp: Path, solver: str | None) -> dict[str, Any]:
    """Every axis of one solver."""
    cells = (8, 24, 48) if args.quick else CELLS_PER_LINE
    splits = (SHAFT_ELEMENTS[0], SHAFT_ELEMENTS[-1]) if args.quick else SHAFT_ELEMENTS
    pits = (0, 4) if args.quick else PIT_COUNTS
    durations = (0.1, 0.4) if args.quick else DURATIONS_S
    reps = args.repeats
    out: dict[str, Any] = {}
    rows = [time_case(lambda c=c: _scenario(gear=_gear_file(tmp, c)), TIMED_S, reps, solver)
            for c in cells]
    out['cells_per_line'] = {'rows': rows, 'cost_ratio_to_first': _ratio(rows)}
    rows = [time_case(lambda e=e: _scenario(rig=_rig_file(tmp, e)), TIMED_S, reps, solver)
            for e in splits]
    out['dof'] = {'rows': rows, 'cost_ratio_to_first': _ratio(rows),
                  'rig_loader_widened_in_process': _rig_nodes_fixed()}
    rows = [time_case(_scenario, d, reps, solver) for d in durations]
    totals = [r['cpu_s'] for r in rows]
    out['duration'] = {
        'rows': [{'duration_s': d, **r} for d, r in zip(durations, rows, strict=True)],
        # linear growth: cpu seconds per simulated second constant
        'cpu_s_per_simulated_s': [t / d for t, d in zip(totals, durations, strict=True)],
        'linearity_max_deviation': max(abs(t / d / (totals[0] / durations[0]) - 1.0)
                                       for t, d in zip(totals, durations, strict=True)),
        # cost = fixed + per_simulated_s * duration (least squares over the durations)
        'fit': dict(zip(('cpu_s_per_simulated_s', 'fixed_cpu_s'),
                        (float(c) for c in np.polyfit(durations, totals, 1)), strict=True)),
    }
    rows = [time_case(lambda n=n: _scenario(pits=n), TIMED_S, reps, solver) for n in pits]
    out['faults'] = {'rows': rows, 'cost_ratio_to_first': _ratio(rows)}
    return out


def main() -> None:
    """Run every axis (per solver) and print the JSON object."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeats', type=int, default=3, help='fresh runs per case (best of)')
    parser.add_argument('--quick', action='store_true',
                        help='fewer cases (8/24/48 cells, 36/72 DOF, 0/4 pits, 0.1/0.4 s)')
    parser.add_argument('--solver', action='append', default=None,
                        help="solver to time (repeatable, e.g. --solver fast --solver "
                             "reference; default: Simulation's default solver)")
    args = parser.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix='cost_growth_'))
    result: dict[str, Any] = {
        'case': 'FZG C, load stage 7, 30 Hz, healthy unless pits are counted; packaged rig, '
                '24 cells per line unless varied',
        'timed_s_per_case': TIMED_S, 'repeats': args.repeats,
    }
    solvers = args.solver or [None]
    result['solvers'] = {}
    for solver in solvers:
        timed = axes(args, tmp, solver)
        name = timed['faults']['rows'][0]['solver']
        result['solvers'][name] = timed
    print(json.dumps(result, indent=2))


if __name__ == '__main__':
    main()
