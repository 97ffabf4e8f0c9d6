"""``gear-diagnostics``: analyse the TE of recorded runs and compare two runs.

    gear-diagnostics analyze BAG [--baseline BAG0] [--plot DIR] [--window-revs N [--hop-revs M]]
                             [--force] [--json]
    gear-diagnostics compare BAG_A BAG_B [--plot FILE.png] [--force] [--json]
    gear-diagnostics orders BAG [--plot DIR] [--window-revs N] [--overlap F] [--force] [--json]

A bag without a TE stream has its TE reconstructed from the edge streams (gear_encoders, Eq. 6).
With ``--window-revs N`` the record is cut by ``windowed.WindowedAnalyzer`` into windows of N pinion
revolutions (whole hunting periods), starting every M revolutions (``--hop-revs``, default N),
exactly as the live diagnostics node does, each analysed with the run's history (NA4); the JSON
then describes the last window and adds ``windows``, the list of every window's object.
``orders`` gives the order tracks of the mesh harmonics and the resonances they share
(``orders.order_analysis``), for run-ups and coast-downs.
Errors print one line ``gear-diagnostics <cmd>: error: ...`` and exit 2.

Every bag read is checked against its rig config first (``gear_encoders.consistency``: speed,
edge-rate ratio, counter, TE peak-to-peak): a mismatch is such an error, naming both numbers,
unless ``--force``, which analyses anyway and records it in the JSON (``consistency``). What the
bag reader noticed (truncation, a damaged index, skipped, mistyped or foreign messages, several
configs) is printed as ``gear-diagnostics <cmd>: note: ...`` and listed in the JSON's ``notes``.
A ``--baseline`` of another operating point is not used (``baseline_used``, ``baseline_reason``);
with ``--window-revs``, a baseline of the record's speed_profile is cut into the same windows and
each window is judged by the baseline's window over the same pinion edges.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

from gear_diagnostics.analysis import Analysis, analyze_te
from gear_diagnostics.errors import DiagnosticsError
from gear_diagnostics.orders import DEFAULT_OVERLAP, DEFAULT_WINDOW_REVS, order_analysis
from gear_diagnostics.records import load_record
from gear_diagnostics.rig import GearFacts
from gear_diagnostics.windowed import WindowedAnalyzer
from gear_diagnostics.windowing import gap_free_runs, window_samples_of_revs
from gear_msgs_py.plugins import command_modules

if TYPE_CHECKING:
    from gear_msgs_py.messages import TeBatch
    from gear_msgs_py.rig_config import RigConfig

PROG = 'gear-diagnostics'
#: Entry-point group of the command modules other packages add (gear_twin_validation:
#: sweep, paper, report); the diagnosis core imports none of them.
COMMANDS_GROUP = 'gear_diagnostics.commands'


class CliError(DiagnosticsError):
    """A command failed; the message is the one line printed."""


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are one line on stderr, exit 2."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f'{self.prog}: error: {message}\n')
        raise SystemExit(2)


def _say(command: str, notes: list[str], prefix: str = '') -> list[str]:
    """Print the notes on stderr as ``gear-diagnostics <command>: note: ...``; return them."""
    from gear_msgs_py.bag import print_notes

    said = [f'{prefix}{note}' for note in notes]
    print_notes(f'{PROG} {command}', said)
    return said


def _window_and_hop(config: RigConfig, window_revs: int, hop_revs: int | None
                    ) -> tuple[int, int | None]:
    """Samples per window and between window starts (None: the window) of ``--window-revs``.

    Raises:
        CliError: the hop is not whole hunting periods.
    """
    facts = GearFacts.from_config(config)
    samples = window_samples_of_revs(facts, window_revs)
    if hop_revs is None:
        return samples, None
    periods, rest = divmod(int(hop_revs), facts.hunting_revs)
    if rest or periods < 1:
        raise CliError(
            f'--hop-revs {hop_revs} is not a whole number of hunting periods '
            f'({facts.hunting_revs} pinion revolutions each)'
        )
    return samples, periods * facts.hunting_samples


def analyse_windows(
    te: TeBatch,
    config: RigConfig,
    window_revs: int,
    baseline: Analysis | None,
    hop_revs: int | None = None,
    baseline_windows: Mapping[int, Analysis] | None = None,
) -> list[Analysis]:
    """Analyse the windows of ``window_revs`` pinion revolutions with the run's history.

    The windows, history and numbers are those of the live diagnostics node: both go through
    ``windowed.WindowedAnalyzer``. A window whose first pinion edge is a key of
    ``baseline_windows`` is judged by that baseline window (the same revolutions of a baseline
    that ran the same speed profile), any other by ``baseline``.

    Raises:
        CliError: the record holds no complete window, or the hop is not whole hunting periods.
        DiagnosticsError: window not whole hunting periods, a window that cannot be analysed.
    """
    samples, hop = _window_and_hop(config, window_revs, hop_revs)
    gap_free_runs(te.edge_index)  # an edge_index that goes back is refused, not restarted on
    analyzer = WindowedAnalyzer(config, samples, hop)  # the live node's windows and history
    results = []
    for window in analyzer.cut(te):
        first = int(window.edge_index[0])
        analyzer.baseline = (baseline_windows or {}).get(first, baseline)
        results.append(analyzer.analyse(window))
    if not results:
        raise CliError(f'the record holds no gap-free window of {window_revs} pinion revolutions')
    for result in results:
        if result.analysis is None:
            raise DiagnosticsError(f'{result.name}: {result.problem}')
    return [result.analysis for result in results if result.analysis is not None]


def baseline_run_windows(base_te: TeBatch, base_config: RigConfig, config: RigConfig,
                         window_revs: int, hop_revs: int | None = None) -> dict[int, Analysis]:
    """The baseline's own windows by first pinion edge, when it ran the record's speed profile.

    A run-up's window is at another speed than the whole of a healthy run-up (its mean speed),
    so it is judged by the same revolutions of the baseline run-up: with the same profile from
    the same start they ran at the same speeds. Empty when either record is at a constant speed
    or the profiles differ (the whole baseline is then compared, and refused if it does not fit).
    """
    profile = tuple(map(tuple, config.operating_point.speed_profile))
    if not profile or tuple(map(tuple, base_config.operating_point.speed_profile)) != profile:
        return {}
    try:
        samples, hop = _window_and_hop(base_config, window_revs, hop_revs)
        gap_free_runs(base_te.edge_index)
        results = WindowedAnalyzer(base_config, samples, hop).push(base_te)
    except (CliError, DiagnosticsError):
        return {}  # no usable window: the whole baseline is compared instead
    return {r.first_edge: r.analysis for r in results if r.analysis is not None}


def _finite(value: Any) -> Any:
    """JSON-safe copy: NaN and infinities become null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


def _difference(a: Any, b: Any) -> Any:
    """B - a for numbers, element- or key-wise for lists and dicts; agreement for the rest."""
    if isinstance(a, bool) or isinstance(b, bool) or a is None or b is None:
        return a == b
    if isinstance(a, int | float) and isinstance(b, int | float):
        return b - a
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [_difference(x, y) for x, y in zip(a, b, strict=True)]
    if isinstance(a, dict) and isinstance(b, dict):
        return {k: _difference(a[k], b[k]) for k in a if k in b}
    return a == b


def _summary(result: dict[str, Any]) -> str:
    lines = [
        f"verdict: {result['verdict']}  faulty wheel: {result['faulty_wheel']}  "
        f"tooth: {result['faulty_tooth']}",
        f"mesh {result['mesh_frequency_hz']:.2f} Hz, pinion {result['pinion_rotation_hz']:.3f} Hz",
        f"mean ESD [4,6] Fm: grid {result['mean_esd']:.4g}, peaks {result['mean_esd_peaks']:.4g}, "
        f"abs {result['mean_esd_abs']:.4g} rad^2",
        'sidebands: ' + ', '.join(f'{k}: {v["count"]}' for k, v in result['sidebands'].items()),
    ]
    return '\n'.join(lines)


def cmd_analyze(args: argparse.Namespace) -> dict[str, Any]:
    """Run ``analyze``; return the JSON object."""
    if args.hop_revs is not None and args.window_revs is None:
        raise CliError('--hop-revs needs --window-revs')
    baseline = None
    notes: list[str] = []
    base = None
    if args.baseline:
        base = load_record(args.baseline, args.force)
        notes += _say(args.command, base.notes, f'baseline {args.baseline}: ')
        baseline = analyze_te(base.te, base.config)
    record = load_record(args.bag, args.force)
    notes += _say(args.command, record.notes)
    te, config = record.te, record.config
    if args.window_revs is None:
        analysis = analyze_te(te, config, baseline=baseline)
        analyses = [analysis]
        result = analysis.to_dict()
    else:
        per_window = ({} if base is None else baseline_run_windows(
            base.te, base.config, config, args.window_revs, args.hop_revs))
        analyses = analyse_windows(te, config, args.window_revs, baseline, args.hop_revs,
                                   per_window)
        analysis = analyses[-1]
        result = analysis.to_dict()
        result['windows'] = [a.to_dict() for a in analyses]
    if args.plot:
        from gear_diagnostics.plots import plot_analysis

        plot_analysis(analysis, args.plot, baseline)
    unused = [(i, a) for i, a in enumerate(analyses, 1) if not a.baseline_used]
    if args.baseline and unused:
        i, first = unused[0]
        where = ('' if args.window_revs is None else
                 f' in {len(unused)} of {len(analyses)} windows (first: window {i}, ')
        reason = first.baseline_reason + ('' if args.window_revs is None else ')')
        notes += _say(args.command, [f'baseline {args.baseline} not used{where}'
                                     f'{": " if not where else ""}{reason}'])
    result['notes'] = notes
    result['consistency'] = record.consistency.to_dict()
    return result


def cmd_compare(args: argparse.Namespace) -> dict[str, Any]:
    """Run ``compare``; return the JSON object."""
    record_a = load_record(args.bag_a, args.force)
    notes = _say(args.command, record_a.notes, f'{args.bag_a}: ')
    record_b = load_record(args.bag_b, args.force)
    notes += _say(args.command, record_b.notes, f'{args.bag_b}: ')
    first = analyze_te(record_a.te, record_a.config)
    second = analyze_te(record_b.te, record_b.config)
    if args.plot:
        from gear_diagnostics.plots import plot_overlay

        labels = (Path(args.bag_a).name, Path(args.bag_b).name)
        plot_overlay(first, second, args.plot, labels=labels)
    a, b = first.to_dict(), second.to_dict()
    a['consistency'] = record_a.consistency.to_dict()
    b['consistency'] = record_b.consistency.to_dict()
    return {'a': a, 'b': b, 'difference': _difference(a, b), 'notes': notes}


def cmd_orders(args: argparse.Namespace) -> dict[str, Any]:
    """Run ``orders``; return the JSON object."""
    record = load_record(args.bag, args.force)
    notes = _say(args.command, record.notes)
    te = record.te
    analysis = order_analysis(te.te_rad, te.edge_index, te.time_s, record.config,
                              window_revs=args.window_revs, overlap=args.overlap)
    if args.plot:
        from gear_diagnostics.order_plots import plot_orders

        plot_orders(analysis, args.plot)
    result = analysis.to_dict()
    result['notes'] = notes + result['notes']
    result['consistency'] = record.consistency.to_dict()
    return result


def _orders_summary(result: dict[str, Any]) -> str:
    low, high = result['speed_range_hz']
    lines = [f"{result['window_count']} windows of {result['window_revs']} pinion revolutions, "
             f"pinion speed {low:.2f}-{high:.2f} Hz"]
    lines += [f"resonance {r['frequency_hz']:.1f} Hz, damping ratio {r['damping_ratio']:.3f}, "
              f"harmonics {r['harmonics']}" for r in result['resonances']]
    lines += [f'note: {note}' for note in result['notes']]
    return '\n'.join(lines)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of gear-diagnostics."""
    parser = _Parser(prog=PROG, description='Gear diagnostics from recorded transmission error.')
    sub = parser.add_subparsers(dest='command', required=True, parser_class=_Parser)
    analyze = sub.add_parser('analyze', help='diagnose the TE of one bag')
    analyze.add_argument('bag')
    analyze.add_argument('--baseline', metavar='BAG0', help='healthy bag of the same rig')
    analyze.add_argument('--plot', metavar='DIR', help='write PNG figures into DIR')
    analyze.add_argument('--window-revs', type=int, metavar='N',
                         help='analyse windows of N pinion revolutions (whole hunting periods)')
    analyze.add_argument('--hop-revs', type=int, metavar='M',
                         help='start a window every M pinion revolutions (default: N)')
    analyze.add_argument('--force', action='store_true',
                         help='analyse even when the rig config contradicts the data '
                              '(recorded in the JSON)')
    analyze.add_argument('--json', action='store_true', help='print one JSON object')
    analyze.set_defaults(func=cmd_analyze)
    compare = sub.add_parser('compare', help='compare the analyses of two bags')
    compare.add_argument('bag_a', metavar='BAG_A')
    compare.add_argument('bag_b', metavar='BAG_B')
    compare.add_argument('--plot', metavar='FILE.png', help='write the spectra overlay')
    compare.add_argument('--force', action='store_true',
                         help='compare even when a rig config contradicts its data')
    compare.add_argument('--json', action='store_true', help='print one JSON object')
    compare.set_defaults(func=cmd_compare)
    orders = sub.add_parser('orders', help='order tracks and resonances of a run-up')
    orders.add_argument('bag')
    orders.add_argument('--plot', metavar='DIR', help='write PNG figures into DIR')
    orders.add_argument('--window-revs', type=int, metavar='N', default=DEFAULT_WINDOW_REVS,
                        help=f'pinion revolutions per window (default {DEFAULT_WINDOW_REVS})')
    orders.add_argument('--overlap', type=float, metavar='F', default=DEFAULT_OVERLAP,
                        help=f'fraction of a window shared with the next '
                             f'(default {DEFAULT_OVERLAP})')
    orders.add_argument('--force', action='store_true',
                        help='analyse even when the rig config contradicts the data')
    orders.add_argument('--json', action='store_true', help='print one JSON object')
    orders.set_defaults(func=cmd_orders)
    for group in command_modules(COMMANDS_GROUP, PROG):
        group.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (0, or 2 on error)."""
    args = build_parser().parse_args(argv)
    try:
        result = args.func(args)
    except (CliError, DiagnosticsError, ValueError, OSError) as exc:
        message = ' '.join(str(exc).split())
        sys.stderr.write(f'{PROG} {args.command}: error: {message}\n')
        return 2
    if args.json:
        sys.stdout.write(json.dumps(_finite(result)) + '\n')
    elif args.command == 'analyze':
        sys.stdout.write(_summary(result) + '\n')
    elif args.command == 'orders':
        sys.stdout.write(_orders_summary(result) + '\n')
    else:
        sys.stdout.write('A:\n' + _summary(result['a']) + '\nB:\n' + _summary(result['b']) + '\n')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
