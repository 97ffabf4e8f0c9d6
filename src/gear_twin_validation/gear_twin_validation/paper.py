"""Reproduction of the paper's simulated findings (Sec. 4, Figs. 12-14) and sensitivity studies.

`run_paper` runs the paper's sweep (FZG C gear, 30 Hz, load stages 4..10, healthy and with
the paper pit on pinion tooth 0) through the same chain that measured data would take
(simulate -> bag -> reconstruct, Eq. 6 -> analyse, Sec. 4.2-4.3 and Eq. 7) and checks each
claim with the measured figure:

- ``h5_significant``: H5 > H4 and H5 > H6 and H5/H1 >= 2 x the quasi-static (mesh core) H5/H1,
  healthy and pitted, at every stage;
- ``mode_near_5fm``: a mode within +-5 % of 5 Fm with mesh strain-energy share >= 0.80
  (paper: 84.19 %);
- ``sidebands_pitted``: 15 sidebands at spacing f_r1 strictly between H4-H5 and H5-H6 with the
  pit; ``sidebands_healthy``: none without it (both against a healthy baseline record);
- ``sideband_asymmetry``: lower vs upper half energy of each interval, asymmetric when the
  ratio is outside 0.8 .. 1.25 in 4-5 or 5-6 at every stage;
- ``esd_higher_with_pit``: fixed-grid mean ESD on [4 Fm, 6 Fm] higher with the pit at every
  stage (7 of 7); ``esd_rises_with_load``: its trend; ``esd_peaks_higher_with_pit``: the
  peaks-only variant beside it.

Sidebands "at spacing f_r1" are counted as the detected peaks on integer pinion orders (the
lines a pinion defect produces); the total count of peaks strictly between the harmonics is
reported beside it, with the lines that are not on integer orders.

Every run and the modal claim use one rig file (``rig_file``, ``paper --config``: the packaged
``fzg_rig`` by default, or e.g. ``fzg_rig_paper_emulation``, docs/calibration.md).

`sensitivity_scenarios` adds the studies beyond the paper: pit size at stages 4, 7, 10 with
encoder imperfections on, speed 10-50 Hz, and the pit on a gear tooth.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gear_twin_validation.sweep import (
    DEFAULT_RIG,
    RIG_IMPERFECTIONS,
    Scenario,
    ScenarioRecords,
    SweepResult,
    grid,
    run_sweep,
    simulate_scenarios,
)

PAPER_STAGES = (4, 5, 6, 7, 8, 9, 10)
PAPER_SPEED_HZ = 30.0
PAPER_MESH_SHARE = 0.8419
MESH_SHARE_CLAIM = 0.80
MODE_BAND = 0.05
RECORD_REVS = 30
SETTLE_REVS = 3
SIZE_STAGES = (4, 7, 10)
PIT_SCALES = (0.1, 0.25, 0.5, 0.75, 1.0)
SPEEDS_HZ = (10.0, 20.0, 30.0, 40.0, 50.0)
QS_POSITIONS = 800
METRIC_DETECTION_RATIO = 1.5
SIDEBAND_INTERVALS = ('4-5', '5-6')
ASYMMETRY_RATIO = 1.25


@dataclass(frozen=True)
class PaperRun:
    """Outputs of `run_paper`: the JSON object and the sweeps behind it."""

    result: dict[str, Any]
    paper: SweepResult
    sensitivity: SweepResult | None


def paper_scenarios(record_revs: int = RECORD_REVS, rig_file: str = DEFAULT_RIG
                    ) -> list[Scenario]:
    """The paper's grid: 30 Hz, stages 4..10, healthy and the paper pit on pinion tooth 0."""
    return grid(load_stages=PAPER_STAGES, speeds_hz=(PAPER_SPEED_HZ,), pits=('none', 'paper'),
                record_revs=record_revs, settle_revs=SETTLE_REVS, rig_file=rig_file)


def sensitivity_scenarios(record_revs: int = RECORD_REVS, rig_file: str = DEFAULT_RIG
                          ) -> list[Scenario]:
    """Pit size (imperfect encoders), speed 10-50 Hz and a gear-tooth pit."""
    imperf = dict(RIG_IMPERFECTIONS)
    size = grid(load_stages=SIZE_STAGES, pits=('none', 'paper'), pit_scales=PIT_SCALES,
                imperfections=(imperf,), record_revs=record_revs, settle_revs=SETTLE_REVS,
                rig_file=rig_file)
    speed = grid(speeds_hz=SPEEDS_HZ, pits=('none', 'paper'), record_revs=record_revs,
                 settle_revs=SETTLE_REVS, rig_file=rig_file)
    gear = grid(load_stages=SIZE_STAGES, pits=('none', 'paper'), pit_members=('gear',),
                record_revs=record_revs, settle_revs=SETTLE_REVS, rig_file=rig_file)
    out: list[Scenario] = []
    for s in size + speed + gear:
        if s not in out:
            out.append(s)
    return out


def quasi_static_h5_ratio(load_stage: int, positions: int = QS_POSITIONS) -> dict[str, float]:
    """H1..H6 of the mesh core's quasi-static healthy TE (Eq. 1, 4-5) over one revolution.

    A healthy TE repeats every mesh period, so the plain DFT of one pinion revolution sampled at
    ``positions`` angles gives harmonic k at bin k Z1 exactly.
    """
    from gear_twin_sim.gear_config import load_gear_config
    from gear_twin_sim.mesh.model import MeshModel
    from gear_twin_sim.mesh.static import load_stage_torque_nm, quasi_static_te

    config = load_gear_config(None)
    model = MeshModel.from_config(config)
    teeth = config.pair.pinion_teeth
    angles = np.arange(positions) * 2.0 * np.pi / positions
    te = quasi_static_te(model, load_stage_torque_nm(load_stage), angles).te_um
    spectrum = 2.0 * np.abs(np.fft.rfft(te - te.mean())) / positions
    h = {f'h{k}_um': float(spectrum[k * teeth]) for k in range(1, 7)}
    h['h5_over_h1'] = h['h5_um'] / h['h1_um']
    return h


def mode_near(frequency_hz: float, load_stage: int, rig_file: str = DEFAULT_RIG
              ) -> dict[str, Any]:
    """Modes of the averaged system within +-5 % of a frequency, and their mesh share."""
    from gear_twin_sim.dynamics.modal import modal_analysis
    from gear_twin_sim.dynamics.rig_model import load_rig_model
    from gear_twin_sim.dynamics.system import DynamicSystem
    from gear_twin_sim.gear_config import load_gear_config
    from gear_twin_sim.mesh.model import MeshModel
    from gear_twin_sim.mesh.static import load_stage_torque_nm

    rig = load_rig_model(None if rig_file == DEFAULT_RIG else rig_file)
    system = DynamicSystem(rig, MeshModel.from_config(load_gear_config(None)),
                           load_stage_torque_nm(load_stage))
    modes = modal_analysis(system).to_list()
    near = [{'frequency_hz': m['frequency_hz'],
             'mesh_strain_energy_share': m['mesh_strain_energy_share']}
            for m in modes if abs(m['frequency_hz'] / frequency_hz - 1.0) <= MODE_BAND]
    top = sorted(modes, key=lambda m: -m['mesh_strain_energy_share'])[:3]
    return {
        'target_hz': frequency_hz,
        'modes_within_5_percent': near,
        'best_mesh_share_within_5_percent': max(
            (m['mesh_strain_energy_share'] for m in near), default=0.0),
        'largest_mesh_share_modes': [
            {'frequency_hz': m['frequency_hz'],
             'mesh_strain_energy_share': m['mesh_strain_energy_share']} for m in top],
    }


def pinion_order_lines(records: ScenarioRecords, interval: str) -> dict[str, Any]:
    """Sideband peaks of an interval split into integer pinion orders (spacing f_r1) and others."""
    side = records.analysis.sidebands[interval]
    orders = np.asarray(side.orders, dtype=float)
    integer = np.abs(orders - np.rint(orders)) < 1e-6
    lines = orders[integer]
    spacing = float(np.median(np.diff(lines))) * records.analysis.pinion_rotation_hz \
        if lines.size > 1 else None
    return {
        'count': int(integer.sum()),
        'spacing_hz': spacing,
        'all_peaks': int(side.count),
        'other_orders': [round(float(o), 4) for o in orders[~integer]],
    }


def _asymmetry(records: ScenarioRecords) -> dict[str, Any]:
    out = {}
    for name in SIDEBAND_INTERVALS:
        side = records.analysis.sidebands[name]
        ratio = side.lower_energy / side.upper_energy if side.upper_energy > 0 else None
        out[name] = {'lower_energy': side.lower_energy, 'upper_energy': side.upper_energy,
                     'lower_over_upper': ratio}
    return out


def _spearman(x: list[float], y: list[float]) -> float:
    from scipy.stats import spearmanr

    return float(spearmanr(x, y).statistic)


def paper_claims(result: SweepResult, stages: tuple[int, ...] = PAPER_STAGES,
                 speed_hz: float = PAPER_SPEED_HZ, rig_file: str = DEFAULT_RIG
                 ) -> dict[str, Any]:
    """The claims, ESD and harmonics objects of the ``paper`` JSON from the paper's sweep."""
    runs = {(s, pit): result.find(load_stage=s, pinion_speed_hz=speed_hz, pit=pit,
                                  pit_member='pinion', pit_scale=1.0,
                                  encoder_imperfections=())
            for s in stages for pit in ('none', 'paper')}
    names = {'none': 'healthy', 'paper': 'pitted'}
    harmonics = {str(s): {names[p]: list(runs[s, p].analysis.harmonic_amplitudes)
                          for p in ('none', 'paper')} for s in stages}
    esd = {str(s): {names[p]: runs[s, p].analysis.mean_esd for p in ('none', 'paper')}
           for s in stages}
    esd_peaks = {str(s): {names[p]: runs[s, p].analysis.mean_esd_peaks
                          for p in ('none', 'paper')} for s in stages}
    claims: dict[str, Any] = {}

    h5: dict[str, Any] = {}
    h5_holds = True
    for s in stages:
        qs = quasi_static_h5_ratio(s)
        entry: dict[str, Any] = {'quasi_static_h5_over_h1': qs['h5_over_h1']}
        for p in ('none', 'paper'):
            h = runs[s, p].analysis.harmonic_amplitudes
            ratio = h[4] / h[0]
            ok = bool(h[4] > h[3] and h[4] > h[5] and ratio >= 2.0 * qs['h5_over_h1'])
            h5_holds &= ok
            entry[names[p]] = {'h4': h[3], 'h5': h[4], 'h6': h[5], 'h5_over_h1': ratio,
                               'h5_above_h4_and_h6': bool(h[4] > h[3] and h[4] > h[5]),
                               'holds': ok}
        h5[str(s)] = entry
    claims['h5_significant'] = {'holds': h5_holds, 'figure': h5}

    fm = runs[stages[0], 'none'].analysis.mesh_frequency_hz
    mode = mode_near(5.0 * fm, 7, rig_file)
    mode['paper_mesh_share'] = PAPER_MESH_SHARE
    claims['mode_near_5fm'] = {
        'holds': bool(mode['best_mesh_share_within_5_percent'] >= MESH_SHARE_CLAIM),
        'figure': mode}

    pitted_lines = {str(s): {i: pinion_order_lines(runs[s, 'paper'], i)
                             for i in SIDEBAND_INTERVALS} for s in stages}
    teeth = runs[stages[0], 'none'].analysis.facts.pinion_teeth
    f_r1 = runs[stages[0], 'none'].analysis.pinion_rotation_hz
    claims['sidebands_pitted'] = {
        'holds': all(v['count'] == teeth - 1 and v['spacing_hz'] is not None
                     and abs(v['spacing_hz'] - f_r1) < 0.01 * f_r1
                     for st in pitted_lines.values() for v in st.values()),
        'figure': pitted_lines}
    healthy_lines = {str(s): {i: pinion_order_lines(runs[s, 'none'], i)
                              for i in SIDEBAND_INTERVALS} for s in stages}
    claims['sidebands_healthy'] = {
        'holds': all(v['count'] == 0 for st in healthy_lines.values() for v in st.values()),
        'figure': healthy_lines}
    asym = {str(s): _asymmetry(runs[s, 'paper']) for s in stages}
    # asymmetric: lower / upper half energy outside 0.8 .. 1.25 in at least one interval
    claims['sideband_asymmetry'] = {
        'holds': all(any(v['lower_over_upper'] is not None
                         and abs(math.log(v['lower_over_upper'])) > math.log(ASYMMETRY_RATIO)
                         for v in st.values()) for st in asym.values()),
        'figure': asym}

    higher = [s for s in stages if esd[str(s)]['pitted'] > esd[str(s)]['healthy']]
    claims['esd_higher_with_pit'] = {
        'holds': len(higher) == len(stages),
        'figure': {'stages_higher': len(higher), 'of': len(stages),
                   'ratio_pitted_over_healthy': {
                       str(s): esd[str(s)]['pitted'] / esd[str(s)]['healthy'] for s in stages}}}
    trend = {names[p]: _spearman(list(stages), [esd[str(s)][names[p]] for s in stages])
             for p in ('none', 'paper')}
    claims['esd_rises_with_load'] = {
        'holds': trend['pitted'] > 0.0,
        'figure': {'spearman_vs_stage': trend,
                   'stage_10_over_stage_4': {
                       names[p]: esd[str(stages[-1])][names[p]] / esd[str(stages[0])][names[p]]
                       for p in ('none', 'paper')}}}
    higher_peaks = [s for s in stages
                    if esd_peaks[str(s)]['pitted'] > esd_peaks[str(s)]['healthy']]
    claims['esd_peaks_higher_with_pit'] = {
        'holds': len(higher_peaks) == len(stages),
        'figure': {'stages_higher': len(higher_peaks), 'of': len(stages)}}
    verdicts = {str(s): {names[p]: [runs[s, p].analysis.verdict, runs[s, p].analysis.faulty_wheel,
                                    runs[s, p].analysis.faulty_tooth] for p in ('none', 'paper')}
                for s in stages}
    return {'claims': claims, 'esd': esd, 'esd_peaks': esd_peaks, 'harmonics': harmonics,
            'verdicts': verdicts}


def _metrics_of(records: ScenarioRecords) -> dict[str, float]:
    out = {}
    for wheel, metrics in records.analysis.to_dict()['metrics'].items():
        for name, value in metrics.items():
            if isinstance(value, int | float) and value is not None and math.isfinite(value):
                out[f'{wheel}.{name}'] = float(value)
    return out


def sensitivity_summary(result: SweepResult) -> dict[str, Any]:
    """Detection against pit size, speed and wheel (the ``sensitivity`` JSON object).

    Detection: sidebands = verdict 'fault' on the right wheel (against the healthy baseline);
    mean ESD = mean_esd_abs / baseline's >= 1.5 (the verdict's ESD criterion, Fig. 14);
    a condition metric = value / healthy value >= 1.5, for the metric that detects the
    smallest pit (ties: larger ratio at that size).
    """
    imperf = tuple(sorted(dict(RIG_IMPERFECTIONS).items()))
    size: dict[str, Any] = {}
    for stage in SIZE_STAGES:
        healthy = result.find(load_stage=stage, pinion_speed_hz=PAPER_SPEED_HZ, pit='none',
                              encoder_imperfections=imperf)
        base_metrics = _metrics_of(healthy)
        rows = []
        for scale in PIT_SCALES:
            rec = result.find(load_stage=stage, pinion_speed_hz=PAPER_SPEED_HZ, pit='paper',
                              pit_member='pinion', pit_scale=scale, encoder_imperfections=imperf)
            a = rec.analysis
            metrics = _metrics_of(rec)
            ratios = {k: metrics[k] / v for k, v in base_metrics.items()
                      if k in metrics and v > 0}
            rows.append({
                'pit_scale': scale,
                'max_depth_um': scale * 380.0,
                'verdict': a.verdict, 'faulty_wheel': a.faulty_wheel,
                'faulty_tooth': a.faulty_tooth,
                'sideband_detected': a.verdict == 'fault' and a.faulty_wheel == 'pinion',
                'sideband_ratio': a.sideband_ratio,
                'esd_ratio': a.esd_ratio,
                'esd_detected': a.esd_ratio is not None and a.esd_ratio >= 1.5,
                'mean_esd_over_healthy': a.mean_esd / healthy.analysis.mean_esd,
                'metric_ratios': ratios,
            })
        best_name, best_scale = None, None
        for name in sorted({k for r in rows for k in r['metric_ratios']}):
            found = [r['pit_scale'] for r in rows
                     if r['metric_ratios'].get(name, 0.0) >= METRIC_DETECTION_RATIO]
            smallest = min(found) if found else None
            if smallest is not None and (best_scale is None or smallest < best_scale):
                best_name, best_scale = name, smallest
        size[str(stage)] = {
            'rows': rows,
            'smallest_scale_sidebands': min((r['pit_scale'] for r in rows
                                             if r['sideband_detected']), default=None),
            'smallest_scale_mean_esd': min((r['pit_scale'] for r in rows
                                            if r['esd_detected']), default=None),
            'best_metric': best_name,
            'smallest_scale_best_metric': best_scale,
        }
    speed = {}
    for f in SPEEDS_HZ:
        healthy = result.find(load_stage=7, pinion_speed_hz=f, pit='none',
                              encoder_imperfections=())
        pitted = result.find(load_stage=7, pinion_speed_hz=f, pit='paper', pit_member='pinion',
                             pit_scale=1.0, encoder_imperfections=())
        speed[f'{f:g}'] = {
            'mesh_frequency_hz': pitted.analysis.mesh_frequency_hz,
            'harmonics_healthy': list(healthy.analysis.harmonic_amplitudes),
            'harmonics_pitted': list(pitted.analysis.harmonic_amplitudes),
            'dominant_harmonic_healthy': healthy.analysis.dominant_harmonic,
            'verdict_pitted': [pitted.analysis.verdict, pitted.analysis.faulty_wheel,
                               pitted.analysis.faulty_tooth],
            'verdict_healthy': healthy.analysis.verdict,
            'sidebands_pitted': {i: pinion_order_lines(pitted, i) for i in SIDEBAND_INTERVALS},
            'mean_esd': {'healthy': healthy.analysis.mean_esd, 'pitted': pitted.analysis.mean_esd},
        }
    gear = {}
    for stage in SIZE_STAGES:
        rec = result.find(load_stage=stage, pinion_speed_hz=PAPER_SPEED_HZ, pit='paper',
                          pit_member='gear', encoder_imperfections=())
        healthy = result.find(load_stage=stage, pinion_speed_hz=PAPER_SPEED_HZ, pit='none',
                              encoder_imperfections=())
        a = rec.analysis
        gear[str(stage)] = {
            'verdict': a.verdict, 'faulty_wheel': a.faulty_wheel, 'faulty_tooth': a.faulty_tooth,
            'sidebands': {i: {'count': a.sidebands[i].count,
                              'spacing_hz': a.sidebands[i].spacing_hz}
                          for i in SIDEBAND_INTERVALS},
            'esd_ratio': a.esd_ratio,
            'mean_esd_over_healthy': a.mean_esd / healthy.analysis.mean_esd,
        }
    return {'pit_size': size, 'speed': speed, 'gear_pit': gear,
            'imperfections': dict(RIG_IMPERFECTIONS)}


def run_paper(
    out_dir: str | Path,
    cache_dir: str | Path | None = None,
    scheduler: Any = None,
    workers: int | None = None,
    sensitivity: bool = True,
    record_revs: int = RECORD_REVS,
    show_progress: bool = True,
    rig_file: str = DEFAULT_RIG,
) -> PaperRun:
    """Run the paper's sweep (and the sensitivity sweep), write tables, figures and JSON.

    Args:
        out_dir: output folder: ``paper/sweep.csv``, ``sensitivity/sweep.csv``, ``figures/``,
            ``paper.json``.
        cache_dir: scenario cache (default ``out_dir/cache``).
        scheduler: None (local pool) or a Dask scheduler address / Client.
        workers: local pool size.
        sensitivity: also run the studies beyond the paper.
        record_revs: pinion revolutions per record (whole hunting periods).
        show_progress: progress bars on stderr.
        rig_file: the rig of every run and of the modal claim (packaged name or path).

    Returns:
        The JSON object and both sweeps.
    """
    import json

    from gear_twin_validation.paper_figures import paper_figures, sensitivity_figures

    start = time.perf_counter()
    out = Path(out_dir)
    cache = Path(cache_dir) if cache_dir is not None else out / 'cache'
    # both grids in one pool: it starts once and its groups span both sweeps; the two
    # run_sweep calls then find every simulation in the cache
    scenarios = paper_scenarios(record_revs, rig_file)
    if sensitivity:
        scenarios = [*scenarios, *(s for s in sensitivity_scenarios(record_revs, rig_file)
                                   if s not in scenarios)]
    done = simulate_scenarios(scenarios, cache, baseline=True, workers=workers,
                              scheduler=scheduler, show_progress=show_progress)
    paper = run_sweep(paper_scenarios(record_revs, rig_file), cache, out / 'paper',
                      baseline=True, workers=workers, scheduler=scheduler,
                      show_progress=show_progress)
    result = paper_claims(paper, rig_file=rig_file)
    sens = None
    if sensitivity:
        sens = run_sweep(sensitivity_scenarios(record_revs, rig_file), cache,
                         out / 'sensitivity', baseline=True, workers=workers,
                         scheduler=scheduler, show_progress=show_progress)
        result['sensitivity'] = sensitivity_summary(sens)
    figures = paper_figures(paper, result, out / 'figures')
    if sens is not None:
        figures += sensitivity_figures(result['sensitivity'], out / 'figures')
    result['figures'] = [str(p) for p in figures]
    result['tables'] = [str(paper.table_path)] + ([str(sens.table_path)] if sens else [])
    result['scenarios'] = len(paper.records) + (len(sens.records) if sens else 0)
    result['reused_scenarios'] = sum(1 for r in done if r.get('reused'))
    result['code_version'] = paper.code_version
    result['record_revs'] = record_revs
    result['rig_file'] = rig_file
    result['settle_revs'] = SETTLE_REVS
    result['wall_s'] = time.perf_counter() - start
    result['load_average_1min'] = os.getloadavg()[0]
    result['cpu_count'] = os.cpu_count()
    (out / 'paper.json').write_text(json.dumps(_finite(result), indent=1))
    return PaperRun(result, paper, sens)


def _finite(value: Any) -> Any:
    """JSON-safe copy: NaN and infinities become None."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {str(k): _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    if isinstance(value, np.generic):
        return _finite(value.item())
    return value
