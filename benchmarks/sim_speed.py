"""Speed of the dynamic model, fast against reference solver, with the accuracy budget.

Prints one JSON object. Single process. Both solvers run the same case (FZG C, load stage 7,
30 Hz, the paper pit by default) in alternating chunks of the same run of this script (best
of ``--repeats``: the machine is shared), so their ratio is not skewed by other jobs' load.
Besides the wall-clock real-time factor it reports the CPU-time one (simulated time / CPU
seconds of this process). ``max_harmonic_error`` compares the ground-truth TE of both runs
(the same steps): the amplitudes of mesh harmonics H1..H10, least-squares fitted over whole
pinion revolutions after the first 0.01 s, relative to the reference's; ``te_rms_difference``
is the RMS of their difference over the reference TE's peak-to-peak. With ``--runup`` a third
run, the fast solver at the constant 30 Hz, takes its turns in the same alternation, and
``run_up_over_constant`` is the run-up's real-time factor over that run's (wall and CPU).
Reproduce: .venv/bin/python benchmarks/sim_speed.py [--healthy] [--runup] [--repeats N]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import numpy as np

from gear_twin_sim.dynamics import newmark as nm
from gear_twin_sim.dynamics.fast_solver import contact_instants
from gear_twin_sim.dynamics.mesh_coupling import contact_events
from gear_twin_sim.dynamics.system import CONTACT_TOLERANCE_M, MAX_CONTACT_ITERATIONS
from gear_twin_sim.simulation import Simulation, SimulationConfig

CHUNK_S = 0.05
REPEATS = 7
HARMONICS = 10
SETTLE_S = 0.01


def _stages_reference(sim: Simulation, n: int = 4096) -> dict[str, float]:
    """Time the reference's cells and its compiled step loop separately (us per step)."""
    k = sim.step_count + 1 + np.arange(n)
    angles = sim.omega * k * sim.dt_s
    t0 = time.perf_counter()
    h = sim.system.cells(angles, sim._history)
    cells_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    events = contact_events(sim.mesh, sim.omega * sim.step_count * sim.dt_s, angles,
                            nm.SUB_STEPS, stiffness_scale=sim.system.mesh_stiffness_scale)
    events_s = time.perf_counter() - t0
    ops = sim.operators
    out = np.empty((n, nm.N_OUT))
    t0 = time.perf_counter()
    nm.run_steps(sim.x, sim.v, sim.a, sim.p, ops.a_state, ops.y_force,
                 ops.y_inertial, ops.z, ops.s, ops.u, ops.coefficients, sim.dt_s, np.zeros(n),
                 h.n_cells, h.line, h.axial, h.length, h.compliance, h.separation, h.radius,
                 h.pair, sim.system.coefficient, sim.system.offset, sim.system.output_dofs,
                 sim.system.ratio, CONTACT_TOLERANCE_M, MAX_CONTACT_ITERATIONS, sim._memory,
                 sim._memory_pair, out, events.kernel_args(sim.sub_steps.kernel_args()))
    loop_s = time.perf_counter() - t0
    return {'cells_us_per_step': cells_s / n * 1e6, 'events_us_per_step': events_s / n * 1e6,
            'newmark_contact_us_per_step': loop_s / n * 1e6,
            'mean_contact_iterations': float(out[:, nm.OUT_ITERATIONS].mean())}


def _stages_fast(sim: Simulation, n: int = 4096) -> dict[str, float]:
    """Time the fast solver's cell groups, event instants and step loop (us per step)."""
    from gear_twin_sim.dynamics import fast_kernel as fk
    from gear_twin_sim.dynamics.fast_solver import _pack

    fast = sim.fast
    k = sim.step_count + 1 + np.arange(n)
    angles = sim.omega * k * sim.dt_s
    start = sim.omega * sim.step_count * sim.dt_s
    t0 = time.perf_counter()
    ev_step, ev_sub, ev_angle = contact_instants(sim.mesh, start, angles, nm.SUB_STEPS)
    offset = 1e-9 + 1e-14 * np.abs(ev_angle)
    events_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    h = fast.groups.at(np.concatenate([angles, ev_angle - offset, ev_angle + offset]))
    groups_s = time.perf_counter() - t0
    out = np.empty((n, nm.N_OUT))
    t0 = time.perf_counter()
    fk.run_fast_steps(fast.q, fast.qd, fast.qdd, fast.pst, fast.table, fast.model, fast.law,
                      np.zeros(n), np.full(n, sim.omega), _pack(h, fast.groups), ev_step,
                      ev_sub, fast.memory, out, *fast._scratch)
    loop_s = time.perf_counter() - t0
    return {'cell_groups_us_per_step': groups_s / n * 1e6,
            'events_us_per_step': events_s / n * 1e6,
            'modal_contact_us_per_step': loop_s / n * 1e6,
            'mean_contact_iterations': float(out[:, nm.OUT_ITERATIONS].mean()),
            'modes': fast.modes}


def harmonic_amplitudes(time_s: np.ndarray, angle_rad: np.ndarray, te_rad: np.ndarray,
                        teeth: int, count: int = HARMONICS) -> np.ndarray:
    """Amplitudes of the mesh harmonics k = 1..count of TE (least squares in the pinion angle).

    Fitted over the whole pinion revolutions after SETTLE_S with the mean, so that the
    shaft-order lines (a pit's sidebands) are orthogonal to the fitted ones.
    """
    keep = time_s >= time_s[0] + SETTLE_S
    angle = angle_rad[keep] - angle_rad[keep][0]
    revs = math.floor(angle[-1] / (2.0 * math.pi))
    inside = angle <= revs * 2.0 * math.pi
    angle, te = angle[inside], te_rad[keep][inside]
    columns = [np.ones_like(angle)]
    for k in range(1, count + 1):
        columns += [np.cos(k * teeth * angle), np.sin(k * teeth * angle)]
    coef = np.linalg.lstsq(np.stack(columns, axis=1), te, rcond=None)[0]
    return np.hypot(coef[1::2], coef[2::2])


def accuracy(fast: list, reference: list, teeth: int) -> dict[str, object]:
    """The accuracy budget's figures of two runs of the same steps (lists of SimChunk)."""
    def joined(chunks: list) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return tuple(np.concatenate([getattr(c.true_te, f) for c in chunks])
                     for f in ('time_s', 'pinion_angle_rad', 'te_rad'))
    t, angle, te_fast = joined(fast)
    _, _, te_ref = joined(reference)
    a_fast = harmonic_amplitudes(t, angle, te_fast, teeth)
    a_ref = harmonic_amplitudes(t, angle, te_ref, teeth)
    error = np.abs(a_fast - a_ref) / a_ref
    return {
        'harmonic_amplitudes_urad_reference': list(a_ref * 1e6),
        'harmonic_errors': list(error),
        'max_harmonic_error': float(error.max()),
        'te_rms_difference': float(np.sqrt(np.mean((te_fast - te_ref) ** 2)) / np.ptp(te_ref)),
    }


def main() -> None:
    """Time both solvers in alternation and print the JSON object."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--healthy', action='store_true', help='no pit (default: paper pit)')
    parser.add_argument('--runup', action='store_true',
                        help='a run-up 10 -> 50 Hz over 0.5 s instead of 30 Hz')
    parser.add_argument('--pit', action='store_true', help='the paper pit (the default)')
    parser.add_argument('--dt', type=float, default=None, help='time step (s); default: rig file')
    parser.add_argument('--chunk-s', type=float, default=CHUNK_S, help='simulated s per chunk')
    parser.add_argument('--repeats', type=int, default=REPEATS, help='chunks per solver (best of)')
    args = parser.parse_args()
    pit = 'none' if args.healthy else 'paper'
    profile = ((0.0, 10.0), (0.5, 50.0)) if args.runup else ()
    solvers = ('fast', 'reference')
    sims = {s: Simulation(SimulationConfig(load_stage=7, pinion_speed_hz=30.0, pit=pit,
                                           time_step_s=args.dt, solver=s,
                                           speed_profile=profile)) for s in solvers}
    if args.runup:  # the same case at a constant speed, timed in the same alternation
        sims['constant'] = Simulation(SimulationConfig(load_stage=7, pinion_speed_hz=30.0,
                                                       pit=pit, time_step_s=args.dt))
        solvers = (*solvers, 'constant')
    walls: dict[str, list[float]] = {s: [] for s in solvers}
    cpus: dict[str, list[float]] = {s: [] for s in solvers}
    chunks: dict[str, list] = {s: [] for s in solvers}
    steps = 0
    for s in solvers:
        chunks[s].append(sims[s].advance(0.002))  # load the numba cache
    for repeat in range(max(args.repeats, 1)):
        # every other round in reverse order, so that no run always follows the same one
        # (the one before leaves its data in the caches)
        for s in solvers if repeat % 2 == 0 else solvers[::-1]:
            start, cpu_start = time.perf_counter(), time.process_time()
            chunk = sims[s].advance(args.chunk_s)
            walls[s].append(time.perf_counter() - start)
            cpus[s].append(time.process_time() - cpu_start)
            chunks[s].append(chunk)
            steps = chunk.steps.time_s.size
    dt = sims['fast'].dt_s
    result: dict[str, object] = {
        'case': f'FZG C, load stage 7, {"run-up 10-50 Hz" if args.runup else "30 Hz"}, '
                f'pit {pit}, Lundberg cells, 24 cells per line',
        'time_step_s': dt,
        'steps': steps,
        'simulated_s': steps * dt,
    }
    for s in solvers:
        if s == 'constant':
            continue
        best = min(walls[s])
        entry = {
            'wall_s_best': best, 'wall_s_all': walls[s], 'us_per_step': best / steps * 1e6,
            'real_time_factor': steps * dt / best,
            'cpu_real_time_factor': steps * dt / min(cpus[s]),
        }
        if not args.runup:
            stage = _stages_fast if s == 'fast' else _stages_reference
            runs = [stage(sims[s]) for _ in range(3)]  # best of 3 (the first fills buffers)
            entry.update({k: min(r[k] for r in runs) for k in runs[0]})
        result[s] = entry
    result['real_time_factor'] = result['fast']['real_time_factor']
    result['reference_real_time_factor'] = result['reference']['real_time_factor']
    result['speedup'] = result['real_time_factor'] / result['reference_real_time_factor']
    result['cpu_real_time_factor'] = result['fast']['cpu_real_time_factor']
    result['cpu_speedup'] = (result['fast']['cpu_real_time_factor']
                             / result['reference']['cpu_real_time_factor'])
    if args.runup:
        wall_constant = steps * dt / min(walls['constant'])
        cpu_constant = steps * dt / min(cpus['constant'])
        result['constant_real_time_factor'] = wall_constant
        result['constant_cpu_real_time_factor'] = cpu_constant
        result['run_up_over_constant'] = result['real_time_factor'] / wall_constant
        result['run_up_over_constant_cpu'] = result['cpu_real_time_factor'] / cpu_constant
    result.update(accuracy(chunks['fast'], chunks['reference'],
                           sims['fast'].mesh.geometry.teeth[0]))
    if result['te_rms_difference'] == 0.0:
        # two solvers agreeing to the last bit ran the same code: the budget says nothing
        result['note'] = 'fast and reference TE identical: not two solvers'
        print(f'sim_speed: warning: {result["note"]}', file=sys.stderr)
    result['load_average_1min'] = os.getloadavg()[0]
    print(json.dumps(result))


if __name__ == '__main__':
    main()
