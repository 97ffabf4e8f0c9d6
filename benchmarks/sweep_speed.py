"""Sweep throughput: scenarios per second batched against one at a time, same scenarios.

Usage: .venv/bin/python benchmarks/sweep_speed.py [--revs 9] [--workers 1] [--batch-size 8]
Prints one JSON object. The scenarios are the paper's grid (load stages 4-10 at 30 Hz, healthy
and the paper pit on pinion tooth 0, with ``--revs`` pinion revolutions per record). Each mode
simulates all of them from an empty cache with `run_sweep` (simulation, bag, TE
reconstruction and analysis) on ``--workers`` processes: ``one_at_a_time`` with
``batch_size=1`` (one `Simulation` per scenario), ``batched`` with ``--batch-size`` scenarios
per batched run. It reports wall seconds, scenarios per second, simulated seconds per wall
second, and how far the batched records are from the one-at-a-time ones (the largest TE RMS
difference over TE peak-to-peak, and whether verdicts, faulty tooth and sideband counts agree).
``batch_available`` says whether gear_twin_sim offered the batched run; without it the
batched mode runs the same groups one `Simulation` after another.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from gear_twin_validation.paper import paper_scenarios
from gear_twin_validation.sweep import (
    TE_FILE,
    SweepResult,
    batch_available,
    run_sweep,
)

GROUP = 8  # scenarios per batched run compared with one at a time


def timed_sweep(scenarios: list, workers: int, batch_size: int) -> tuple[SweepResult, float,
                                                                          Path]:
    """Run the sweep from an empty cache; return it, its wall time and the cache."""
    cache = Path(tempfile.mkdtemp(prefix=f'sweep_speed_{batch_size}_'))
    start = time.perf_counter()
    result = run_sweep(scenarios, cache, workers=workers, show_progress=False,
                       batch_size=batch_size)
    return result, time.perf_counter() - start, cache


def agreement(a: SweepResult, cache_a: Path, b: SweepResult, cache_b: Path) -> dict[str, Any]:
    """How far two runs of the same scenarios are apart (TE and the diagnosis)."""
    worst = 0.0
    same = True
    for x, y in zip(a.records, b.records, strict=True):
        ax, bx = x.analysis, y.analysis
        same &= (ax.verdict, ax.faulty_wheel, ax.faulty_tooth) == (
            bx.verdict, bx.faulty_wheel, bx.faulty_tooth)
        same &= all(bx.sidebands[k].count == v.count for k, v in ax.sidebands.items())
        with np.load(cache_a / x.key / TE_FILE) as p, np.load(cache_b / y.key / TE_FILE) as q:
            if p['te_rad'].shape != q['te_rad'].shape:
                return {'te_rms_over_pp_max': None, 'diagnosis_identical': False}
            rms = float(np.sqrt(np.mean((p['te_rad'] - q['te_rad']) ** 2)))
            worst = max(worst, rms / float(np.ptp(p['te_rad'])))
    return {'te_rms_over_pp_max': worst, 'diagnosis_identical': bool(same)}


def _mode(result: SweepResult, wall: float) -> dict[str, Any]:
    runs = [r.run for r in result.records]
    simulated = sum(r['simulated_s'] for r in runs)
    return {'wall_s': wall, 'scenarios': len(result.records),
            'scenarios_per_s': len(result.records) / wall,
            'simulated_s_per_wall_s': simulated / wall,
            'batch_sizes': sorted({int(r.get('batch_size', 1)) for r in runs})}


def main() -> None:
    """Time both modes on the same scenarios and print the JSON object."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--revs', type=int, default=9, help='pinion revolutions per record')
    parser.add_argument('--workers', type=int, default=1, help='local pool size (1: in-process)')
    parser.add_argument('--batch-size', type=int, default=GROUP,
                        help='scenarios per batched run')
    args = parser.parse_args()
    scenarios = paper_scenarios(args.revs)
    # one short run first: the compiled kernels are loaded (or compiled) outside the timing
    run_sweep(scenarios[:1], tempfile.mkdtemp(prefix='sweep_speed_warm_'), baseline=False,
              workers=1, show_progress=False, batch_size=1)
    single, single_wall, single_cache = timed_sweep(scenarios, args.workers, 1)
    batched, batched_wall, batched_cache = timed_sweep(scenarios, args.workers,
                                                       args.batch_size)
    one, many = _mode(single, single_wall), _mode(batched, batched_wall)
    print(json.dumps({
        'case': f'paper grid: load stages 4-10, 30 Hz, healthy and paper pit, {args.revs} revs '
                f'per record ({len(scenarios)} scenarios, {one["scenarios"]} analysed)',
        'workers': args.workers, 'batch_size': args.batch_size,
        'batch_available': batch_available(), 'cpu_count': os.cpu_count(),
        'one_at_a_time': one, 'batched': many,
        'speedup': many['scenarios_per_s'] / one['scenarios_per_s'],
        'agreement': agreement(single, single_cache, batched, batched_cache),
        'load_average_1min': os.getloadavg()[0],
    }, indent=2))


if __name__ == '__main__':
    main()
