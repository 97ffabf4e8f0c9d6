"""Time gear_diagnostics.analyze_te on 1 s and 10 s of TE at 30 Hz (FZG 16/24, 2500 pulses/rev).

Prints one JSON object: best-of-N wall time per record length, samples, and the split between
spectrum and the rest. Synthetic TE: mesh harmonics, a one-tooth pit step and white noise.
"""

from __future__ import annotations

import json
import time

import numpy as np

from gear_diagnostics.analysis import analyze_te
from gear_diagnostics.spectrum import te_spectrum
from gear_msgs_py.messages import TeBatch
from gear_msgs_py.rig_config import RigConfig

F_R1, N1, Z1 = 30.0, 2500, 16


def synthetic_te(seconds: float, seed: int = 0) -> TeBatch:
    edge_index = np.arange(round(seconds * F_R1) * N1, dtype=np.int64)
    theta = edge_index * 2 * np.pi / N1
    te = sum(a * np.cos(k * Z1 * theta) for k, a in enumerate((3e-4, 1e-4, 5e-5, 3e-5, 1e-4), 1))
    position = np.mod(edge_index, N1)
    te = te + np.where((position >= 900) & (position < 947), 1e-4, 0.0)
    te = te + np.random.default_rng(seed).normal(0, 2e-6, edge_index.size)
    return TeBatch(edge_index=edge_index, time_s=edge_index / (N1 * F_R1), te_rad=te)


def best_time(fn, repeats: int) -> float:
    best = float('inf')
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    config = RigConfig.fzg_default()
    out: dict[str, object] = {'pinion_speed_hz': F_R1, 'pulses_per_rev': N1}
    for seconds, repeats in ((1.0, 5), (10.0, 3)):
        te = synthetic_te(seconds)
        analyze_te(te, config)  # warm-up (imports, FFT plans)
        total = best_time(lambda te=te: analyze_te(te, config), repeats)
        spectrum = best_time(lambda te=te: te_spectrum(te.te_rad, N1, F_R1), repeats)
        key = f'{seconds:g}s'
        out[key] = {
            'samples': len(te),
            'analyze_s': round(total, 4),
            'spectrum_s': round(spectrum, 4),
            'real_time_factor': round(seconds / total, 1),
        }
    print(json.dumps(out))


if __name__ == '__main__':
    main()
