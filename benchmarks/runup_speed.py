"""Real-time factor of a run-up against a constant-speed run (default FZG case, stage 7).

Prints one JSON object. The run-up (10 -> 50 Hz in 5 s, with the gyroscopic term: the fast
solver takes it at each step's speed, the reference builds operators per 1 Hz speed bin) and
the constant 30 Hz run (its mean speed: the same number of mesh periods and contact-line
events) are advanced in alternating chunks in this one process, so the other jobs on the
machine load both alike. The CPU-time factor is simulated s per CPU s of this process, all its
threads included (BLAS threads that spin after a call count too), so it can read below the
wall-clock one.
Reproduce: .venv/bin/python benchmarks/runup_speed.py [--duration 5] [--chunk-s 0.25]
[--solver fast|reference]
"""

from __future__ import annotations

import argparse
import json
import time

from gear_twin_sim.scenario import healthy_scenario, with_overrides
from gear_twin_sim.simulation import Simulation, simulation_config


def main() -> None:
    """Time both runs in alternation and print the JSON object."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=5.0, help='simulated s per run')
    parser.add_argument('--chunk-s', type=float, default=0.25, help='simulated s per chunk')
    parser.add_argument('--solver', default='fast', help="'fast' (default) or 'reference'")
    args = parser.parse_args()
    base = healthy_scenario()
    sims = {
        'constant_30hz': Simulation(simulation_config(
            with_overrides(base, pinion_speed_hz=30.0), solver=args.solver)),
        'run_up_10_50hz': Simulation(simulation_config(
            with_overrides(base, speed_profile=((0.0, 10.0), (args.duration, 50.0))),
            solver=args.solver)),
    }
    wall = dict.fromkeys(sims, 0.0)
    cpu = dict.fromkeys(sims, 0.0)
    done = 0.0
    while done < args.duration - 1e-9:
        step = min(args.chunk_s, args.duration - done)
        for name, sim in sims.items():
            w0, c0 = time.perf_counter(), time.process_time()
            sim.advance(step)
            wall[name] += time.perf_counter() - w0
            cpu[name] += time.process_time() - c0
        done += step
    runup = sims['run_up_10_50hz']
    result = {
        'case': 'FZG C, load stage 7, healthy; constant 30 Hz vs 10 -> 50 Hz run-up',
        'solver': args.solver,
        'simulated_s': done,
        'real_time_factor': {k: done / v for k, v in wall.items()},
        'cpu_real_time_factor': {k: done / v for k, v in cpu.items()},
        'run_up_over_constant_cpu': cpu['constant_30hz'] / cpu['run_up_10_50hz'],
        'run_up_over_constant_wall': wall['constant_30hz'] / wall['run_up_10_50hz'],
        'gyroscopic': runup.gyroscopic is not None,
        'operator_sets_built': len(runup._operator_cache),
    }
    print(json.dumps(result, indent=1))


if __name__ == '__main__':
    main()
