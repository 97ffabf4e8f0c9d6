"""Spur contact lines entering and leaving inside a step: located, split, no sub-mesh lines."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from gear_twin_sim.dynamics import newmark as nm
from gear_twin_sim.dynamics.mesh_coupling import cell_history, contact_events
from gear_twin_sim.dynamics.rig_model import load_rig_model
from gear_twin_sim.gear_config import load_gear_config
from gear_twin_sim.mesh.model import MeshModel
from gear_twin_sim.simulation import Simulation, SimulationConfig


def _pairs(mesh: MeshModel, angle: float) -> set[int]:
    h = cell_history(mesh, np.array([angle]))
    return set(h.pair[0, :h.n_cells[0]].tolist())


def test_events_are_the_closed_form_instants_where_a_line_enters_or_leaves() -> None:
    mesh = MeshModel.from_config()
    g = mesh.geometry
    dt_angle = 2 * math.pi * 30.0 * 7e-6
    angles = dt_angle * np.arange(1, 2001)
    events = contact_events(mesh, 0.0, angles, nm.SUB_STEPS)
    # two per mesh period (one entry at the gear tip s_A, one exit at the pinion tip s_E)
    periods = angles[-1] / mesh.mesh_period_rad
    assert abs(events.angle_rad.size - 2 * periods) <= 2
    s_a, s_e = g.active_path_m
    for step, sub, angle in zip(events.step, events.sub, events.angle_rad, strict=True):
        # the instant lies in its step, at its sub-step to within half a sub-step
        start = angles[step] - dt_angle
        assert start <= angle <= angles[step]
        assert abs((angle - start) / dt_angle * nm.SUB_STEPS - sub) <= 0.5 + 1e-9
        # a line sits on a boundary of the active area: s = r_b1 theta + s_I - m p_b
        m = (g.base_radius_m[0] * angle + g.pitch_point_m - np.array([s_a, s_e])) / g.base_pitch_m
        assert np.min(np.abs(m - np.round(m))) < 1e-9
        # and the mesh core's cell sets on both sides differ by exactly that one pair
        before, after = _pairs(mesh, angle - 1e-7), _pairs(mesh, angle + 1e-7)
        assert len(before ^ after) == 1
    for side, cells in (('before', events.before), ('after', events.after)):
        for i, angle in enumerate(events.angle_rad):
            expected = _pairs(mesh, angle - 1e-7 if side == 'before' else angle + 1e-7)
            assert set(cells.pair[i, :cells.n_cells[i]].tolist()) == expected


def test_helical_lines_enter_continuously_and_give_no_events() -> None:
    config = load_gear_config()
    beta = math.radians(10.0)
    pair = replace(config.pair, helix_angle_rad=beta, profile_shift=(0.0, 0.0),
                   centre_distance_m=20 * 4.5e-3 / math.cos(beta))
    mesh = MeshModel.from_config(replace(config, pair=pair))
    events = contact_events(mesh, 0.0, np.linspace(1e-4, 1.0, 500), nm.SUB_STEPS)
    assert events.step.size == 0


def test_healthy_te_has_no_line_off_the_mesh_harmonics() -> None:
    # A healthy gear's TE repeats every mesh period: on the hunting-period grid (3 pinion
    # revolutions = 48 mesh periods) only every 48th bin may carry a line. Step-end sampling
    # of the contact-count jumps used to put lines at sub-mesh orders (-46.5 dB at 8 us).
    # The step is the default one adjusted to a whole number of steps per hunting period.
    hunting_s = 0.1
    steps = round(hunting_s / load_rig_model().time_step_s)
    sim = Simulation(SimulationConfig(load_stage=7, pinion_speed_hz=30.0, encoders=False,
                                      time_step_s=hunting_s / steps))
    sim.advance(hunting_s)
    te = sim.advance(hunting_s).steps.te_um[-steps:]
    spectrum = np.abs(np.fft.rfft(te - te.mean())) * 2 / te.size
    h1 = spectrum[48]
    bins = np.arange(1, 48 * 20)
    off = spectrum[bins[bins % 48 != 0]]
    assert 20 * math.log10(off.max() / h1) < -60.0
    assert h1 > 5.0  # um: the real mesh-frequency TE
