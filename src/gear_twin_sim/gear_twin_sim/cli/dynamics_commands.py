"""Dynamics sub-commands of gear-twin-sim: `modes`, `frf` (TE amplification) and `simulate`."""

from __future__ import annotations

import argparse
import contextlib
import math
import shutil
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from gear_msgs_py import json_output
from gear_twin_sim.cli.scenario_commands import add_file_arguments, add_run_arguments, scenario_of

CHUNK_S = 0.01  # one edge batch per 10 ms of simulated time, as twin_sim_node publishes
PROGRESS_MIN_S = 0.2
MAX_CAMPBELL_SPEEDS = 200
FRF_MAX_POINTS = 100_000


@contextlib.contextmanager
def _removed_on_error(path: Path) -> Iterator[None]:
    """Delete the output directory ``path`` (made inside the block) if the block fails.

    A failed run leaves nothing behind; Ctrl-C (KeyboardInterrupt) keeps the bag, which the
    writer closes with everything simulated so far.
    """
    try:
        yield
    except Exception:
        shutil.rmtree(path, ignore_errors=True)
        raise


@contextlib.contextmanager
def _closed(bar: Any) -> Iterator[None]:
    """Close the progress bar (if any) when the block ends, also on an error.

    The error line then starts on a line of its own, and no refresh of the bar follows it.
    """
    try:
        yield
    finally:
        if bar is not None:
            bar.close()


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add `modes`, `frf` and `simulate` to `subparsers`."""
    modes = subparsers.add_parser(
        'modes', help='natural frequencies and modal strain-energy shares of the rig')
    add_file_arguments(modes)
    add_run_arguments(modes, speed=False, pit=False)
    spin = modes.add_mutually_exclusive_group()
    spin.add_argument('--speed-hz', type=float, nargs='+', default=None, metavar='F',
                      dest='spin_speeds_hz',
                      help='pinion speed(s), Hz: the damped gyroscopic modes at each speed, '
                           'forward/backward whirl labelled (default: the undamped modes at '
                           'rest)')
    spin.add_argument('--campbell', metavar='LO:HI:N', default=None,
                      help='N pinion speeds from LO to HI Hz (a Campbell table), e.g. 0:50:11')
    modes.add_argument('--json', action='store_true', help='print one JSON object')
    modes.set_defaults(func=run_modes)

    frf = subparsers.add_parser(
        'frf', help='dynamic amplification of TE at the encoders against frequency, peaks')
    add_file_arguments(frf)
    add_run_arguments(frf, speed=False, pit=False)
    frf.add_argument('--speed-hz', type=float, default=None, metavar='F', dest='spin_speed_hz',
                     help='pinion speed of the gyroscopic terms, Hz (default: the scenario\'s '
                          'speed; with a speed profile the middle of its range)')
    frf.add_argument('--fmin', type=float, default=50.0, help='lowest frequency, Hz (50)')
    frf.add_argument('--fmax', type=float, default=10000.0, help='highest frequency, Hz (1e4)')
    frf.add_argument('--points', type=int, default=2000,
                     help='number of frequencies, log-spaced (2000)')
    frf.add_argument('--json', action='store_true', help='print one JSON object')
    frf.set_defaults(func=run_frf)

    sim = subparsers.add_parser(
        'simulate', help='run the dynamic model and write a bag (config, edges, true TE)')
    add_file_arguments(sim)
    add_run_arguments(sim)
    sim.add_argument('--duration', type=float, required=True, help='simulated time (s)')
    sim.add_argument('--dt', type=float, default=None,
                     help='time step (s); default: the rig file\'s converged step')
    sim.add_argument('--encoder-imperfections', default=None, metavar='JSON',
                     help='JSON object of encoder imperfections of both encoders, the keys of '
                          'twin_sim_node\'s encoder_imperfections parameter, e.g. '
                          '\'{"eccentricity_rad": 3e-4}\' (default: the scenario\'s, ideal)')
    sim.add_argument('--solver', default='fast', metavar='{fast,reference}',
                     help='time integration: fast (modal coordinates, grouped contact cells; '
                          'the default) or reference (the 36-DOF Newmark loop it is checked '
                          'against, docs/performance.md)')
    sim.add_argument('--out', required=True, help='output bag directory (must not exist)')
    sim.add_argument('--no-progress', action='store_true', help='no progress bar on stderr')
    sim.add_argument('--json', action='store_true', help='print one JSON object')
    sim.set_defaults(func=run_simulate)


def _system(args: argparse.Namespace):
    """Return (resolved scenario, DynamicSystem) of a command line."""
    from gear_twin_sim.dynamics.system import DynamicSystem
    from gear_twin_sim.mesh.model import MeshModel
    from gear_twin_sim.scenario import resolve

    resolved = resolve(scenario_of(args))
    torque = resolved.scenario.operating_point.torque_nm()
    return resolved, DynamicSystem(resolved.rig, MeshModel.from_config(resolved.gear_config),
                                   torque)


def _speed(value: float, flag: str) -> float:
    """Check a gyroscopic pinion speed (Hz): finite, 0..PINION_SPEED_RANGE_HZ's top."""
    from gear_msgs_py.rig_config import PINION_SPEED_RANGE_HZ

    top = PINION_SPEED_RANGE_HZ[1]
    if not math.isfinite(value) or not 0.0 <= value <= top:
        raise ValueError(f'{flag} must be a speed in 0..{top:g} Hz, got {value}')
    return float(value)


def campbell_speeds(args: argparse.Namespace) -> list[float] | None:
    """Return the speeds of ``--speed-hz`` or ``--campbell LO:HI:N`` (None: neither).

    Raises:
        ValueError: a speed outside 0..100 Hz, or a malformed ``--campbell``.
    """
    if args.spin_speeds_hz is not None:
        if len(args.spin_speeds_hz) > MAX_CAMPBELL_SPEEDS:
            raise ValueError(f'--speed-hz takes at most {MAX_CAMPBELL_SPEEDS} speeds')
        return [_speed(f, '--speed-hz') for f in args.spin_speeds_hz]
    if args.campbell is None:
        return None
    import numpy as np

    parts = args.campbell.split(':')
    try:
        lo, hi, count = float(parts[0]), float(parts[1]), int(parts[2])
        if len(parts) != 3:
            raise IndexError
    except (IndexError, ValueError):
        raise ValueError(f'--campbell must be LO:HI:N (Hz, Hz, count), got {args.campbell!r}'
                         ) from None
    if not 1 <= count <= MAX_CAMPBELL_SPEEDS or (count > 1 and hi <= lo):
        raise ValueError(f'--campbell needs HI > LO and N in 1..{MAX_CAMPBELL_SPEEDS}, '
                         f'got {args.campbell!r}')
    _speed(lo, '--campbell LO')
    _speed(hi, '--campbell HI')
    return [lo] if count == 1 else [float(f) for f in np.linspace(lo, hi, count)]


def run_modes(args: argparse.Namespace) -> int:
    """Print the modes of the averaged system (ascending frequency), or a Campbell table."""
    from gear_twin_sim.dynamics.modal import modal_analysis

    speeds = campbell_speeds(args)
    resolved, system = _system(args)
    point = resolved.scenario.operating_point
    torque = point.torque_nm()
    if speeds is not None:
        return _print_campbell(args, system, point.load_stage, torque, speeds)
    modes = modal_analysis(system)
    listed = modes.to_list()
    if args.json:
        print(json_output.dumps({'load_stage': point.load_stage, 'pinion_torque_nm': torque,
                                 'modes': listed}))
        return 0
    print(f'load stage {point.load_stage}, pinion torque {torque} N m')
    for mode in listed:
        top = sorted(mode['shares'].items(), key=lambda kv: -kv[1])[:3]
        tops = ', '.join(f'{name} {share:.2f}' for name, share in top)
        print(f"{mode['frequency_hz']:10.1f} Hz  mesh {mode['mesh_strain_energy_share']:.3f}"
              f'  ({tops})')
    return 0


def _print_campbell(args: argparse.Namespace, system, load_stage: int, torque: float,
                    speeds: list[float]) -> int:
    """Print the damped gyroscopic modes at one speed, or a table over several speeds."""
    from gear_twin_sim.dynamics.modal import spinning_modes

    moments = system.mean_mesh_moments()
    runs = [spinning_modes(system, f, mesh_moments=moments) for f in speeds]
    head = {'load_stage': load_stage, 'pinion_torque_nm': torque,
            'modal_damping': system.rig.modal_damping}
    if args.json:
        # One shape for any number of speeds: 'campbell' always; with one speed its entry is
        # also at the top level ('pinion_speed_hz', 'modes'), as the undamped output has it.
        campbell = [{'pinion_speed_hz': f, 'modes': r.to_list()}
                    for f, r in zip(speeds, runs, strict=True)]
        single = campbell[0] if len(campbell) == 1 else {}
        print(json_output.dumps({**head, **single, 'campbell': campbell}))
        return 0
    print(f'load stage {load_stage}, pinion torque {torque} N m, damped gyroscopic modes '
          f'(frequency |lambda|/2 pi, Hz; F forward, B backward whirl; mesh share)')
    print('   mode ' + ''.join(f'{f:>10.1f} Hz   ' for f in speeds))
    for i in range(min(run.frequency_hz.size for run in runs)):  # overdamped modes drop out
        cells = []
        for run in runs:
            tag = {'forward': 'F', 'backward': 'B', None: ' '}[run.whirl()[i]]
            cells.append(f'{run.frequency_hz[i]:10.1f} {tag} {run.mesh_share[i]:4.2f}')
        print(f'{i + 1:7d} ' + ''.join(cells))
    return 0


def frf_speed_hz(args: argparse.Namespace, point) -> float:
    """Return the gyroscopic speed of `frf`: ``--speed-hz``, else the scenario's (mid-range)."""
    if args.spin_speed_hz is not None:
        return _speed(args.spin_speed_hz, '--speed-hz')
    if point.speed_profile:
        speeds = [f for _, f in point.speed_profile]
        return 0.5 * (min(speeds) + max(speeds))
    return float(point.pinion_speed_hz)


def run_frf(args: argparse.Namespace) -> int:
    """Print the TE amplification of the averaged-mesh linearised model and its peaks."""
    if not (math.isfinite(args.fmin) and math.isfinite(args.fmax)
            and 0.0 < args.fmin < args.fmax):
        raise ValueError(f'need 0 < --fmin < --fmax, got {args.fmin} and {args.fmax}')
    if not 3 <= args.points <= FRF_MAX_POINTS:
        raise ValueError(f'--points must be in 3..{FRF_MAX_POINTS}, got {args.points}')
    import numpy as np

    from gear_twin_sim.dynamics.frf import frf_report

    resolved, system = _system(args)
    point = resolved.scenario.operating_point
    speed = frf_speed_hz(args, point)
    result = frf_report(system, speed, np.geomspace(args.fmin, args.fmax, args.points))
    result = {'load_stage': point.load_stage, 'pinion_torque_nm': point.torque_nm(), **result}
    if args.json:
        print(json_output.dumps(result))
        return 0
    print(f"load stage {point.load_stage}, pinion torque {result['pinion_torque_nm']} N m, "
          f'speed {speed:g} Hz: peaks of the encoder TE amplification')
    for p in result['peaks']:
        zeta = '   -  ' if p['damping_ratio'] is None else f"{p['damping_ratio']:6.3f}"
        mode = ('no mode within 5 % (a shoulder between modes)'
                if p['mode_frequency_hz'] is None else
                f"mode {p['mode_frequency_hz']:.1f} Hz, mesh share "
                f"{p['mesh_strain_energy_share']:.3f}")
        print(f"{p['frequency_hz']:10.1f} Hz  x{p['amplification']:6.2f}  zeta {zeta}  {mode}")
    for note in result['notes']:
        print(f'note: {note}', file=sys.stderr)
    return 0


def run_simulate(args: argparse.Namespace) -> int:
    """Run the model in chunks, write config, both edge streams and true TE to a bag."""
    import numpy as np

    from gear_msgs_py.bag import BagWriter
    from gear_twin_sim.encoder_imperfections import imperfections_from_json
    from gear_twin_sim.simulation import MAX_DURATION_S, Simulation, simulation_config
    from gear_twin_sim.validation import check_scenario_speed

    if not math.isfinite(args.duration) or not 0.0 < args.duration <= MAX_DURATION_S:
        raise ValueError(f'--duration must be a positive number of seconds up to '
                         f'{MAX_DURATION_S:g}, got {args.duration}')
    imperfections = None
    if args.encoder_imperfections is not None:
        imperfections = imperfections_from_json(args.encoder_imperfections,
                                                '--encoder-imperfections')
    scenario = scenario_of(args, imperfections)
    check_scenario_speed(scenario, '--speed-hz')
    out = Path(args.out)
    if out.exists():
        raise ValueError(f'--out {out} already exists; choose a new bag directory')
    sim = Simulation(simulation_config(scenario, time_step_s=args.dt, solver=args.solver))
    chunks = max(1, math.ceil(args.duration / CHUNK_S - 1e-9))
    bar = None
    if not args.no_progress and args.duration > PROGRESS_MIN_S:
        from tqdm import tqdm

        bar = tqdm(total=chunks, unit='chunk', desc='simulate', file=sys.stderr)
    steps = 0
    loss_events = 0
    partial_steps = 0
    was_lost = False
    opened = time.perf_counter()
    config = sim.rig_config()  # the whole scenario is validated before any output exists
    with _closed(bar), _removed_on_error(out), BagWriter(out) as bag:
        bag.write_config(config, 0)
        # the real-time factor times the running loop (steps, encoders, bag writes), not the
        # one-off bag set-up and close, which `wall_s` includes
        start = time.perf_counter()
        for i in range(chunks):
            duration = min(CHUNK_S, args.duration - i * CHUNK_S)
            chunk = sim.advance(duration)
            t_ns = round(sim.time_s * 1e9)
            for batch in chunk.edges.values():
                bag.write_edges(batch, t_ns)
            bag.write_true_te(chunk.true_te, t_ns)
            lost = chunk.steps.contact_loss
            if lost.size:
                flags = np.concatenate([[was_lost], lost]).astype(int)
                loss_events += int(np.count_nonzero(np.diff(flags) == 1))
                was_lost = bool(lost[-1])
            partial_steps += int(chunk.steps.partial_loss.sum())
            steps = sim.step_count
            if bar is not None:
                bar.update(1)
        wall = time.perf_counter() - start
    total = time.perf_counter() - opened
    result = {
        'real_time_factor': sim.time_s / wall if wall > 0 else None,
        'time_step_s': sim.dt_s,
        'steps': steps,
        'simulated_s': sim.time_s,
        'bag': str(out),
        'wall_s': total,
        'contact_loss_events': loss_events,
        'partial_contact_loss_steps': partial_steps,
    }
    if args.json:
        print(json_output.dumps(result))
    else:
        for key, value in result.items():
            print(f'{key}: {value}')
    return 0
