"""Speed of the dynamic model: steps per second and real-time factor, default FZG case.

Prints one JSON object. Single process; best of several repeats (the machine is shared).
Reproduce: .venv/bin/python benchmarks/sim_speed.py
"""

from __future__ import annotations

import json
import time

import numpy as np

from gear_twin_sim.dynamics import newmark as nm
from gear_twin_sim.dynamics.system import CONTACT_TOLERANCE_M, MAX_CONTACT_ITERATIONS
from gear_twin_sim.simulation import Simulation, SimulationConfig

ROSS_S_PER_STEP = 2.9e-3  # DESIGN.md sec. 4: ROSS 3.1, 8000 steps in 23 s
CHUNK_S = 0.05
REPEATS = 5


def _timed(sim: Simulation) -> tuple[float, list[float], int]:
    sim.advance(0.002)  # compile / load the numba cache
    walls = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        chunk = sim.advance(CHUNK_S)
        walls.append(time.perf_counter() - start)
    return min(walls), walls, chunk.steps.time_s.size


def main() -> None:
    config = SimulationConfig(load_stage=7, pinion_speed_hz=30.0)
    sim = Simulation(config)
    best, walls, steps = _timed(sim)
    pitted_best, _, pitted_steps = _timed(
        Simulation(SimulationConfig(load_stage=7, pinion_speed_hz=30.0, pit='paper')))
    # the compiled step loop alone (cells precomputed), same state and operators
    n = 4096
    k = sim.step_count + 1 + np.arange(n)
    angles = sim.omega * k * sim.dt_s
    t0 = time.perf_counter()
    h = sim.system.cells(angles, sim._history)
    cells_s = time.perf_counter() - t0
    ops = sim.operators
    out = np.empty((n, nm.N_OUT))
    t0 = time.perf_counter()
    nm.run_steps(sim.x, sim.v, sim.a, sim.p, ops.a_state, ops.y_force,
                 ops.y_inertial, ops.z, ops.s, ops.u, ops.coefficients, sim.dt_s, np.zeros(n),
                 h.n_cells, h.line, h.axial, h.length, h.compliance, h.separation, h.radius,
                 h.pair, sim.system.coefficient, sim.system.offset, sim.system.output_dofs,
                 sim.system.ratio, CONTACT_TOLERANCE_M, MAX_CONTACT_ITERATIONS, sim._memory,
                 sim._memory_pair, out)
    loop_s = time.perf_counter() - t0
    per_step = best / steps
    print(json.dumps({
        'case': 'FZG C, load stage 7, 30 Hz, healthy, Lundberg cells, 24 cells per line',
        'time_step_s': sim.dt_s,
        'steps': steps,
        'simulated_s': steps * sim.dt_s,
        'wall_s_best': best,
        'wall_s_all': walls,
        'steps_per_s': steps / best,
        'us_per_step': per_step * 1e6,
        'real_time_factor': steps * sim.dt_s / best,
        'ross_ratio': ROSS_S_PER_STEP / per_step,
        'cells_us_per_step': cells_s / n * 1e6,
        'newmark_contact_us_per_step': loop_s / n * 1e6,
        'mean_contact_iterations': float(out[:, nm.OUT_ITERATIONS].mean()),
        'paper_pit_real_time_factor': pitted_steps * sim.dt_s / pitted_best,
        'paper_pit_us_per_step': pitted_best / pitted_steps * 1e6,
    }))


if __name__ == '__main__':
    main()
