"""Sub-commands ``sweep``, ``paper`` and ``report`` of gear-diagnostics (docs/validation.md).

gear_diagnostics' CLI (``gear_diagnostics.cli.main``) finds this module through the
entry-point group ``gear_diagnostics.commands`` (declared in setup.py), so the diagnosis core
needs neither this package nor the simulator it drives.

    gear-diagnostics sweep --out DIR [--stages 4,7] [--speeds 30] [--pits none,paper]
                           [--pit-members pinion] [--pit-teeth 0] [--pit-scales 1]
                           [--imperfections ideal|rig] [--seeds 0] [--revs 30] [--settle-revs 3]
                           [--cache DIR] [--workers N | --scheduler tcp://host:port]
                           [--no-baseline] [--no-progress] [--json]
    gear-diagnostics sweep --out DIR --false-alarms [--healthy 200] [--faulty 200]
                           [--design-seed 0] [--revs 30] [--doc docs/validation.md] ...
    gear-diagnostics paper [--out DIR] [--config RIG] [--no-sensitivity] [--revs 30]
                           [--cache DIR] [--workers N | --scheduler tcp://host:port] [--json]
    gear-diagnostics report OUT_DIR [--doc docs/validation.md] [--figures docs/figures] [--json]

Each command's ``func`` returns the JSON object that ``cli.main`` prints with ``--json``.
Without ``--json`` it prints a short summary itself and exits 0 (``cli.main``'s plain-text
printer knows only ``analyze`` and ``compare``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

DEFAULT_RIG = 'fzg_rig'


def _list(kind: type) -> Any:
    def parse(text: str) -> list[Any]:
        try:
            return [kind(item) for item in text.split(',') if item.strip()]
        except ValueError:
            raise argparse.ArgumentTypeError(
                f'expected a comma-separated list of {kind.__name__}, got {text!r}') from None
    return parse


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add this group's sub-commands to `subparsers` (each sets `func(args) -> dict`)."""
    sweep = subparsers.add_parser('sweep', help='run a grid of simulated scenarios')
    sweep.add_argument('--out', required=True, metavar='DIR', help='table and plots folder')
    sweep.add_argument('--stages', type=_list(int), default=[7], help='load stages, e.g. 4,7,10')
    sweep.add_argument('--speeds', type=_list(float), default=[30.0], help='pinion speeds, Hz')
    sweep.add_argument('--pits', type=_list(str), default=['none', 'paper'],
                       help='none and/or paper')
    sweep.add_argument('--pit-members', type=_list(str), default=['pinion'])
    sweep.add_argument('--pit-teeth', type=_list(int), default=[0])
    sweep.add_argument('--pit-scales', type=_list(float), default=[1.0],
                       help='pit footprint and depth scale (1 = paper pit)')
    sweep.add_argument('--imperfections', type=_list(str), default=['ideal'],
                       help='encoder presets: ideal, rig (eccentricity 3e-4 rad, graduation '
                       '1e-5 rad), eccentric (5e-4 rad), graduated (2e-5 rad RMS), jittery '
                       '(5 ns RMS), limits (all three)')
    sweep.add_argument('--seeds', type=_list(int), default=[0])
    sweep.add_argument('--revs', type=int, default=30, help='pinion revolutions per record')
    sweep.add_argument('--settle-revs', type=int, default=3)
    _common(sweep)
    sweep.add_argument('--no-baseline', action='store_true',
                       help='analyse each record alone (no healthy baseline)')
    sweep.add_argument('--false-alarms', action='store_true',
                       help='instead of the grid: a seeded random design of healthy and pitted '
                       'runs over 10-50 Hz, stages 4-10, every encoder preset, pits 0.25-1x '
                       'on both wheels, analysed without baseline; rates in false_alarms.json')
    sweep.add_argument('--healthy', type=int, default=200, help='--false-alarms: healthy runs')
    sweep.add_argument('--faulty', type=int, default=200, help='--false-alarms: pitted runs')
    sweep.add_argument('--design-seed', type=int, default=0, help='--false-alarms: design seed')
    sweep.add_argument('--doc', metavar='FILE.md',
                       help='--false-alarms: write the false-alarm section into this document')
    sweep.set_defaults(func=cmd_sweep)

    paper = subparsers.add_parser('paper', help="reproduce the paper's claims (Figs. 12-14)")
    paper.add_argument('--out', default=None, metavar='DIR',
                       help='output folder (default out/paper, out/paper_<rig> with --config)')
    paper.add_argument('--config', metavar='RIG', default=None,
                       help='rig of every run: packaged name (fzg_rig, fzg_rig_paper_emulation)'
                            ' or TOML path (default fzg_rig)')
    paper.add_argument('--revs', type=int, default=30, help='pinion revolutions per record')
    paper.add_argument('--no-sensitivity', action='store_true',
                       help='skip the pit size / speed / gear pit studies')
    _common(paper)
    paper.set_defaults(func=cmd_paper)

    report = subparsers.add_parser('report', help='write docs/validation.md from a paper run')
    report.add_argument('out', metavar='OUT_DIR', help='the --out folder of a paper run')
    report.add_argument('--doc', default='docs/validation.md')
    report.add_argument('--figures', default='docs/figures')
    report.add_argument('--json', action='store_true', help='print one JSON object')
    report.set_defaults(func=cmd_report)


def _common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--cache', metavar='DIR', help='scenario cache (default OUT/cache)')
    parser.add_argument('--workers', type=int, help='local process pool size (default: cores)')
    parser.add_argument('--scheduler', metavar='tcp://host:port',
                        help='run the simulations on this Dask scheduler instead')
    parser.add_argument('--no-progress', action='store_true')
    parser.add_argument('--json', action='store_true', help='print one JSON object')


def _finish(args: argparse.Namespace, result: dict[str, Any], summary: str) -> dict[str, Any]:
    """Return the JSON object (``--json``) or print the summary and exit 0."""
    if args.json:
        return result
    sys.stdout.write(summary + '\n')
    raise SystemExit(0)


def _check_pool(args: argparse.Namespace) -> None:
    from gear_twin_validation.sweep import SweepError

    if args.workers is not None and args.workers < 1:
        raise SweepError(f'--workers must be >= 1, got {args.workers}')
    if args.workers is not None and args.scheduler:
        raise SweepError('give either --workers (local pool) or --scheduler (Dask), not both')


def cmd_sweep(args: argparse.Namespace) -> dict[str, Any]:
    """Run ``sweep``; return {table, plots, scenarios, reused, code_version, rows}."""
    from gear_twin_validation.sweep import ENCODER_PRESETS, SweepError, grid, plot_sweep, run_sweep

    _check_pool(args)
    if args.false_alarms:
        return cmd_false_alarms(args)
    if args.doc:
        raise SweepError('--doc needs --false-alarms')
    choices = ENCODER_PRESETS
    unknown = [i for i in args.imperfections if i not in choices]
    if unknown:
        raise SweepError(f'--imperfections must be among {list(choices)}, got {unknown}')
    scenarios = grid(args.stages, args.speeds, args.pits, args.pit_members, args.pit_teeth,
                     args.pit_scales, [choices[i] for i in args.imperfections], args.seeds,
                     args.revs, args.settle_revs)
    out = Path(args.out)
    result = run_sweep(scenarios, args.cache or out / 'cache', out,
                       baseline=not args.no_baseline, workers=args.workers,
                       scheduler=args.scheduler, show_progress=not args.no_progress)
    plots = plot_sweep(result, out / 'plots')
    out_json = {'table': str(result.table_path), 'plots': [str(p) for p in plots],
                'scenarios': len(result.records), 'reused': result.reused,
                'code_version': result.code_version, 'rows': result.rows()}
    lines = [f'{len(result.records)} scenarios ({result.reused} simulations reused), '
             f'table {result.table_path}']
    for r in result.records:
        a = r.analysis
        lines.append(f'{r.scenario.label()}: {a.verdict} ({a.faulty_wheel}, {a.faulty_tooth}), '
                     f"mean ESD {a.mean_esd:.4g}, sidebands 4-5 {a.sidebands['4-5'].count}, "
                     f"5-6 {a.sidebands['5-6'].count}")
    return _finish(args, out_json, '\n'.join(lines))


def cmd_false_alarms(args: argparse.Namespace) -> dict[str, Any]:
    """Run ``sweep --false-alarms``; return the rates (``false_alarms.false_alarm_summary``)."""
    import json

    from gear_twin_validation.false_alarms import FalseAlarmDesign, false_alarm_summary
    from gear_twin_validation.report import write_false_alarm_section
    from gear_twin_validation.sweep import run_sweep

    design = FalseAlarmDesign(healthy=args.healthy, faulty=args.faulty, seed=args.design_seed,
                              record_revs=args.revs, settle_revs=args.settle_revs)
    out = Path(args.out)
    result = run_sweep(design.scenarios(), args.cache or out / 'cache', out, baseline=False,
                       workers=args.workers, scheduler=args.scheduler,
                       show_progress=not args.no_progress)
    summary = false_alarm_summary(result.records)
    command = (f'gear-diagnostics sweep --out {args.out} --false-alarms --healthy {args.healthy} '
               f'--faulty {args.faulty} --design-seed {args.design_seed} --revs {args.revs}')
    summary.update({'command': command, 'code_version': result.code_version,
                    'table': str(result.table_path), 'reused': result.reused,
                    'record_revs': args.revs})
    out.mkdir(parents=True, exist_ok=True)
    (out / 'false_alarms.json').write_text(json.dumps(summary, indent=1, sort_keys=True) + '\n')
    if args.doc:
        summary['doc'] = str(write_false_alarm_section(summary, args.doc))

    def pct(value: float | None) -> str:
        return '-' if value is None else f'{100 * value:.1f} %'

    half = summary['pitted_half_or_more']
    text = (f"{summary['healthy_runs']} healthy runs: {summary['false_alarms']} false alarms "
            f"({pct(summary['false_alarm_rate'])}); {summary['pitted']['runs']} pitted runs: "
            f"detected {pct(summary['pitted']['detection_rate'])} (>= 0.5x pit: "
            f"{pct(half['detection_rate'])}), wrong tooth "
            f"{pct(summary['pitted']['wrong_tooth_rate'])}; {out / 'false_alarms.json'}")
    return _finish(args, summary, text)


def _paper_rig(config: str | None) -> str:
    """The rig of ``paper --config``: a packaged name as given, a path made absolute.

    Raises:
        SweepError: the rig cannot be read or is not a valid rig file.
    """
    from gear_twin_sim.dynamics.rig_model import packaged_rig_name
    from gear_twin_sim.validation import load_rig
    from gear_twin_validation.sweep import SweepError

    if config is None or config == DEFAULT_RIG:
        return DEFAULT_RIG
    try:
        load_rig(config)
    except (ValueError, OSError) as exc:
        raise SweepError(f'--config {config}: {exc}') from None
    return config if packaged_rig_name(config) else str(Path(config).resolve())


def cmd_paper(args: argparse.Namespace) -> dict[str, Any]:
    """Run ``paper``; return the claims, esd and harmonics object (see ``paper.run_paper``)."""
    from gear_twin_validation.paper import run_paper

    _check_pool(args)
    rig = _paper_rig(args.config)
    if args.out is None:
        args.out = 'out/paper' if rig == DEFAULT_RIG else f'out/paper_{Path(rig).stem}'
    run = run_paper(args.out, args.cache, scheduler=args.scheduler, workers=args.workers,
                    sensitivity=not args.no_sensitivity, record_revs=args.revs,
                    show_progress=not args.no_progress, rig_file=rig)
    lines = [f"{name}: {'holds' if claim['holds'] else 'does NOT hold'}"
             for name, claim in run.result['claims'].items()]
    lines.append(f"wrote {Path(args.out) / 'paper.json'} and {len(run.result['figures'])} "
                 f"figures in {run.result['wall_s']:.0f} s")
    return _finish(args, run.result, '\n'.join(lines))


def cmd_report(args: argparse.Namespace) -> dict[str, Any]:
    """Run ``report``; return {doc, figures}."""
    from gear_twin_validation.report import write_report

    doc, figures = write_report(args.out, args.doc, args.figures)
    result = {'doc': str(doc), 'figures': [str(f) for f in figures]}
    return _finish(args, result, f'wrote {doc} with {len(figures)} figures')
