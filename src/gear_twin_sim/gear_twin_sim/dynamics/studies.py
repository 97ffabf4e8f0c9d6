"""Reproducible studies behind docs/dynamic_model.md (each prints one JSON object).

python -m gear_twin_sim.dynamics.studies mode-scan   # what a ~2400 Hz mesh mode needs
python -m gear_twin_sim.dynamics.studies h5          # 5th mesh harmonic at 30 Hz, KS7
python -m gear_twin_sim.dynamics.studies dt          # time-step convergence of H1..H6
python -m gear_twin_sim.dynamics.studies sidebands   # healthy TE lines off the mesh harmonics
"""

from __future__ import annotations

import argparse
import copy
import itertools
import json
from collections.abc import Mapping
from typing import Any

import numpy as np
from scipy.linalg import eigh

from gear_twin_sim.dynamics.mesh_coupling import structural_basis
from gear_twin_sim.dynamics.rig_model import load_rig_model, rig_model_from_dict
from gear_twin_sim.dynamics.system import DynamicSystem
from gear_twin_sim.mesh.model import MeshModel
from gear_twin_sim.mesh.static import quasi_static_te

TARGET_HZ = 2400.0
BAND = 0.05
HUNTING_MESH_PERIODS = 48


def mesh_harmonics(te: np.ndarray, mesh_periods: int, count: int = 6) -> np.ndarray:
    """Return the amplitudes of mesh harmonics 1..count of a TE record of whole mesh periods."""
    spectrum = np.abs(np.fft.rfft(te - te.mean())) * 2.0 / te.size
    return spectrum[mesh_periods * np.arange(1, count + 1)]


def _variant(doc: Mapping[str, Any], pinion_d: float, gear_d: float, span: float,
             radial: float, width_factor: float) -> dict[str, Any]:
    d = copy.deepcopy(dict(doc))
    d['nodes']['z_m'] = [-span / 2, 0.0, span / 2, -span / 2, 0.0, span / 2]
    for shaft in d['shafts']:
        shaft['outer_diameter_m'] = pinion_d if 'pinion' in shaft['name'] else gear_d
    for bearing in d['bearings']:
        bearing['radial_n_per_m'] = radial
    for disk in d['disks']:
        if disk['name'] in ('pinion', 'gear'):
            # a wider body (hub) at the same diameter: inertia x width_factor
            disk['inner_diameter_m'] = 0.0
            disk['width_m'] = disk['width_m'] * width_factor
    return d


def mode_scan() -> dict[str, Any]:
    """Scan shaft diameters, bearing span and stiffness, body width for a 2400 Hz mesh mode."""
    mesh = MeshModel.from_config()
    rig = load_rig_model()
    moments = DynamicSystem(rig, mesh, 183.35).mean_mesh_moments()
    basis = structural_basis(mesh, rig.pinion_node, rig.gear_node, 36)
    k_mesh = basis @ moments @ basis.T
    rows = []
    for pd, gd, span, kb, wf in itertools.product(
            (0.03, 0.04, 0.05, 0.06, 0.07), (0.045, 0.06, 0.07, 0.08), (0.08, 0.1, 0.14),
            (5e7, 1e8, 2e8, 4e8, 1e9), (1.0, 2.0, 3.0)):
        asm = rig_model_from_dict(_variant(rig.source, pd, gd, span, kb, wf)).assembly()
        k_bar = asm.stiffness + k_mesh
        w2, phi = eigh(k_bar, asm.mass)
        f = np.sqrt(np.clip(w2, 0.0, None)) / (2 * np.pi)
        share = np.einsum('ip,ij,jp->p', phi, k_mesh, phi) / np.einsum(
            'ip,ij,jp->p', phi, k_bar, phi)
        band = np.abs(f / TARGET_HZ - 1.0) <= BAND
        best = int(np.argmax(np.where(band, share, -1.0)))
        rows.append({'pinion_shaft_d_m': pd, 'gear_shaft_d_m': gd, 'bearing_span_m': span,
                     'bearing_radial_n_per_m': kb, 'body_width_factor': wf,
                     'mode_hz': float(f[best]) if band.any() else None,
                     'mesh_share': float(share[best]) if band.any() else 0.0,
                     'max_share_any_hz': [float(f[np.argmax(share)]),
                                          float(share.max())]})
    rows.sort(key=lambda r: -r['mesh_share'])
    default = next(r for r in rows if r['pinion_shaft_d_m'] == 0.03
                   and r['gear_shaft_d_m'] == 0.045 and r['bearing_span_m'] == 0.1
                   and r['bearing_radial_n_per_m'] == 4e8 and r['body_width_factor'] == 1.0)
    reaching = [r for r in rows if r['mesh_share'] >= 0.8]
    return {'variants': len(rows), 'best': rows[:10], 'reaching_0.8': reaching,
            'closest_to_default_bodies': default}


def h5_check(time_step_s: float | None = None, rig_file: str | None = None) -> dict[str, Any]:
    """TE harmonics at 30 Hz, load stage 7, healthy and pitted, dynamic vs quasi-static."""
    from gear_twin_sim.simulation import Simulation, SimulationConfig

    out: dict[str, Any] = {}
    for pit in ('none', 'paper'):
        sim = Simulation(SimulationConfig(load_stage=7, pinion_speed_hz=30.0, pit=pit,
                                          time_step_s=time_step_s, encoders=False,
                                          rig_file=rig_file))
        sim.advance(0.1)
        steps = sim.advance(0.1).steps
        n = round(0.1 / sim.dt_s)
        h = mesh_harmonics(steps.te_um[-n:], HUNTING_MESH_PERIODS)
        angles = np.arange(4800) * 2 * np.pi * 3 / 4800
        hq = mesh_harmonics(quasi_static_te(sim.mesh, 183.35, angles).te_um,
                            HUNTING_MESH_PERIODS)
        out[pit] = {
            'time_step_s': sim.dt_s,
            'dynamic_h1_h6_um': h.tolist(), 'quasi_static_h1_h6_um': hq.tolist(),
            'h5_over_h1_dynamic': float(h[4] / h[0]),
            'h5_over_h1_quasi_static': float(hq[4] / hq[0]),
            'h5_stands_out': bool(h[4] > h[3] and h[4] > h[5]
                                  and h[4] / h[0] >= 2 * hq[4] / hq[0]),
            'contact_loss_events': steps.contact_loss_events,
            'partial_loss_steps': int(steps.partial_loss.sum()),
            'mean_contact_ratio': steps.mean_contact_ratio,
        }
    return out


def _hunting_te(speed_hz: float, dt: float, pit: str = 'none') -> tuple[np.ndarray, float]:
    """TE (um) over the second hunting period of a run, dt adjusted to whole steps in it."""
    from gear_twin_sim.simulation import Simulation, SimulationConfig

    period = 3.0 / speed_hz  # 3 pinion revolutions = 48 mesh periods
    steps = round(period / dt)  # whole steps per hunting period: no spectral leakage
    sim = Simulation(SimulationConfig(load_stage=7, pinion_speed_hz=speed_hz, pit=pit,
                                      time_step_s=period / steps, encoders=False))
    sim.advance(period)
    return sim.advance(period).steps.te_um[-steps:], period / steps


def dt_study(time_step_s: float | None = None) -> dict[str, Any]:
    """Change of mesh harmonics 1..6 when halving dt, at several speeds (load stage 7)."""
    dt0 = time_step_s or load_rig_model().time_step_s
    rows = []
    cases = [(speed, 'none', dt) for speed in (30.0, 45.0) for dt in (1e-5, 8e-6, dt0, 5e-6)]
    cases += [(30.0, 'paper', dt0)]
    cases += [(speed, 'none', dt0) for speed in (10.0, 20.0, 50.0)]
    for speed, pit, dt in cases:
        coarse, dt_used = _hunting_te(speed, dt, pit)
        a = mesh_harmonics(coarse, HUNTING_MESH_PERIODS)
        b = mesh_harmonics(_hunting_te(speed, dt / 2, pit)[0], HUNTING_MESH_PERIODS)
        rows.append({'speed_hz': speed, 'pit': pit, 'dt_s': dt_used,
                     'steps_per_mesh_period': 1.0 / (16 * speed * dt_used),
                     'max_change_percent': float(np.max(np.abs(a - b) / b) * 100),
                     'change_percent_h1_h6': (np.abs(a - b) / b * 100).round(3).tolist()})
    return {'rows': rows}


def sideband_study(time_step_s: float | None = None) -> dict[str, Any]:
    """Largest TE line off the mesh harmonics of a healthy 30 Hz, KS7 run, dB below H1.

    A healthy TE repeats every mesh period, so on the hunting-period grid every line that is
    not a mesh harmonic is a numerical artefact (orders up to 20 are searched).
    """
    dt0 = time_step_s or load_rig_model().time_step_s
    rows = []
    for dt in sorted({dt0, 8e-6, dt0 / 2}, reverse=True):
        te, dt_used = _hunting_te(30.0, dt)
        spectrum = np.abs(np.fft.rfft(te - te.mean())) * 2.0 / te.size
        bins = np.arange(1, HUNTING_MESH_PERIODS * 20)
        off = bins[bins % HUNTING_MESH_PERIODS != 0]
        worst = int(off[np.argmax(spectrum[off])])
        rows.append({'dt_s': dt_used, 'h1_um': float(spectrum[HUNTING_MESH_PERIODS]),
                     'largest_off_harmonic_um': float(spectrum[worst]),
                     'its_mesh_order': worst / HUNTING_MESH_PERIODS,
                     'db_below_h1': float(20 * np.log10(spectrum[HUNTING_MESH_PERIODS]
                                                        / spectrum[worst]))})
    return {'rows': rows}


def variant_toml(pinion_d: float, gear_d: float, span: float, radial: float,
                 width_factor: float = 1.0) -> str:
    """Return the TOML text of the default rig changed as in the mode scan."""
    from gear_twin_sim.calibration.parameters import rig_toml

    doc = _variant(load_rig_model().source, pinion_d, gear_d, span, radial, width_factor)
    return rig_toml(doc, f'mode-scan variant: pinion seat {pinion_d} m, gear seat {gear_d} m, '
                         f'span {span} m, radial bearings {radial} N/m, gear-body width '
                         f'x{width_factor}')


def modes_summary(rig_file: str | None) -> dict[str, Any]:
    """Return the mode nearest 2400 Hz with the largest mesh share, for a rig file."""
    from gear_twin_sim.dynamics.modal import modal_analysis

    system = DynamicSystem(load_rig_model(rig_file), MeshModel.from_config(), 183.35)
    modes = modal_analysis(system)
    band = np.abs(modes.frequency_hz / TARGET_HZ - 1.0) <= BAND
    share = np.where(band, modes.mesh_share, -1.0)
    best = int(np.argmax(share))
    return {'mode_hz': float(modes.frequency_hz[best]) if band.any() else None,
            'mesh_share': float(modes.mesh_share[best]) if band.any() else 0.0}


def main() -> None:
    """Run one study and print its JSON (or write a variant rig file)."""
    parser = argparse.ArgumentParser(prog='python -m gear_twin_sim.dynamics.studies')
    parser.add_argument('study', choices=('mode-scan', 'h5', 'dt', 'sidebands', 'variant'))
    parser.add_argument('--rig', help='rig TOML for h5 (default: packaged FZG rig)')
    parser.add_argument('--pinion-d', type=float, default=0.03)
    parser.add_argument('--gear-d', type=float, default=0.045)
    parser.add_argument('--span', type=float, default=0.1)
    parser.add_argument('--radial', type=float, default=4e8)
    parser.add_argument('--width-factor', type=float, default=1.0)
    parser.add_argument('--out', help='variant: TOML file to write')
    args = parser.parse_args()
    if args.study == 'variant':
        text = variant_toml(args.pinion_d, args.gear_d, args.span, args.radial,
                            args.width_factor)
        if args.out:
            with open(args.out, 'w') as handle:
                handle.write(text)
        else:
            print(text, end='')
        return
    if args.study == 'h5':
        result = {'rig': args.rig or 'packaged', 'mode_near_2400_hz': modes_summary(args.rig),
                  **h5_check(rig_file=args.rig)}
    else:
        result = {'mode-scan': mode_scan, 'dt': dt_study,
                  'sidebands': sideband_study}[args.study]()
    print(json.dumps(result))


if __name__ == '__main__':
    main()
