"""``gear-diagnostics``: analyse the TE of recorded runs and compare two runs.

    gear-diagnostics analyze BAG [--baseline BAG0] [--plot DIR] [--window-revs N [--hop-revs M]]
                             [--json]
    gear-diagnostics compare BAG_A BAG_B [--plot FILE.png] [--json]

A bag without a TE stream has its TE reconstructed from the edge streams (gear_encoders, Eq. 6).
With ``--window-revs N`` the record is cut by ``windowing.split_windows`` into windows of N pinion
revolutions (whole hunting periods), starting every M revolutions (``--hop-revs``, default N),
exactly as the live diagnostics node does, each analysed with the run's history (NA4); the JSON
then describes the last window and adds ``windows``, the list of every window's object.
Errors print one line ``gear-diagnostics <cmd>: error: ...`` and exit 2.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

from gear_diagnostics import sweep_commands
from gear_diagnostics.analysis import Analysis, HistoryEntry, analyze_te
from gear_diagnostics.errors import DiagnosticsError
from gear_diagnostics.rig import GearFacts
from gear_diagnostics.windowing import split_windows, window_samples_of_revs

if TYPE_CHECKING:
    from gear_msgs_py.messages import TeBatch
    from gear_msgs_py.rig_config import RigConfig

PROG = 'gear-diagnostics'


class CliError(Exception):
    """A command failed; the message is the one line printed."""


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are one line on stderr, exit 2."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f'{self.prog}: error: {message}\n')
        raise SystemExit(2)


def load_te(path: str | Path) -> tuple[TeBatch, RigConfig]:
    """TE and configuration of a bag, reconstructing the TE from edges when it was not recorded.

    Raises:
        CliError: the bag cannot be read or holds neither TE nor both edge streams.
    """
    from gear_msgs_py.bag import load_run

    try:
        run = load_run(path)
    except (ValueError, OSError) as exc:
        raise CliError(f'cannot read bag {path}: {exc}') from None
    if run.te is not None and len(run.te) > 0:
        return run.te, run.config
    pinion, gear = run.edge_batches.get('pinion'), run.edge_batches.get('gear')
    if not pinion or not gear:
        raise CliError(f'bag {path} holds no TE stream and not both edge streams')
    from gear_encoders.reconstruct import reconstruct

    try:
        return reconstruct(pinion, gear, run.config).to_batch(), run.config
    except ValueError as exc:
        raise CliError(f'cannot reconstruct the TE of {path}: {exc}') from None


def analyse_windows(
    te: TeBatch,
    config: RigConfig,
    window_revs: int,
    baseline: Analysis | None,
    hop_revs: int | None = None,
) -> list[Analysis]:
    """Analyse the windows of ``window_revs`` pinion revolutions with the run's history.

    Raises:
        CliError: the record holds no complete window.
        RecordError: window or hop not whole hunting periods.
    """
    facts = GearFacts.from_config(config)
    samples = window_samples_of_revs(facts, window_revs)
    hop = None
    if hop_revs is not None:
        periods, rest = divmod(int(hop_revs), facts.hunting_revs)
        if rest or periods < 1:
            raise CliError(
                f'--hop-revs {hop_revs} is not a whole number of hunting periods '
                f'({facts.hunting_revs} pinion revolutions each)'
            )
        hop = periods * facts.hunting_samples
    windows = split_windows(te, samples, hop)
    if not windows:
        raise CliError(f'the record holds no gap-free window of {window_revs} pinion revolutions')
    analyses: list[Analysis] = []
    history: list[HistoryEntry] = []
    for window in windows:
        analyses.append(analyze_te(window, config, baseline=baseline, history=history))
        history.append(analyses[-1].history_entry())
    return analyses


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
    baseline = None
    if args.baseline:
        base_te, base_config = load_te(args.baseline)
        baseline = analyze_te(base_te, base_config)
    te, config = load_te(args.bag)
    if args.hop_revs is not None and args.window_revs is None:
        raise CliError('--hop-revs needs --window-revs')
    if args.window_revs is None:
        analysis = analyze_te(te, config, baseline=baseline)
        result = analysis.to_dict()
    else:
        analyses = analyse_windows(te, config, args.window_revs, baseline, args.hop_revs)
        analysis = analyses[-1]
        result = analysis.to_dict()
        result['windows'] = [a.to_dict() for a in analyses]
    if args.plot:
        from gear_diagnostics.plots import plot_analysis

        plot_analysis(analysis, args.plot, baseline)
    return result


def cmd_compare(args: argparse.Namespace) -> dict[str, Any]:
    """Run ``compare``; return the JSON object."""
    te_a, config_a = load_te(args.bag_a)
    te_b, config_b = load_te(args.bag_b)
    first, second = analyze_te(te_a, config_a), analyze_te(te_b, config_b)
    if args.plot:
        from gear_diagnostics.plots import plot_overlay

        labels = (Path(args.bag_a).name, Path(args.bag_b).name)
        plot_overlay(first, second, args.plot, labels=labels)
    a, b = first.to_dict(), second.to_dict()
    return {'a': a, 'b': b, 'difference': _difference(a, b)}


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
    analyze.add_argument('--json', action='store_true', help='print one JSON object')
    analyze.set_defaults(func=cmd_analyze)
    compare = sub.add_parser('compare', help='compare the analyses of two bags')
    compare.add_argument('bag_a', metavar='BAG_A')
    compare.add_argument('bag_b', metavar='BAG_B')
    compare.add_argument('--plot', metavar='FILE.png', help='write the spectra overlay')
    compare.add_argument('--json', action='store_true', help='print one JSON object')
    compare.set_defaults(func=cmd_compare)
    sweep_commands.register(sub)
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
    else:
        sys.stdout.write('A:\n' + _summary(result['a']) + '\nB:\n' + _summary(result['b']) + '\n')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
