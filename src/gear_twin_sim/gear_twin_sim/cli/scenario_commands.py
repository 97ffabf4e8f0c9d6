"""`gear-twin-sim scenario` and the scenario flags that simulate, static, modes and geometry share.

Every command that describes a run takes ``--scenario FILE`` (docs/scenario.md) and the flags of
before as overrides on top of it. One flag means one thing everywhere: ``--config`` is the rig
file, ``--gear-config`` the gear file, each a packaged name (``fzg_rig``, ``fzg_c``, ...) or a
path. Without ``--scenario`` a command starts from the default scenario without its fault
(30 Hz, load stage 7, FZG C gear, FZG rig, ideal 2500-line encoders).
"""

from __future__ import annotations

import argparse
import sys

from gear_msgs_py.errors import ConfigError
from gear_msgs_py.rig_config import check_pinion_speed, parse_speed_profile
from gear_twin_sim.scenario import (
    Scenario,
    default_scenario,
    healthy_scenario,
    load_scenario,
    resolve,
    scenario_to_toml,
    with_overrides,
)

MAX_SEED = 2**31 - 1  # twin_sim_node's seed range


def add_file_arguments(parser: argparse.ArgumentParser) -> None:
    """``--scenario``, ``--config`` (rig) and ``--gear-config`` (gear)."""
    parser.add_argument('--scenario', metavar='FILE',
                        help='scenario TOML (docs/scenario.md); the other flags override it')
    parser.add_argument('--config', metavar='RIG',
                        help='rig structure: packaged name (fzg_rig) or TOML path '
                             '(default: the scenario\'s)')
    parser.add_argument('--gear-config', metavar='GEAR',
                        help='gear pair: packaged name (fzg_c, ...) or TOML path '
                             '(default: the scenario\'s)')


def add_run_arguments(parser: argparse.ArgumentParser, *, speed: bool = True,
                      pit: bool = True, profile: bool = True) -> None:
    """The operating-point and fault overrides: load stage, speed, speed profile, pit, seed.

    ``--speed-profile`` comes with the speed flags (``speed`` and ``profile`` both True).
    """
    parser.add_argument('--load-stage', type=int, default=None,
                        help='FZG load stage 4..10 (sets the pinion torque; default: the '
                             'scenario\'s, 7)')
    if speed:
        parser.add_argument('--speed-hz', type=float, default=None,
                            help='pinion speed, Hz (default: the scenario\'s, 30); replaces '
                                 'the scenario\'s speed profile')
        if profile:
            parser.add_argument('--speed-profile', metavar='T:F,...', default=None,
                                help='pinion speed against time, s:Hz pairs, e.g. 0:10,6:50 '
                                     '(linear between them, held after the last; first at '
                                     't = 0): a run-up or coast-down; replaces the '
                                     'scenario\'s speed; \'\' = none (constant speed)')
        parser.add_argument('--seed', type=int, default=None,
                            help='scenario seed (default: the scenario\'s, 0)')
    if pit:
        parser.add_argument('--pit', default=None,
                            help="'none', 'paper' (Fig. 9 pit on pinion tooth 0) or a TOML file "
                                 'with [[pits]]: replaces the scenario\'s faults (default: the '
                                 'scenario\'s; none without --scenario)')


def scenario_of(args: argparse.Namespace, imperfections: dict | None = None) -> Scenario:
    """The scenario of a command line: ``--scenario`` (or the healthy default) + overrides.

    Raises:
        ValueError: the scenario file or an override is invalid (one line, with the flag).
    """
    base = load_scenario(args.scenario) if args.scenario else healthy_scenario()
    speed = getattr(args, 'speed_hz', None)
    if speed is not None:
        check_pinion_speed(speed, '--speed-hz')
    text = getattr(args, 'speed_profile', None)
    profile = None
    if text is not None:
        if speed is not None:
            raise ValueError('give --speed-hz or --speed-profile, not both')
        try:
            profile = parse_speed_profile(text, '--speed-profile')
        except ConfigError as exc:
            raise ValueError(str(exc)) from None
    seed = getattr(args, 'seed', None)
    if seed is not None and not 0 <= seed <= MAX_SEED:
        raise ValueError(f'--seed must be an integer in 0..{MAX_SEED}, got {seed}')
    return with_overrides(
        base, load_stage=getattr(args, 'load_stage', None),
        pinion_torque_nm=getattr(args, 'torque_nm', None), pinion_speed_hz=speed, seed=seed,
        pit=getattr(args, 'pit', None), rig_file=args.config, gear_pair_file=args.gear_config,
        encoder_imperfections=imperfections, speed_profile=profile)


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `scenario` sub-command."""
    p = subparsers.add_parser(
        'scenario', help='print the default scenario, or check a scenario file')
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument('--default', action='store_true',
                       help='print the default scenario (paper pit, 30 Hz, load stage 7)')
    which.add_argument('--check', metavar='FILE',
                       help='print FILE resolved (every default filled in), or its error')
    p.set_defaults(func=run_scenario)


def run_scenario(args: argparse.Namespace) -> int:
    """Print the default scenario, or a file's scenario resolved against its files."""
    if args.default:
        sys.stdout.write(scenario_to_toml(default_scenario()))
        return 0
    resolved = resolve(load_scenario(args.check))
    sys.stdout.write(scenario_to_toml(resolved.scenario))
    return 0
