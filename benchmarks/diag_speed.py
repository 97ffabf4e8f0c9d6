"""Time gear_diagnostics.analyze_te on 1 s and 10 s of TE at 30 Hz (FZG 16/24, 2500 pulses/rev).

Prints one JSON object: best-of-N wall time per record length and the spectrum's share, then the
white-noise sweep behind docs/diagnostics.md: for each SNR (rms of the noise-free TE over rms of
the noise) and record length, the fraction of seeds where the defect is found (verdict fault,
wheel pinion, right tooth), where both 4-5 and 5-6 show exactly 15 sidebands, and the false-alarm
fraction on the healthy TE. Synthetic TE: mesh harmonics, a one-tooth pit step, white noise.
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


TOOTH = 6  # pitch point at edge 6 x 156.25 = 937.5; the step covers -0.15 .. +0.15 pitch
SNR_DB = (30.0, 25.0, 20.0, 15.0, 10.0, 5.0)
SEEDS = 4


def clean_te(seconds: float, pitted: bool = True) -> tuple[np.ndarray, np.ndarray]:
    edge_index = np.arange(round(seconds * F_R1) * N1, dtype=np.int64)
    theta = edge_index * 2 * np.pi / N1
    te = sum(a * np.cos(k * Z1 * theta) for k, a in enumerate((3e-4, 1e-4, 5e-5, 3e-5, 1e-4), 1))
    if pitted:
        te = te + np.where(np.mod(edge_index - 914, N1) < 47, 1e-4, 0.0)
    return edge_index, te


def batch(edge_index: np.ndarray, te: np.ndarray) -> TeBatch:
    return TeBatch(edge_index=edge_index, time_s=edge_index / (N1 * F_R1), te_rad=te)


def synthetic_te(seconds: float, seed: int = 0) -> TeBatch:
    edge_index, te = clean_te(seconds)
    return batch(edge_index, te + np.random.default_rng(seed).normal(0, 2e-6, te.size))


def snr_sweep(config: RigConfig, seconds: float) -> dict[str, dict[str, float]]:
    out = {}
    for pitted_case in (True, False):
        edge_index, te = clean_te(seconds, pitted_case)
        rms = float(np.std(te))
        for snr in SNR_DB:
            found = exact = alarms = 0
            for seed in range(SEEDS):
                noise = np.random.default_rng(seed).normal(0, rms / 10 ** (snr / 20), te.size)
                a = analyze_te(batch(edge_index, te + noise), config)
                if pitted_case:
                    diagnosis = (a.verdict, a.faulty_wheel, a.faulty_tooth)
                    found += diagnosis == ('fault', 'pinion', TOOTH)
                    exact += a.sidebands['4-5'].count == 15 and a.sidebands['5-6'].count == 15
                else:
                    alarms += a.verdict == 'fault'
            row = out.setdefault(f'{snr:g}dB', {})
            if pitted_case:
                row['found'] = found / SEEDS
                row['exact_15_sidebands'] = exact / SEEDS
            else:
                row['false_alarm'] = alarms / SEEDS
    return out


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
    out['snr_sweep'] = {f'{seconds:g}s': snr_sweep(config, seconds) for seconds in (1.0, 10.0)}
    print(json.dumps(out))


if __name__ == '__main__':
    main()
