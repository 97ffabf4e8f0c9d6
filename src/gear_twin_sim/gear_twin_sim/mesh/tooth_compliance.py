"""Weber-type tooth compliance: bending, shear and compression of a variable-thickness cantilever.

Weber & Banaschek (1953), as used by the paper (Sec. 2.2): the tooth of one member is a cantilever
clamped at its root circle whose thickness follows the involute flank above the base circle and a
radial flank between the root and the base circle (the usual simplification of the fillet). The
normal load at the contact point is moved along its line of action to the tooth centre line, where
it splits into a bending/shear component F cos(phi) and a compressive one F sin(phi), phi being the
load angle to the perpendicular of the centre line. Plane strain (wide teeth): E' = E / (1 - v^2).
Compliances are per unit face width (m^2/N: metres of deflection along the load per N/m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gear_twin_sim.gear_config import Material
from gear_twin_sim.mesh.geometry import MeshGeometry, involute

SHEAR_FACTOR = 1.2  # rectangular section
INTEGRATION_POINTS = 400


@dataclass(frozen=True)
class LoadPoint:
    """Where the normal load of a contact at roll length rho meets the tooth centre line."""

    load_angle_rad: np.ndarray
    centre_line_radius_m: np.ndarray


def load_point(geometry: MeshGeometry, member: int, roll_m: np.ndarray) -> LoadPoint:
    """Return the load angle phi = tan(alpha_r) - psi_b and radius r_L = r_b / cos(phi).

    Args:
        geometry: pair geometry.
        member: 0 pinion, 1 gear.
        roll_m: involute roll lengths of the contact points on that member.

    Returns:
        Load angles and the radii where the load line crosses the tooth centre line.
    """
    rb = geometry.base_radius_m[member]
    phi = np.asarray(roll_m, dtype=float) / rb - geometry.base_half_angle_rad[member]
    return LoadPoint(load_angle_rad=phi, centre_line_radius_m=rb / np.cos(phi))


def half_thickness_m(geometry: MeshGeometry, member: int, radius_m: np.ndarray) -> np.ndarray:
    """Half chordal tooth thickness at `radius_m` (involute above, radial flank below r_b)."""
    rb = geometry.base_radius_m[member]
    radius = np.asarray(radius_m, dtype=float)
    pressure = np.arccos(np.clip(rb / radius, -1.0, 1.0))
    inv = np.tan(pressure) - pressure
    half_angle = geometry.base_half_angle_rad[member] - np.where(radius > rb, inv, 0.0)
    return radius * np.sin(half_angle)


def tooth_compliance(geometry: MeshGeometry, member: int, material: Material,
                     roll_m: np.ndarray) -> np.ndarray:
    """Bending + shear + compression compliance of one tooth per unit face width (Weber).

    Args:
        geometry: pair geometry.
        member: 0 pinion, 1 gear.
        material: that member's material.
        roll_m: involute roll lengths of the contact points on that member.

    Returns:
        Compliance along the line of action, m^2/N, one value per roll length.
    """
    young, poisson = material.young_modulus_pa, material.poisson_ratio
    young_plane = young / (1.0 - poisson ** 2)
    shear_modulus = young / (2.0 * (1.0 + poisson))
    rf = geometry.root_radius_m[member]
    ra = geometry.tip_radius_m[member]
    point = load_point(geometry, member, np.atleast_1d(roll_m))
    x_load = point.centre_line_radius_m - rf
    # Sections from the root circle to the load point (or the tip if the load line meets the
    # centre line beyond it: the tip cap is rigid to a slender beam).
    x_end = np.minimum(point.centre_line_radius_m, ra) - rf
    fraction = np.linspace(0.0, 1.0, INTEGRATION_POINTS)
    x = x_end[:, None] * fraction[None, :]
    thickness = 2.0 * half_thickness_m(geometry, member, rf + x)
    bending = np.trapezoid(12.0 * (x_load[:, None] - x) ** 2 / thickness ** 3, x, axis=1)
    area_integral = np.trapezoid(1.0 / thickness, x, axis=1)
    cos2 = np.cos(point.load_angle_rad) ** 2
    sin2 = np.sin(point.load_angle_rad) ** 2
    return (cos2 * bending / young_plane + cos2 * SHEAR_FACTOR * area_integral / shear_modulus
            + sin2 * area_integral / young_plane)


def root_half_angle_rad(geometry: MeshGeometry, member: int) -> float:
    """Half angular tooth thickness at the root circle (theta_f of Sainsot et al. 2004)."""
    rb = geometry.base_radius_m[member]
    rf = geometry.root_radius_m[member]
    if rf >= rb:
        return geometry.base_half_angle_rad[member] - involute(math.acos(rb / rf))
    return geometry.base_half_angle_rad[member]
