"""Run-up resonances against the model's TE frequency response (docs/validation.md).

    python -m gear_twin_validation.runup_frf BAG [--json] [--plot PNG] [--doc DOC]

Reads a simulated run-up bag, runs the order analysis of ``gear-diagnostics orders``
(gear_diagnostics.orders) on its reconstructed TE and compares it with the model the bag was
simulated with (its resolved scenario, ``/rig/config``):

- every ``resonance`` against the nearest peak of ``gear-twin-sim frf`` (encoder TE
  amplification at the middle of the run's speed range) in the swept band k Z1 f1;
- every order track (harmonic k) against the linear prediction A_k,qs |H(k Z1 f1)|, with
  A_k,qs the k-th mesh harmonic of the quasi-static TE (``DynamicSystem.quasi_static`` over one
  mesh period, on the base circle) and H the frf at the window's speed.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from gear_twin_validation import doc_sections
from gear_twin_validation.errors import ValidationError

#: a resonance agrees with the model when it lies within this of an frf peak
AGREEMENT = 0.03
QS_POSITIONS = 64
SECTION_BEGIN = '<!-- run-up resonances: written by python -m gear_twin_validation.runup_frf -->'
SECTION_END = '<!-- end of the run-up resonances -->'


class RunupError(ValidationError):
    """The bag is no simulated run-up this comparison can use."""


def _system(config: Any):
    """Rebuild the simulated DynamicSystem from a bag's resolved scenario."""
    from gear_twin_sim.dynamics.system import DynamicSystem
    from gear_twin_sim.mesh.model import MeshModel
    from gear_twin_sim.scenario import resolve, scenario_from_dict

    document = getattr(config.scenario, 'resolved', None)
    if not document:
        raise RunupError('the bag carries no resolved scenario: not a simulated run')
    scenario = scenario_from_dict(document)
    resolved = resolve(scenario)
    return scenario, DynamicSystem(resolved.rig, MeshModel.from_config(resolved.gear_config),
                                   scenario.operating_point.torque_nm())


def quasi_static_harmonics_um(system: Any, harmonics: int = 10) -> np.ndarray:
    """Return the amplitudes of mesh harmonics 1..``harmonics`` of the quasi-static TE (um).

    Gear-body TE over one mesh period of the healthy pair (mesh-periodic), times r_b1.
    """
    n = max(QS_POSITIONS, 4 * harmonics)
    angles = np.arange(n) * system.mesh.mesh_period_rad / n
    te = system.quasi_static(angles).te_rad
    rb1 = system.mesh.geometry.base_radius_m[0]
    spectrum = np.fft.rfft(te) / n * 2.0
    return np.abs(spectrum[1:harmonics + 1]) * rb1 * 1e6


def compare_runup(te_rad: np.ndarray, edge_index: np.ndarray, time_s: np.ndarray,
                  config: Any, window_revs: int | None = None,
                  overlap: float | None = None) -> dict[str, Any]:
    """Return the comparison of a run-up's order analysis with the model's frf.

    Args:
        te_rad, edge_index, time_s: the reconstructed TE (one sample per pinion edge).
        config: the bag's RigConfig (its resolved scenario rebuilds the model).
        window_revs, overlap: order-analysis windows (default: gear_diagnostics.orders').

    Returns:
        JSON-ready dict: resonances with their nearest frf peak and difference, the frf peaks
        in the swept band, per-harmonic track/prediction ratios, and the curves to plot.

    Raises:
        RunupError: no resolved scenario in the config, or a constant-speed record.
    """
    from gear_diagnostics.orders import DEFAULT_OVERLAP, DEFAULT_WINDOW_REVS, order_analysis
    from gear_twin_sim.dynamics.frf import ENCODER, frf_report, te_frf_model

    scenario, system = _system(config)
    oa = order_analysis(te_rad, edge_index, time_s, config,
                        window_revs=window_revs or DEFAULT_WINDOW_REVS,
                        overlap=DEFAULT_OVERLAP if overlap is None else overlap)
    lo, hi = (float(v) for v in (np.min(oa.speed_hz), np.max(oa.speed_hz)))
    if hi - lo < 1.0:
        raise RunupError(f'speed range {lo:.1f}..{hi:.1f} Hz: not a run-up')
    z1 = int(system.mesh.geometry.teeth[0])
    k_max = int(oa.harmonics.max())
    band = (z1 * lo, k_max * z1 * hi)
    mid = 0.5 * (lo + hi)
    grid = np.geomspace(0.5 * band[0], 1.2 * band[1], 3000)
    frf = frf_report(system, mid, grid)
    in_band = [p for p in frf['peaks'] if band[0] <= p['frequency_hz'] <= band[1]]
    resonances = []
    for r in oa.resonances:
        near = min(in_band, key=lambda p: abs(p['frequency_hz'] / r['frequency_hz'] - 1.0),
                   default=None)
        diff = None if near is None else near['frequency_hz'] / r['frequency_hz'] - 1.0
        resonances.append({
            'frequency_hz': r['frequency_hz'], 'damping_ratio': r['damping_ratio'],
            'harmonics': list(r['harmonics']),
            'frf_peak_hz': None if near is None else near['frequency_hz'],
            'frf_damping_ratio': None if near is None else near['damping_ratio'],
            'frf_mode_hz': None if near is None else near['mode_frequency_hz'],
            'relative_difference': diff,
            'agrees': diff is not None and abs(diff) <= AGREEMENT,
        })
    qs = quasi_static_harmonics_um(system, k_max)
    model = te_frf_model(system)
    # |H| at every window's k Z1 f1, with the gyroscopic terms at that window's speed
    gain = np.abs(np.stack([model.response(f, s)[:, ENCODER]
                            for f, s in zip(oa.frequency_hz, oa.speed_hz, strict=True)]))
    tracks = []
    for k in oa.harmonics:
        f = oa.frequency_hz[:, k - 1]
        predicted = qs[k - 1] * gain[:, k - 1]
        measured = oa.amplitude_um[:, k - 1]
        ratio = measured / predicted
        tracks.append({
            'harmonic': int(k), 'quasi_static_um': float(qs[k - 1]),
            'median_ratio': float(np.median(ratio)),
            'ratio_p10': float(np.percentile(ratio, 10)),
            'ratio_p90': float(np.percentile(ratio, 90)),
            'frequency_hz': f, 'measured_um': measured, 'predicted_um': predicted,
        })
    return {
        'scenario': {'load_stage': scenario.operating_point.load_stage,
                     'speed_profile': [list(p) for p in scenario.operating_point.speed_profile]},
        'speed_range_hz': [lo, hi], 'swept_band_hz': list(band), 'frf_speed_hz': mid,
        'resonances': resonances,
        'all_agree': bool(resonances) and all(r['agrees'] for r in resonances),
        'frf_peaks_in_band': in_band,
        'tracks': tracks,
        'frf': {'frequency_hz': frf['frequency_hz'], 'amplification': frf['amplification']},
    }


def plot_comparison(result: dict[str, Any], path: str | Path) -> Path:
    """Write the figure: frf with peaks and resonances; tracks against the prediction."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 7.5), sharex=True)
    f = np.asarray(result['frf']['frequency_hz'])
    top.plot(f, result['frf']['amplification'], 'k-', lw=1.2,
             label=f"model frf, encoder TE ({result['frf_speed_hz']:.0f} Hz)")
    for p in result['frf_peaks_in_band']:
        top.plot(p['frequency_hz'], p['amplification'], 'kv', ms=7)
    for i, r in enumerate(result['resonances']):
        top.axvline(r['frequency_hz'], color='tab:red', ls='--', lw=1,
                    label='order-analysis resonance' if i == 0 else None)
    top.axvspan(*result['swept_band_hz'], color='0.92', zorder=0, label='swept band k Z1 f1')
    top.set_ylabel('|H|: encoder TE / quasi-static TE')
    top.set_yscale('log')
    top.legend(loc='upper left', fontsize=8)
    top.set_title('Run-up resonances and the model TE frequency response')
    colours = plt.cm.tab10(np.linspace(0, 1, 10))
    for t, c in zip(result['tracks'], colours, strict=False):
        bottom.plot(t['frequency_hz'], t['measured_um'], '-', color=c, lw=1.2,
                    label=f"H{t['harmonic']}")
        bottom.plot(t['frequency_hz'], t['predicted_um'], ':', color=c, lw=1.2)
    for r in result['resonances']:
        bottom.axvline(r['frequency_hz'], color='tab:red', ls='--', lw=1)
    bottom.set_xscale('log')
    bottom.set_yscale('log')
    bottom.set_xlabel('frequency k Z1 f1 (Hz)')
    bottom.set_ylabel('order-track amplitude (um, base circle)')
    bottom.set_title('order tracks (solid) and A_k,qs |H(k Z1 f1)| (dotted)', fontsize=10)
    bottom.legend(ncol=5, fontsize=7, loc='lower right')
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=80)
    plt.close(fig)
    return out


def section_markdown(result: dict[str, Any], figure: str, command: str) -> list[str]:
    """Markdown lines of the run-up section of docs/validation.md."""
    lo, hi = result['speed_range_hz']
    lines = [
        '## Run-up: resonances against the model frequency response',
        '',
        f'Reproduce: {command}',
        '',
        f"Stage {result['scenario']['load_stage']}, default rig, no fault, speed profile "
        f"{result['scenario']['speed_profile']} (windows cover {lo:.1f}-{hi:.1f} Hz). The "
        '`resonances` of `gear-diagnostics orders` (peaks shared by several mesh-harmonic '
        'tracks, half-power damping) against the peaks of `gear-twin-sim frf` (encoder TE per '
        'unit quasi-static TE of the averaged-mesh linearised model, docs/dynamic_model.md '
        f"\"Frequency response (frf)\", at {result['frf_speed_hz']:.0f} Hz) in the swept band "
        f"{result['swept_band_hz'][0]:.0f}-{result['swept_band_hz'][1]:.0f} Hz:",
        '',
        '| resonance (Hz) | harmonics | damping (half power) | frf peak (Hz) | frf damping '
        '| dominant mode (Hz) | frf / resonance - 1 |',
        '|---|---|---|---|---|---|---|',
    ]
    for r in result['resonances']:
        rel = r['relative_difference']
        diff = '-' if rel is None else f'{100 * rel:+.2f} %'
        zeta = '-' if r['frf_damping_ratio'] is None else f"{r['frf_damping_ratio']:.3f}"
        mode = '-' if r['frf_mode_hz'] is None else f"{r['frf_mode_hz']:.1f}"
        lines.append(f"| {r['frequency_hz']:.1f} | {', '.join(map(str, r['harmonics']))} "
                     f"| {r['damping_ratio']:.3f} | {r['frf_peak_hz']:.1f} | {zeta} "
                     f"| {mode} | {diff} |")
    found = {r['frf_peak_hz'] for r in result['resonances']}
    missed = [p for p in result['frf_peaks_in_band'] if p['frequency_hz'] not in found]
    lines += ['', f"Every resonance within {100 * AGREEMENT:.0f} % of an frf peak: "
              f"**{'yes' if result['all_agree'] else 'no'}**."]
    if missed:
        lines.append('frf peaks in the band without a resonance: ' + ', '.join(
            f"{p['frequency_hz']:.0f} Hz (|H| {p['amplification']:.2f}, half-power damping "
            f"{p['damping_ratio'] if p['damping_ratio'] is None else round(p['damping_ratio'], 2)})"
            for p in missed) + '.')
    lines += [
        '',
        'Order-track amplitudes against the linear prediction A_k,qs |H(k Z1 f1)| (A_k,qs: '
        'mesh harmonic k of the quasi-static TE; ratio = track / prediction over all windows):',
        '',
        '| harmonic | A_k,qs (um) | median ratio | 10-90 % of windows |',
        '|---|---|---|---|',
    ]
    for t in result['tracks']:
        lines.append(f"| H{t['harmonic']} | {t['quasi_static_um']:.3f} | "
                     f"{t['median_ratio']:.2f} | {t['ratio_p10']:.2f}-{t['ratio_p90']:.2f} |")
    follow = [t['harmonic'] for t in result['tracks'] if 0.8 <= t['median_ratio'] <= 1.2]
    off = [t['harmonic'] for t in result['tracks'] if not 0.8 <= t['median_ratio'] <= 1.2]
    lines += ['', 'Within 20 % of the prediction (median): '
              + (', '.join(f'H{k}' for k in follow) or 'none') + '.']
    if off:
        lines.append('Not: ' + ', '.join(f'H{k}' for k in off) + '. A weak quasi-static '
                     'harmonic is dominated in the dynamic TE by the parametric part (the '
                     'varying mesh stiffness times the deflection mixes the strong harmonics), '
                     'which the linear model leaves out.')
    lines += ['', f'![run-up resonances and frf]({figure})', '']
    return lines


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


def main(argv: list[str] | None = None) -> int:
    """Command line: compare a run-up bag with the model; print JSON, plot, write the doc."""
    parser = argparse.ArgumentParser(prog='python -m gear_twin_validation.runup_frf',
                                     description=__doc__.splitlines()[0])
    parser.add_argument('bag')
    parser.add_argument('--json', action='store_true', help='print one JSON object')
    parser.add_argument('--plot', metavar='PNG', help='write the figure')
    parser.add_argument('--doc', metavar='MD', help='write the section into this document')
    parser.add_argument('--command', default=None,
                        help='the reproduce line written into the document')
    args = parser.parse_args(argv)
    try:
        from gear_diagnostics.records import load_record

        record = load_record(args.bag)
        te = record.te
        result = compare_runup(te.te_rad, te.edge_index, te.time_s, record.config)
    except (ValidationError, ValueError, OSError) as exc:
        print(f'runup_frf: error: {exc}', file=sys.stderr)
        return 2
    if args.plot:
        plot_comparison(result, args.plot)
    if args.doc:
        figure = Path(args.plot).name if args.plot else ''
        doc_dir = Path(args.doc).resolve().parent
        if args.plot:
            try:
                figure = str(Path(args.plot).resolve().relative_to(doc_dir))
            except ValueError:
                figure = str(Path(args.plot).resolve())
        doc_sections.write_section(
            args.doc, SECTION_BEGIN, SECTION_END,
            section_markdown(result, figure, args.command or ' '.join(sys.argv)))
    if args.json:
        brief = {k: v for k, v in result.items() if k not in ('frf',)}
        brief['tracks'] = [{k: v for k, v in t.items()
                            if k not in ('frequency_hz', 'measured_um', 'predicted_um')}
                           for t in result['tracks']]
        print(json.dumps(_jsonable(brief)))
    else:
        for r in result['resonances']:
            print(f"{r['frequency_hz']:9.1f} Hz  frf {r['frf_peak_hz']} Hz  "
                  f"diff {r['relative_difference']}")
    return 0


if __name__ == '__main__':
    sys.exit(main())
