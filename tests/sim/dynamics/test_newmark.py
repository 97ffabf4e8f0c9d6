"""Newmark (beta 1/4, gamma 1/2) through the compiled step loop: accuracy and energy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gear_twin_sim.dynamics.errors import SolverError
from gear_twin_sim.dynamics.newmark import integrate_linear, newmark_coefficients


def _sdof_error(dt: float, zeta: float) -> float:
    """Max error of a damped free SDOF oscillator over one period against the exact solution."""
    wn = 2 * math.pi * 50.0
    steps = round(0.02 / dt)
    run = integrate_linear(
        np.array([[1.0]]), np.array([[2 * zeta * wn]]), np.array([[wn**2]]), np.zeros(1),
        np.array([1.0]), np.zeros(1), dt, steps,
    )
    t = dt * np.arange(1, steps + 1)
    wd = wn * math.sqrt(1 - zeta**2)
    exact = np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t))
    return float(np.max(np.abs(run.x[:, 0] - exact)))


@pytest.mark.parametrize('zeta', [0.0, 0.1])
def test_newmark_sdof_converges_at_second_order(zeta: float) -> None:
    errors = [_sdof_error(2e-4 / 2**i, zeta) for i in range(3)]
    orders = [math.log2(errors[i] / errors[i + 1]) for i in range(2)]
    assert errors[-1] < 2e-3
    for order in orders:
        assert order == pytest.approx(2.0, abs=0.1)


def test_undamped_free_vibration_conserves_energy_exactly() -> None:
    rng = np.random.default_rng(3)
    a = rng.normal(size=(4, 4))
    mass = a @ a.T + 4 * np.eye(4)
    b = rng.normal(size=(4, 4))
    stiffness = 1e4 * (b @ b.T + np.eye(4))
    force = np.array([1.0, -2.0, 0.5, 0.0])
    x0 = np.array([1e-3, 0.0, -1e-3, 2e-3])
    run = integrate_linear(mass, np.zeros((4, 4)), stiffness, force, x0, np.zeros(4), 1e-3, 400)
    energy = (0.5 * np.einsum('ti,ij,tj->t', run.v, mass, run.v)
              + 0.5 * np.einsum('ti,ij,tj->t', run.x, stiffness, run.x) - run.x @ force)
    e0 = 0.5 * x0 @ stiffness @ x0 - force @ x0
    np.testing.assert_allclose(energy, e0, rtol=1e-9)


def test_damped_energy_loss_equals_dissipated_work_over_a_period() -> None:
    wn, zeta, dt = 2 * math.pi * 20.0, 0.05, 1e-4
    c = 2 * zeta * wn
    steps = round(0.05 / dt)
    run = integrate_linear(np.eye(1), np.array([[c]]), np.array([[wn**2]]), np.zeros(1),
                           np.array([1.0]), np.zeros(1), dt, steps)
    v = np.concatenate([[0.0], run.v[:, 0]])
    x = np.concatenate([[1.0], run.x[:, 0]])
    energy = 0.5 * v**2 + 0.5 * wn**2 * x**2
    # trapezoidal dissipated work, the rule under which average acceleration is exact
    dissipated = np.concatenate([[0.0], np.cumsum(c * dt * 0.25 * (v[1:] + v[:-1]) ** 2)])
    np.testing.assert_allclose(energy + dissipated, energy[0], rtol=1e-9)


def test_negative_time_step_is_rejected() -> None:
    with pytest.raises(SolverError, match='time step'):
        newmark_coefficients(-1e-5)
