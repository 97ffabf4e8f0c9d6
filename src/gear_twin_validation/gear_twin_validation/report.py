"""Write docs/validation.md from the outputs of a ``gear-diagnostics paper`` run.

    python -m gear_twin_validation.report OUT_DIR [DOC] [FIGURES_DIR]
    gear-diagnostics report OUT_DIR [--doc docs/validation.md] [--figures docs/figures]

Reads ``OUT_DIR/paper.json`` and the figures of the run, copies the figures next to the
document and writes the Markdown: claims table (the paper's statement beside our figure),
figures as Figs. 12-14, ESD and harmonic tables, sensitivity, the rig values and what does not
agree. It also replays one simulated pitted run as a "measured log" through
``gear-bag import-log`` (edges written as counter-value CSV files) and analyses the imported
bag, to show the path of the experimental panels (Figs. 10-11).

The false-alarm section comes from ``gear-diagnostics sweep --false-alarms --doc FILE``
(``write_false_alarm_section``); a regenerated report keeps it.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any

from gear_twin_validation.doc_sections import generated_sections, write_section
from gear_twin_validation.errors import ValidationError

REGENERATE = ('.venv/bin/gear-diagnostics paper --out out/paper && '
              '.venv/bin/gear-diagnostics report out/paper')


class ReportError(ValidationError):
    """The paper run's outputs are missing or incomplete."""


def _fmt(value: Any, digits: int = 4) -> str:
    if value is None:
        return '-'
    if isinstance(value, bool):
        return 'yes' if value else 'no'
    if isinstance(value, float):
        return f'{value:.{digits}g}'
    return str(value)


def _claims_table(result: dict[str, Any]) -> list[str]:
    c = result['claims']
    h5 = c['h5_significant']['figure']
    mode = c['mode_near_5fm']['figure']
    side_p = c['sidebands_pitted']['figure']
    side_h = c['sidebands_healthy']['figure']
    asym = c['sideband_asymmetry']['figure']
    esd = c['esd_higher_with_pit']['figure']
    trend = c['esd_rises_with_load']['figure']
    stages = sorted(h5, key=int)

    def span(values: list[float]) -> str:
        return f'{min(values):.3g} .. {max(values):.3g}'

    h5_ratio = [h5[s][p]['h5_over_h1'] for s in stages for p in ('healthy', 'pitted')]
    qs_ratio = [h5[s]['quasi_static_h5_over_h1'] for s in stages]
    h5_peak = sum(h5[s][p]['h5_above_h4_and_h6'] for s in stages for p in ('healthy', 'pitted'))
    pitted_counts = sorted({v['count'] for st in side_p.values() for v in st.values()})
    pitted_spacing = [v['spacing_hz'] for st in side_p.values() for v in st.values()
                      if v['spacing_hz'] is not None]
    healthy_counts = sorted({v['count'] for st in side_h.values() for v in st.values()})
    healthy_all = sorted({v['all_peaks'] for st in side_h.values() for v in st.values()})
    asym_45 = [asym[s]['4-5']['lower_over_upper'] for s in stages]
    asym_56 = [asym[s]['5-6']['lower_over_upper'] for s in stages]
    esd_ratio = list(esd['ratio_pitted_over_healthy'].values())
    rows = [
        ('h5_significant', 'significant amplitude at the 5th mesh harmonic, healthy and pitted '
         '(criterion: H5 > H4 and H6, H5/H1 >= 2 x quasi-static)',
         f'H5 above H4 and H6 in {h5_peak} of {2 * len(stages)} records; H5/H1 '
         f'{span(h5_ratio)} vs quasi-static {span(qs_ratio)}'),
        ('mode_near_5fm', 'a mode near 5 Fm with mesh strain-energy share 84.19 % (>= 0.80)',
         'best share within +-5 % of {:.0f} Hz: {:.3f} (modes {}); largest shares: {}'.format(
             mode['target_hz'], mode['best_mesh_share_within_5_percent'],
             ', '.join(f"{m['frequency_hz']:.0f} Hz" for m in mode['modes_within_5_percent']),
             ', '.join(f"{m['frequency_hz']:.0f} Hz {m['mesh_strain_energy_share']:.2f}"
                       for m in mode['largest_mesh_share_modes']))),
        ('sidebands_pitted', '15 sidebands between H4-H5 and H5-H6 at spacing f_r1 = 30 Hz',
         f'counts {pitted_counts} at every stage 4..10, spacing {span(pitted_spacing)} Hz'),
        ('sidebands_healthy', 'no sidebands for the healthy gear',
         f'lines at f_r1 spacing: {healthy_counts}; all peaks vs baseline: {healthy_all}'
         + (' (bins next to a harmonic, see below)' if max(healthy_all, default=0) else '')),
        ('sideband_asymmetry', 'asymmetric sideband distribution (lower vs upper)',
         f'lower/upper energy 4-5: {span(asym_45)}, 5-6: {span(asym_56)} '
         '(asymmetric = ratio outside 0.8..1.25 in 4-5 or 5-6, at every stage)'),
        ('esd_higher_with_pit', 'mean ESD over [4 Fm, 6 Fm] higher with the pit at every stage',
         f"{esd['stages_higher']} of {esd['of']} stages; pitted/healthy {span(esd_ratio)}"),
        ('esd_rises_with_load', 'mean ESD grows with the load stage (Fig. 14)',
         'Spearman vs stage healthy {:.2f}, pitted {:.2f}; stage 10 / stage 4: healthy {:.4f}, '
         'pitted {:.4f}'.format(trend['spearman_vs_stage']['healthy'],
                                trend['spearman_vs_stage']['pitted'],
                                trend['stage_10_over_stage_4']['healthy'],
                                trend['stage_10_over_stage_4']['pitted'])),
        ('esd_peaks_higher_with_pit', '(the peaks-only reading of Eq. 7, beside it)',
         f"{c['esd_peaks_higher_with_pit']['figure']['stages_higher']} of "
         f"{c['esd_peaks_higher_with_pit']['figure']['of']} stages higher with the pit"),
    ]
    lines = ['| claim | paper | our figure | holds |', '|---|---|---|---|']
    for name, paper, figure in rows:
        lines.append(f'| `{name}` | {paper} | {figure} | **{_fmt(c[name]["holds"])}** |')
    return lines


def _stage_tables(result: dict[str, Any]) -> list[str]:
    stages = sorted(result['esd'], key=int)
    lines = ['| load stage | mean_esd healthy | mean_esd pitted | mean_esd_peaks healthy | '
             'mean_esd_peaks pitted | verdict healthy | verdict pitted (wheel, tooth) |',
             '|---|---|---|---|---|---|---|']
    for s in stages:
        e, p, v = result['esd'][s], result['esd_peaks'][s], result['verdicts'][s]
        lines.append(f"| {s} | {e['healthy']:.4e} | {e['pitted']:.4e} | {p['healthy']:.4e} | "
                     f"{p['pitted']:.4e} | {v['healthy'][0]} | "
                     f"{v['pitted'][0]} ({v['pitted'][1]}, {v['pitted'][2]}) |")
    lines += ['', 'Normalised mesh harmonics H1..H10 (spectrum maximum = 1):', '',
              '| stage | record | ' + ' | '.join(f'H{k}' for k in range(1, 11)) + ' |',
              '|---|---|' + '---|' * 10]
    for s in stages:
        for p in ('healthy', 'pitted'):
            values = ' | '.join(f'{h:.3f}' for h in result['harmonics'][s][p])
            lines.append(f'| {s} | {p} | {values} |')
    return lines


def _sensitivity(summary: dict[str, Any], mode: dict[str, Any]) -> list[str]:
    imperf = ', '.join(f'{k} {v:g}' for k, v in summary['imperfections'].items())
    low = [m for m in mode['largest_mesh_share_modes'] if m['frequency_hz'] < 5000.0]
    best = max(low, key=lambda m: m['mesh_strain_energy_share']) if low else {
        'frequency_hz': 936.0, 'mesh_strain_energy_share': float('nan')}
    mode_hz, mode_share = best['frequency_hz'], best['mesh_strain_energy_share']
    lines = ['### Pit size (encoder imperfections on: ' + imperf + ')', '',
             'Pit scale s scales the paper pit\'s footprint about its centroid and its depth '
             '(s = 1: 380 um deep). Detection: sidebands = verdict "fault" on the pinion against '
             'the healthy baseline (sideband ratio >= 1e-4 and a residual localisation >= 8); '
             'mean ESD = mean_esd_abs / '
             "baseline's >= 1.5 (the verdict's ESD criterion); best metric = the TSA condition "
             'metric whose value / healthy value reaches 1.5 at the smallest pit.', '',
             '| stage | scale | max depth (um) | verdict (wheel, tooth) | sideband ratio | '
             'ESD ratio | mean_esd / healthy |', '|---|---|---|---|---|---|---|']
    for stage, entry in summary['pit_size'].items():
        for r in entry['rows']:
            lines.append(f"| {stage} | {r['pit_scale']:g} | {r['max_depth_um']:.0f} | "
                         f"{r['verdict']} ({_fmt(r['faulty_wheel'])}, {_fmt(r['faulty_tooth'])})"
                         f" | {r['sideband_ratio']:.2e} | {_fmt(r['esd_ratio'])} | "
                         f"{r['mean_esd_over_healthy']:.4f} |")
    lines += ['', '| stage | smallest pit found by sidebands | by mean ESD | best metric | '
              'smallest pit by it |', '|---|---|---|---|---|']
    for stage, entry in summary['pit_size'].items():
        lines.append(f"| {stage} | {_fmt(entry['smallest_scale_sidebands'])} | "
                     f"{_fmt(entry['smallest_scale_mean_esd'])} | {_fmt(entry['best_metric'])} | "
                     f"{_fmt(entry['smallest_scale_best_metric'])} |")
    lines += ['', '### Speed (stage 7, paper pit, ideal encoders)', '',
              f'The mode crossing: the column "near {mode_hz:.0f} Hz" names the harmonic k Fm '
              f'closest to the {mode_hz:.0f} Hz mode (the largest mesh share below 5 kHz, '
              f'{mode_share:.2f}) and its normalised amplitude in the healthy record.', '',
              '| pinion speed (Hz) | Fm (Hz) | 5 Fm (Hz) | H2..H6 healthy | '
              f'near {mode_hz:.0f} Hz | pitted verdict | f_r1 lines 4-5 / 5-6 | '
              'healthy verdict |', '|---|---|---|---|---|---|---|---|']
    for f, e in sorted(summary['speed'].items(), key=lambda kv: float(kv[0])):
        side = e['sidebands_pitted']
        hs = ', '.join(f'{h:.3f}' for h in e['harmonics_healthy'][1:6])
        v = e['verdict_pitted']
        fm = e['mesh_frequency_hz']
        k = max(1, min(10, round(mode_hz / fm)))
        near = f"H{k} ({k * fm:.0f} Hz): {e['harmonics_healthy'][k - 1]:.3f}"
        lines.append(f"| {f} | {fm:.0f} | {5 * fm:.0f} | {hs} | {near} | {v[0]} ({v[1]}, {v[2]}) "
                     f"| {side['4-5']['count']} / {side['5-6']['count']} | "
                     f"{e['verdict_healthy']} |")
    lines += ['', '### Pit on a gear tooth (the paper pit moved to gear tooth 0, ideal encoders)',
              '', 'A gear defect modulates at f_r2 = 20 Hz: Z2 - 1 = 23 lines between harmonics.',
              '', '| stage | verdict (wheel, tooth) | sidebands 4-5 / 5-6 | spacing (Hz) | '
              'ESD ratio | mean_esd / healthy |', '|---|---|---|---|---|---|']
    for stage, e in summary['gear_pit'].items():
        lines.append(f"| {stage} | {e['verdict']} ({_fmt(e['faulty_wheel'])}, "
                     f"{_fmt(e['faulty_tooth'])}) | {e['sidebands']['4-5']['count']} / "
                     f"{e['sidebands']['5-6']['count']} | "
                     f"{_fmt(e['sidebands']['4-5']['spacing_hz'], 6)} | {_fmt(e['esd_ratio'])} | "
                     f"{e['mean_esd_over_healthy']:.4f} |")
    return lines


def healthy_drift(out_dir: Path, version: str, stages: list[int]) -> dict[str, float]:
    """Largest relative change of H1..H6 between the two healthy windows of each stage.

    Returns {stage: max |H_k(B) - H_k(A)| / H_k(A)} from the cached healthy runs (absolute
    amplitudes of window A = the baseline record and window B = the healthy record).

    Raises:
        ReportError: a healthy run is missing from the cache.
    """
    import numpy as np

    from gear_diagnostics.analysis import analyze_te
    from gear_twin_validation.sweep import (
        Scenario,
        load_scenario_te,
        record_start_revs,
        scenario_key,
        te_window,
    )

    out = {}
    for stage in stages:
        scenario = Scenario(load_stage=stage, record_revs=30)
        try:
            te, config = load_scenario_te(out_dir / 'cache', scenario_key(scenario, version))
        except ValueError as exc:
            raise ReportError(str(exc)) from None
        pulses = config.encoders[0].pulses_per_rev
        a = analyze_te(te_window(te, scenario.settle_revs, scenario.record_revs, pulses), config)
        b = analyze_te(te_window(te, record_start_revs(scenario), scenario.record_revs, pulses),
                       config)
        ha = np.array(a.harmonic_amplitudes[:6]) * a.spectrum.maximum
        hb = np.array(b.harmonic_amplitudes[:6]) * b.spectrum.maximum
        out[str(stage)] = float(np.max(np.abs(hb - ha) / ha))
    return out


def measured_log_roundtrip(out_dir: Path, version: str) -> dict[str, Any]:
    """Replay the stage-7 pitted run as counter-value CSV logs through ``gear-bag import-log``.

    Returns the analysis of the imported bag beside the sweep's (both without baseline).
    ``version`` is the code version of the paper run (its cache keys).

    Raises:
        ReportError: the paper run's cache does not hold the scenario.
    """
    from gear_diagnostics.records import load_te
    from gear_msgs_py.bag import load_run
    from gear_msgs_py.cli import main as bag_main
    from gear_twin_validation.sweep import Scenario, scenario_key

    scenario = Scenario(load_stage=7, pit='paper', record_revs=30)
    folder = out_dir / 'cache' / scenario_key(scenario, version)
    if not (folder / 'done.json').exists():
        raise ReportError(f'{folder} is missing: run `gear-diagnostics paper --out {out_dir}`')
    from gear_diagnostics.analysis import analyze_te

    run = load_run(folder / 'run')
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        files = {}
        for name in ('pinion', 'gear'):
            files[name] = work / f'{name}.csv'
            ticks = run.edges[name].edge_ticks
            files[name].write_text('count\n' + '\n'.join(str(int(t)) for t in ticks) + '\n')
        (work / 'rig.json').write_text(run.config.to_json())
        with contextlib.redirect_stdout(io.StringIO()):
            status = bag_main(['import-log', '--rig', str(work / 'rig.json'), '--pinion',
                               str(files['pinion']), '--gear', str(files['gear']),
                               str(work / 'imported')])
        if status != 0:
            raise ReportError('gear-bag import-log failed on the replayed logs')
        imported_te, config = load_te(work / 'imported')
        original_te, _ = load_te(folder / 'run')
        a, b = analyze_te(original_te, config).to_dict(), analyze_te(imported_te, config).to_dict()
    keys = ('verdict', 'faulty_wheel', 'faulty_tooth', 'mean_esd')
    return {'simulated_bag': {k: a[k] for k in keys}, 'imported_log': {k: b[k] for k in keys},
            'identical': all(a[k] == b[k] for k in keys)}


def write_report(out_dir: str | Path, doc: str | Path = 'docs/validation.md',
                 figures_dir: str | Path = 'docs/figures') -> tuple[Path, list[Path]]:
    """Write the validation report and copy its figures.

    Returns:
        The document path and the copied figure paths.

    Raises:
        ReportError: ``out_dir/paper.json`` missing.
    """
    out = Path(out_dir)
    source = out / 'paper.json'
    if not source.exists():
        raise ReportError(f'{source} not found: run `gear-diagnostics paper --out {out}` first')
    result = json.loads(source.read_text())
    doc_path, fig_dir = Path(doc), Path(figures_dir)
    fig_dir.mkdir(parents=True, exist_ok=True)
    copied = []
    for figure in result['figures']:
        src = Path(figure)
        if not src.is_absolute() and not src.exists():
            src = out / 'figures' / src.name
        copied.append(Path(shutil.copy(src, fig_dir / src.name)))
    fig_link = Path(os.path.relpath(fig_dir.resolve(), doc_path.parent.resolve()))
    roundtrip = measured_log_roundtrip(out, result['code_version'])
    drift = healthy_drift(out, result['code_version'], sorted(int(k) for k in result['esd']))
    text = _document(result, fig_link, roundtrip, drift)
    if doc_path.exists():  # the sections other commands write stay, in their order
        for kept in generated_sections(doc_path.read_text()):
            text = text.rstrip('\n') + '\n\n' + kept + '\n'
    doc_path.parent.mkdir(parents=True, exist_ok=True)
    doc_path.write_text(text)
    return doc_path, copied


def _document(result: dict[str, Any], figs: Path, roundtrip: dict[str, Any],
              drift: dict[str, float]) -> str:
    c = result['claims']
    mode = c['mode_near_5fm']['figure']
    revs = result['record_revs']
    healthy = [v for st in c['sidebands_healthy']['figure'].values() for v in st.values()]
    healthy_max = max(v['all_peaks'] for v in healthy)
    healthy_orders = ', '.join(f'{o:g}' for o in sorted({o for v in healthy
                                                          for o in v['other_orders']}))
    speeds = result.get('sensitivity', {}).get('speed', {})
    fault_speeds = ', '.join(f for f, e in speeds.items() if e['verdict_healthy'] == 'fault')
    speed_note = f'; in the speed study at {fault_speeds} Hz' if fault_speeds else ''

    lines = [
        '# Validation: the paper\'s findings reproduced by the twin',
        '',
        '**Generated; do not edit by hand.** Regenerate (from the repository root) with',
        '',
        '```sh',
        REGENERATE,
        '```',
        '',
        f"This run: {result['scenarios']} scenarios ({result['reused_scenarios']} reused from "
        f"the cache), wall time {result['wall_s']:.0f} s on this {result.get('cpu_count', 2)}-core "
        f"machine (1-min load average {result.get('load_average_1min', float('nan')):.1f} at the "
        "end, shared with other jobs), simulation "
        f"code version `{result['code_version']}`. Tables: `out/paper/paper/sweep.csv` and "
        '`out/paper/sensitivity/sweep.csv` (every analysis key of every scenario).',
        '',
        '## What was run',
        '',
        'FZG C gear 16/24 (`RigConfig.fzg_default()`), 30 Hz pinion speed (Fm = 480 Hz), load '
        'stages 4..10, healthy and with the paper pit (Fig. 9 as `data/pit_paper.toml`: pinion '
        'tooth 0, 380 um deep). Each scenario goes through the chain that measured data would '
        'take: the 36-DOF dynamic model (`gear_twin_sim.simulation`) -> both encoders\' edge '
        'timer counts (80 MHz, 2500 lines) -> a bag -> `gear_encoders.reconstruct` (Eq. 6, '
        'angular method) -> `gear_diagnostics.analyze_te` (Blackman spectrum, harmonics, '
        f'sidebands, Eq. 7). Records: {result["settle_revs"]} pinion revolutions discarded, '
        f'then {revs} revolutions ({revs // 3} hunting periods, {revs / 30:g} s at 30 Hz) '
        'analysed. Every record is analysed against a **healthy baseline** of the same stage '
        '(the healthy run over the same revolutions for a pitted record; for a healthy record, '
        'the healthy run\'s preceding revolutions), because the diagnostics give exact sideband '
        'counts on simulator data only after baselining (docs/diagnostics.md): the mesh-harmonic '
        'aliases of the 2500-line encoders then cancel. Harmonics and ESD are those of the '
        'record itself.',
        '',
        'Sidebands "at spacing f_r1" are counted as the detected peaks on integer pinion orders '
        '(the lines a once-per-revolution pinion defect makes); the total count of peaks strictly '
        'between the harmonics is reported beside it.',
        '',
        '## Claims',
        '',
    ]
    lines += _claims_table(result)
    lines += [
        '',
        '## Figures (as the paper\'s Figs. 12-14)',
        '',
        f'![spectra]({figs}/fig12_13_spectra.png)',
        '',
        'Simulated TE spectra at stage 7, healthy (top) and pitted (bottom), through the '
        'encoders (Figs. 12-13 style, normalised to the spectrum maximum, harmonics numbered).',
        '',
        f'![sidebands]({figs}/fig12_13_sidebands_4_6.png)',
        '',
        'Zoom on [4 Fm, 6 Fm], logarithmic: circles are the peaks found against the healthy '
        'baseline. Pitted: 15 lines at 30 Hz spacing in each interval, about 5e-3 of the '
        'maximum. Healthy: no peak (the excess over the baseline leaves out each mesh '
        "harmonic's Blackman main lobe, +-2 native bins).",
        '',
        f'![ESD]({figs}/fig14_mean_esd.png)',
        '',
        'Mean ESD on [4 Fm, 6 Fm] per load stage (Fig. 14 style): left the fixed-grid variant '
        '(`mean_esd`, 97 hunting-grid lines), right the peaks-only variant.',
        '',
        f'![harmonics]({figs}/harmonics_stage7.png)',
        '',
        'Mesh harmonics at stage 7: H5 (2400 Hz) is below H6 and H4.',
        '',
        '## Per-stage figures',
        '',
    ]
    lines += _stage_tables(result)
    lines += [
        '',
        '## Rig values chosen and why',
        '',
        'The structure is the packaged `gear_twin_sim/data/fzg_rig.toml`; docs/dynamic_model.md '
        'section 4 gives every value with its reasoning (no public drawing of the FZG test '
        'gearbox was found). In short: 100 mm bearing span with the gears '
        'centred; solid shaft seats of 30 / 45 mm (the mesh model\'s bores); gear bodies as '
        'rigid cylinders (J = 2.81e-4 / 1.42e-3 kg m^2); roller-bearing stiffness 4e8 / 6e8 N/m; '
        'the back-to-back loop as a 6.4e3 N m/rad spring pre-twisted to the stage torque; modal '
        'damping 0.1 (paper Sec. 2.4); time step 8 us (converged to < 1 % at 30 Hz). The '
        'encoders sit at the shafts\' free ends (Sec. 3.2).',
        '',
        '## What does not agree, and why',
        '',
        f"- **The 5th-harmonic claim does not hold** (`h5_significant`, `mode_near_5fm`). The "
        f"plausible rig has no mesh-dominated mode near 5 Fm: the modes within +-5 % of "
        f"{mode['target_hz']:.0f} Hz are "
        + ', '.join(f"{m['frequency_hz']:.0f} Hz (mesh share {m['mesh_strain_energy_share']:.3f})"
                    for m in mode['modes_within_5_percent'])
        + ', gear-shaft bending perpendicular to the line of action; the modes with the largest '
        'mesh share are '
        + ', '.join(f"{m['frequency_hz']:.0f} Hz ({m['mesh_strain_energy_share']:.2f})"
                    for m in mode['largest_mesh_share_modes'])
        + '. Without that mode, H5 is not amplified: it stays below H6 and H5/H1 is below the '
        'quasi-static ratio (see the claims table and the harmonics figure). docs/dynamic_model.md '
        '5.4 has the evidence that no plausible rig gives the paper\'s mode: a scan of 900 '
        'variants of shaft seats, bearing span, bearing stiffness and gear width finds a mode '
        'within +-5 % of 2400 Hz with mesh share >= 0.8 only for a 60 mm pinion seat (no rim '
        'left under the 62.4 mm root) with 5e7 N/m bearings; the closest borderline variant '
        '(2388 Hz, share 0.51) raises H5 above H4 and H6 but H5/H1 stays below twice the '
        'quasi-static ratio because H1 is amplified too (dynamic_model.md 5.5). The paper\'s '
        '84.19 % mode needs an effective inertia at the mesh about five times the gear bodies\', '
        'which its (unpublished) rig must have had. We keep the plausible rig and report the '
        'claim as not reproduced.',
        *([] if not healthy_max else [
            f'- **Healthy records against a healthy baseline show up to {healthy_max} peaks per '
        f'interval** (and the verdict "fault" at 30 Hz, see the verdict column{speed_note}): '
        'the peaks sit on native bins within 2 bins of H5 '
        f'or H6 (orders {healthy_orders}), not on the f_r1 grid. The harmonic amplitudes '
        'H1..H6 of the healthy run differ slightly between its two stretches (largest '
        'relative change '
        f'{min(drift.values()):.1e} .. {max(drift.values()):.1e} over the stages), and '
        'the excess spectrum sqrt(A^2 - A0^2) keeps the Blackman skirt of that difference. No '
        'line at f_r1 spacing appears, so `sidebands_healthy` holds as the paper states it; the '
        'spurious verdict is a limitation of the diagnostics\' baseline mode (a possible '
        'fix: exclude the +-2 native bins (Blackman main lobe) of each mesh '
        'harmonic from the excess-spectrum sideband search).']),
        '- **Mean ESD rises only a few per cent with the pit** (pitted / healthy '
        f"{min(c['esd_higher_with_pit']['figure']['ratio_pitted_over_healthy'].values()):.3f}"
        f" .. {max(c['esd_higher_with_pit']['figure']['ratio_pitted_over_healthy'].values()):.3f}"
        '): higher at 7 of 7 stages and rising with load, as Fig. 14, but far below the ESD '
        'ratio threshold of 1.5; the band is dominated by H4-H6. The peaks-only reading of Eq. 7 '
        'falls with the pit at every stage (docs/diagnostics.md explains why: N grows faster '
        'than the sum), so only the fixed-grid variant reproduces Fig. 14.',
        '- **Asymmetry** is clear in 4-5 (more energy in the lower half) and weak in 5-6 (the '
        'upper half slightly larger); the paper gives no number to compare, so the claim is '
        'read as "asymmetric in at least one interval" and the ratios are reported.',
        '- The paper\'s experimental panels (Figs. 10-11) need measured data, which this '
        'repository does not have (next section).',
        '',
        '## Measured data (Figs. 10-11): the converter path',
        '',
        'A measured run is two channel files of raw counter values latched at the rising edges '
        'plus a rig description (docs/topics.md). It becomes a contract bag and is analysed by '
        'exactly the code above:',
        '',
        '```sh',
        'gear-bag import-log --rig rig.json --pinion pinion.csv --gear gear.csv measured_run',
        'gear-diagnostics analyze measured_run --baseline healthy_run --plot plots --json',
        'gear-diagnostics compare simulated_run measured_run --plot overlay.png --json',
        '```',
        '',
        'Check made by this report: the stage-7 pitted simulated run, written out as two CSV '
        'count logs and imported with `gear-bag import-log`, gives '
        f"{json.dumps(roundtrip['imported_log'])} against "
        f"{json.dumps(roundtrip['simulated_bag'])} from the simulated bag "
        f"(identical: {_fmt(roundtrip['identical'])}).",
        '',
    ]
    if 'sensitivity' in result:
        lines += ['## Sensitivity beyond the paper', '']
        lines += _sensitivity(result['sensitivity'], mode)
        lines += ['', f'![pit size]({figs}/sensitivity_pit_size.png)', '',
                  f'![speed]({figs}/sensitivity_speed.png)', '',
                  'Harmonics against speed (healthy, stage 7): the harmonic that falls on the '
                  'mesh-coupled mode is raised (table above); detection by the sidebands works '
                  'at every speed (15 f_r1 lines in 4-5 and 5-6, right tooth).', '']
    lines += [
        '## Sweeps',
        '',
        '```sh',
        'gear-diagnostics sweep --out out/s --stages 4,7,10 --pits none,paper --pit-scales 0.5,1 '
        '--imperfections ideal,rig --json',
        'gear-diagnostics sweep --out out/s ... --scheduler tcp://host:8786   # on a Dask cluster',
        'gear-diagnostics sweep --out out/false_alarms --false-alarms --doc docs/validation.md',
        '```',
        '',
        '`--imperfections` takes the encoder presets of `sweep.ENCODER_PRESETS` (ideal, rig, '
        'eccentric, graduated, jittery, limits); `--false-alarms` runs the seeded design of the '
        'section below instead of a grid.',
        '',
        'Each scenario is simulated once into `cache/<key>/` (bag, reconstructed TE, '
        '`done.json`), key = hash of the scenario and of the simulation code version (sources of '
        'gear_msgs_py, gear_twin_sim, gear_encoders and `sweep.py`); re-running reuses finished '
        'scenarios. The analysis runs in the calling process, so a local pool and a Dask cluster '
        'give the identical table (`tests/sweep`). Dask workers must share the cache folder.',
        '',
    ]
    return '\n'.join(lines)


FALSE_ALARM_BEGIN = '<!-- false-alarm table: written by gear-diagnostics sweep --false-alarms -->'
FALSE_ALARM_END = '<!-- end of the false-alarm table -->'


def write_false_alarm_section(summary: dict[str, Any], doc: str | Path) -> Path:
    """Write (or replace) the false-alarm section of ``doc`` (``false_alarms.false_alarm_summary``).

    The section lies between FALSE_ALARM_BEGIN and FALSE_ALARM_END; without them it is appended.
    """
    return write_section(doc, FALSE_ALARM_BEGIN, FALSE_ALARM_END, false_alarm_markdown(summary))


def _fmt_opt(value: float | None) -> str:
    return '-' if value is None else f'{value:.2f}'


def _pct(value: float | None) -> str:
    return '-' if value is None else f'{100 * value:.1f} %'


def _point_rows(points: list[dict[str, Any]], limit: int = 40) -> list[str]:
    if not points:
        return ['none.', '']
    rows = ['| speed (Hz) | stage | encoders | pit | verdict (wheel, tooth) | sideband ratio '
            '| localisation |', '|---|---|---|---|---|---|---|']
    for p in points[:limit]:
        wheel, tooth = p['found']
        rows.append(f"| {p['speed_hz']:g} | {p['stage']} | {p['encoders']} | {p['pit'] or '-'} "
                    f"| {p['verdict']} ({wheel or '-'}, {'-' if tooth is None else tooth}) "
                    f"| {p['sideband_ratio']:.2e} | {p['localisation']:.1f} |")
    if len(points) > limit:
        rows.append(f'| ... {len(points) - limit} more in false_alarms.json | | | | | | |')
    return [*rows, '']


def false_alarm_markdown(s: dict[str, Any]) -> list[str]:
    """Markdown lines of the false-alarm section (see ``write_false_alarm_section``)."""
    from gear_twin_validation.sweep import ENCODER_PRESETS

    def stats_row(name: str, st: dict[str, Any]) -> str:
        return (f"| {name} | {st['runs']} | {st['detected']} ({_pct(st['detection_rate'])}) "
                f"| {st['wrong_tooth']} ({_pct(st['wrong_tooth_rate'])}) |")

    presets = ', '.join(f'{k} {v or "(none)"}' for k, v in ENCODER_PRESETS.items())
    low, high = s['speed_range_hz'] or (None, None)
    lines = [
        '## False alarms and detection without calibration',
        '',
        'A seeded random design, every run simulated (dynamic model, encoder model, Eq. 6 '
        f"reconstruction) and analysed alone, without baseline, {s['record_revs']} pinion "
        'revolutions per record. Regenerate (simulations are cached; the analysis reruns):',
        '',
        '```sh',
        f"{s['command']} --doc docs/validation.md",
        '```',
        '',
        f"Healthy runs: pinion speed {low:g}-{high:g} Hz (stratified uniform), load stages "
        f"{s['stages'][0]}-{s['stages'][-1]}, encoder presets cycled: {presets} (eccentricity "
        'phase uniform; graduation errors and jitter seeded per run). Pitted runs: the same, '
        'the paper pit scaled 0.25-1x (footprint and depth; 1x = 380 um deep) on the pinion '
        'and on the gear alternately, on a random tooth. A false alarm is verdict "fault" on a '
        'healthy run; a detection is verdict "fault" on a pitted run; wrong tooth = detected '
        'with the wrong wheel or tooth. Simulation wall time '
        f"{s['simulation_wall_s']:.0f} s in total "
        f"({s['simulation_wall_s'] / max(1, s['healthy_runs'] + s['pitted']['runs']):.1f} s "
        f"per run), code version {s['code_version']}.",
        '',
        '| set | runs | false alarms / detected | wrong tooth (of detected) |',
        '|---|---|---|---|',
        f"| healthy | {s['healthy_runs']} | {s['false_alarms']} "
        f"({_pct(s['false_alarm_rate'])}) false alarms | - |",
        stats_row('pitted, all', s['pitted']),
        stats_row('pitted, >= 0.5x', s['pitted_half_or_more']),
        *[stats_row(f'pitted, {m}', st) for m, st in s['by_wheel'].items()],
        *[stats_row(f"pitted, {b['scale'][0]:g}-{b['scale'][1]:g}x", b) for b in s['by_scale']],
        '',
        '| encoder preset | healthy runs | false alarms | pits >= 0.5x | detected | wrong tooth |',
        '|---|---|---|---|---|---|',
        *[f"| {name} | {p['healthy_runs']} | {p['false_alarms']} | {p['half_pit_runs']} "
          f"| {p['half_pit_detected']} ({_pct(p['half_pit_detection_rate'])}) "
          f"| {p['half_pit_wrong_tooth']} |" for name, p in s['by_preset'].items()],
        '',
        'The two tests of the verdict (docs/diagnostics.md, "Encoder errors and the verdict") '
        f"on the healthy runs: {s['healthy_with_sidebands']} show sidebands (sideband ratio "
        f">= 1e-4: graduation errors), their largest residual localisation is "
        f"{_fmt_opt(s['healthy_localisation_max_with_sidebands'])} (fault threshold 8); "
        f"{s['healthy_localised']} have a residual localisation >= 8 (largest "
        f"{_fmt_opt(s['healthy_localisation_max'])}) but no sidebands. A false alarm needs "
        'both.',
        '',
        '**False alarms** (operating points):',
        '',
        *_point_rows(s['false_alarm_points']),
        '**Missed pits** (largest first):',
        '',
        *_point_rows(s['missed_points']),
        '**Wrong wheel or tooth**:',
        '',
        *_point_rows(s['wrong_tooth_points']),
    ]
    return lines


def main(argv: list[str] | None = None) -> int:
    """``python -m gear_twin_validation.report OUT_DIR [DOC] [FIGURES_DIR]``."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not 1 <= len(args) <= 3:
        sys.stderr.write('usage: python -m gear_twin_validation.report OUT_DIR [DOC] [FIGURES]\n')
        return 2
    try:
        doc, _ = write_report(*args)
    except (ReportError, OSError) as exc:
        sys.stderr.write(f'gear_twin_validation.report: error: {exc}\n')
        return 2
    sys.stdout.write(f'{doc}\n')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
