"""Cost of the TE frequency response (default FZG rig, stage 7): what a calibration loop pays.

Prints one JSON object: milliseconds per `te_frf_model` build (mean mesh moments given), per
`response` over the grid (one state-space eigenproblem + the pole sum), per whole `te_frf`
call, and for comparison the direct per-frequency solves.
Reproduce: .venv/bin/python benchmarks/frf_speed.py [--points 2000] [--repeats 20]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from gear_twin_sim.dynamics.frf import te_frf, te_frf_model
from gear_twin_sim.dynamics.system import DynamicSystem
from gear_twin_sim.mesh.model import MeshModel
from gear_twin_sim.numba_cache import prepare_kernels
from gear_twin_sim.scenario import healthy_scenario, resolve


def _best_ms(call, repeats: int) -> float:
    best = float('inf')
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        best = min(best, time.perf_counter() - start)
    return 1e3 * best


def main() -> None:
    """Time the pieces and print the JSON object."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--points', type=int, default=2000, help='frequencies (log-spaced)')
    parser.add_argument('--repeats', type=int, default=20, help='best of this many')
    args = parser.parse_args()
    prepare_kernels()
    resolved = resolve(healthy_scenario())
    system = DynamicSystem(resolved.rig, MeshModel.from_config(resolved.gear_config),
                           resolved.scenario.operating_point.torque_nm())
    f = np.geomspace(50.0, 10000.0, args.points)
    moments = system.mean_mesh_moments()
    model = te_frf_model(system, None, moments)
    print(json.dumps({
        'points': args.points,
        'mean_mesh_moments_ms': _best_ms(system.mean_mesh_moments, args.repeats),
        'model_build_ms': _best_ms(lambda: te_frf_model(system, None, moments), args.repeats),
        'response_ms': _best_ms(lambda: model.response(f, 30.0), args.repeats),
        'te_frf_ms': _best_ms(lambda: te_frf(system, None, f, 30.0, moments), args.repeats),
        'direct_response_ms': _best_ms(lambda: model.direct_response(f, 30.0),
                                       max(1, args.repeats // 10)),
    }))


if __name__ == '__main__':
    main()
