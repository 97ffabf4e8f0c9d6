"""``gear-twin-sim calibrate``: fit named rig parameters to measured bags (docs/calibration.md).

    gear-twin-sim calibrate BAG [BAG ...] --free NAME[=LO:HI] [--free ...] [--scenario S]
                            [--config RIG] [--gear-config GEAR] [--out RIG.toml]
                            [--iterations N] [--scheduler tcp://host:port] [--force] [--json]

Registered into gear-twin-sim through the entry-point group ``gear_twin_sim.commands``: the
command reads bags (gear_encoders, gear_diagnostics), which the simulator may not import.
Refused bags (diagnosed "fault", different gear pairs, no TE features) and bad options exit 2
with one line on stderr.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

DEFAULT_OUT = 'out/calibration/rig.toml'


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add `calibrate` to gear-twin-sim's sub-commands."""
    p = subparsers.add_parser('calibrate', help='fit named rig parameters to measured TE bags')
    p.add_argument('bags', nargs='+', metavar='BAG', help='constant-speed runs and run-ups')
    p.add_argument('--free', action='append', required=True, metavar='NAME[=LO:HI]',
                   help='parameter to estimate (repeat): bearing_radial_scale, '
                        'pinion_shaft_diameter_scale, gear_shaft_diameter_scale, '
                        'drive_inertia_scale, mesh_stiffness_scale, modal_damping, '
                        'loop_stiffness_scale')
    p.add_argument('--scenario', metavar='FILE',
                   help='scenario TOML whose rig and gear pair the fit starts from')
    p.add_argument('--config', metavar='RIG',
                   help='rig to start from: packaged name (fzg_rig) or TOML path')
    p.add_argument('--gear-config', metavar='GEAR', help='gear pair: packaged name or path')
    p.add_argument('--out', metavar='RIG.toml',
                   help=f'calibrated rig file to write (overwritten if it exists; default '
                        f'{DEFAULT_OUT}, or rig-2.toml, rig-3.toml, ... beside it when that '
                        f'exists: an earlier calibration is never overwritten unasked)')
    p.add_argument('--iterations', type=int, default=2,
                   help='time-domain correction passes (0: surrogate only; default 2)')
    p.add_argument('--scheduler', metavar='tcp://host:port',
                   help='run the time-domain simulations on this Dask scheduler')
    p.add_argument('--force', action='store_true',
                   help='use bags diagnosed "fault" or inconsistent with their config')
    p.add_argument('--json', action='store_true', help='print one JSON object')
    p.set_defaults(func=run_calibrate)


def default_out(path: str = DEFAULT_OUT) -> str:
    """``path`` if it does not exist, else the first free name-N.suffix beside it (N >= 2)."""
    first = Path(path)
    candidate, n = first, 1
    while candidate.exists():
        n += 1
        candidate = first.with_name(f'{first.stem}-{n}{first.suffix}')
    return str(candidate)


def _files(args: argparse.Namespace) -> tuple[str | None, str | None]:
    rig, gear = args.config, args.gear_config
    if args.scenario:
        from gear_twin_sim.scenario import load_scenario

        scenario = load_scenario(args.scenario)
        rig = rig or scenario.rig_file
        gear = gear or scenario.gear_pair_file
    return rig, gear


def _text(report: dict[str, Any]) -> str:
    lines = [f"calibrated rig written to {report['rig_file']} (from {report['start_rig']}, "
             f"{report['features']} features)"]
    for name, p in report['parameters'].items():
        bound = ' AT BOUND' if p['at_bound'] else ''
        ci = 'not identified' if p['ci95'] is None else \
            f"95 % [{p['ci95'][0]:.4g}, {p['ci95'][1]:.4g}]"
        change = '' if 'change_last_pass' not in p else \
            f"  change_last_pass {p['change_last_pass']:+.1%}"
        lines.append(f"  {name:30s} {p['value']:.4g}  {ci}  bounds [{p['lo']:g}, "
                     f"{p['hi']:g}]{change}{bound}")
    for note in report.get('notes', []):
        lines.append(f'  note: {note}')
    for a, b in report['correlation']['not_separable']:
        lines.append(f'  {a} and {b} are not told apart by these features '
                     f"(|correlation| > {report['correlation']['threshold']})")
    lines.append(f"residual rms (log), before -> after ({report['before_is']} -> "
                 f"{report['after_is']}):")
    for name, r in report['residual_rms_log'].items():
        if r['before'] is not None or r['after'] is not None:
            fmt = lambda v: '-' if v is None else f'{v:.3f}'  # noqa: E731
            lines.append(f"  {name:24s} {fmt(r['before'])} -> {fmt(r['after'])}")
    return '\n'.join(lines)


def run_calibrate(args: argparse.Namespace) -> int:
    """Run the fit; print the report (text or JSON)."""
    from gear_msgs_py import json_output
    from gear_twin_validation.calibrate import (
        CalibrationError,
        calibrate,
        dask_mapper,
        local_mapper,
        parse_free,
    )

    try:
        if args.iterations < 0:
            raise CalibrationError(f'--iterations must be >= 0, got {args.iterations}')
        free = [parse_free(text) for text in args.free]
        rig, gear = _files(args)
        mapper = dask_mapper(args.scheduler) if args.scheduler else local_mapper
        report = calibrate(args.bags, free, rig, gear, args.out or default_out(),
                           force=args.force,
                           iterations=args.iterations, mapper=mapper,
                           progress=lambda line: print(line, file=sys.stderr))
    except CalibrationError as exc:
        print(f'gear-twin-sim calibrate: error: {exc}', file=sys.stderr)
        return 2
    print(json_output.dumps(report) if args.json else _text(report))
    return 0
