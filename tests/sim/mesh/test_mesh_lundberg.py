"""Lundberg contact in series with the linear compliance: load and tangent stiffness of a cell."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gear_twin_sim.gear_config import Material
from gear_twin_sim.mesh.lundberg import (
    cell_load,
    cell_load_reference,
    contact_coefficient,
    lundberg_offset,
)

STEEL = Material(young_modulus_pa=2.06e11, poisson_ratio=0.3)
LENGTH = 14e-3
RADIUS = 8.38e-3
LINEAR = 1.0 / 2.0e10  # m^2/N: a 20 N/(mm um) tooth pair


def total_deflection(w: float) -> float:
    """Independent closed form: lam w + (2w/pi) 2 (1-v^2)/E [1.8864 + ln(l / (2 a_H))]."""
    e_star = STEEL.young_modulus_pa / (2.0 * (1.0 - STEEL.poisson_ratio ** 2))
    half_width = math.sqrt(4.0 * w * RADIUS / (math.pi * e_star))
    contact = 2.0 * w / (math.pi * e_star) * (1.8864 + math.log(LENGTH / (2.0 * half_width)))
    return LINEAR * w + contact


@pytest.fixture(scope='module')
def constants():
    coefficient = contact_coefficient((STEEL, STEEL))
    return coefficient, lundberg_offset(coefficient, LENGTH)


@pytest.mark.parametrize('w', [2.0e3, 5.0e4, 4.0e5, 1.2e6])
def test_load_inverts_the_lundberg_deflection(constants, w):
    load, _ = cell_load(total_deflection(w), LINEAR, RADIUS, *constants)
    assert load == pytest.approx(w, rel=1e-9)


@pytest.mark.parametrize('w', [5.0e4, 4.0e5])
def test_tangent_stiffness_is_the_derivative_of_load_by_deflection(constants, w):
    h = 1e-4 * w
    slope = (total_deflection(w + h) - total_deflection(w - h)) / (2.0 * h)
    _, stiffness = cell_load(total_deflection(w), LINEAR, RADIUS, *constants)
    assert stiffness == pytest.approx(1.0 / slope, rel=1e-6)


def test_contact_makes_the_cell_softer_than_its_linear_part(constants):
    load, stiffness = cell_load(20e-6, LINEAR, RADIUS, *constants)
    assert 0.0 < stiffness < 1.0 / LINEAR
    assert load < 20e-6 / LINEAR


def test_no_load_and_no_stiffness_without_penetration(constants):
    for deflection in (0.0, -1e-6):
        assert cell_load(deflection, LINEAR, RADIUS, *constants) == (0.0, 0.0)


def test_secant_stiffness_rises_with_load(constants):
    deflections = np.array([5e-6, 10e-6, 20e-6, 40e-6])
    load, _ = cell_load_reference(deflections, np.full(4, LINEAR), np.full(4, RADIUS), *constants)
    assert np.all(np.diff(load / deflections) > 0.0)
