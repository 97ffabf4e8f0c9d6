"""Contact-line events at a varying speed: their instants from the exact inverse of theta_r(t)."""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from gear_msgs_py.rigid_motion import RigidMotion
from gear_twin_sim.dynamics import newmark as nm
from gear_twin_sim.dynamics.mesh_coupling import contact_events
from gear_twin_sim.gear_config import load_gear_config
from gear_twin_sim.mesh.model import MeshModel

DT = 6.25e-6


def _mesh() -> MeshModel:
    return MeshModel.from_config(load_gear_config())


def test_an_event_sits_at_the_instant_the_rigid_angle_reaches_its_angle():
    mesh = _mesh()
    f0, f1, ramp = 10.0, 50.0, 0.02  # a steep ramp: the speed changes 2.5 % within 0.5 ms
    motion = RigidMotion(((0.0, f0), (ramp, f1)), f0)
    times = DT * np.arange(1, 1601)
    angles = motion.angle(times)
    events = contact_events(mesh, 0.0, angles, nm.SUB_STEPS, motion.time_of_angle, times, 0.0)
    assert events.step.size > 4

    def theta(t: float) -> float:  # the profile's integral, written out
        tr = min(t, ramp)
        return 2.0 * math.pi * (f0 * tr + 0.5 * (f1 - f0) / ramp * tr * tr
                                + f1 * max(t - ramp, 0.0))

    for step, sub, angle in zip(events.step, events.sub, events.angle_rad, strict=True):
        start = DT * step
        instant = brentq(lambda t, a=angle: theta(t) - a, start - DT, start + 2 * DT,
                         xtol=1e-15)
        assert sub == min(max(round((instant - start) / DT * nm.SUB_STEPS), 1),
                          nm.SUB_STEPS - 1)
    # the same events (steps) as found from the angles alone
    constant = contact_events(mesh, 0.0, angles, nm.SUB_STEPS)
    assert np.array_equal(constant.step, events.step)


def test_the_event_cells_carry_the_rigs_mesh_stiffness_scale():
    mesh = _mesh()
    angles = np.linspace(1e-4, 0.5, 200)
    plain = contact_events(mesh, 0.0, angles, nm.SUB_STEPS)
    stiff = contact_events(mesh, 0.0, angles, nm.SUB_STEPS, stiffness_scale=2.0)
    n = int(plain.before.n_cells[0])
    assert n > 0
    assert np.allclose(stiff.before.compliance[:, :n], plain.before.compliance[:, :n] / 2.0)
    assert np.allclose(stiff.after.compliance[:, :n], plain.after.compliance[:, :n] / 2.0)
    assert np.array_equal(stiff.before.separation, plain.before.separation)
