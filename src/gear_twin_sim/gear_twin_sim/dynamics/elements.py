"""Structural elements of the 36-DOF model (paper Sec. 2.1, Fig. 1); each knows its matrices.

Every node carries six DOFs in the paper's order {v, w, u, phi, psi, theta}: translations along
x, y and the shaft axis z, then rotations about x, y and z (theta = torsion). The elastic DOFs
are superimposed on the rigid-body rotation of each shaft (Raclot & Velex 1999), so the
elements below are linear and time-invariant; only the mesh (mesh_coupling.py) varies.

Each element returns its matrices on its own DOFs (``dofs()``, 0-based global indices) so that
the assembly only scatters; the sign convention of bending is dv/dz = psi and dw/dz = -phi
(right-handed rotations of a beam along z).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gear_twin_sim.dynamics.errors import ModelError

DOFS_PER_NODE = 6
V, W, U, PHI, PSI, THETA = range(DOFS_PER_NODE)


def node_dofs(node: int) -> np.ndarray:
    """Return the six 0-based global DOF indices of 1-based ``node``."""
    if node < 1:
        raise ModelError(f'node numbers start at 1, got {node}')
    start = DOFS_PER_NODE * (node - 1)
    return np.arange(start, start + DOFS_PER_NODE)


def _positive(name: str, value: float) -> float:
    number = float(value)
    if not math.isfinite(number) or number <= 0.0:
        raise ModelError(f'{name} must be a finite number > 0, got {value!r}')
    return number


def _non_negative(name: str, value: float) -> float:
    number = float(value)
    if not math.isfinite(number) or number < 0.0:
        raise ModelError(f'{name} must be a finite number >= 0, got {value!r}')
    return number


@dataclass(frozen=True)
class Material:
    """Isotropic linear-elastic material (SI units)."""

    young_pa: float = 2.1e11
    poisson: float = 0.3
    density_kg_m3: float = 7850.0

    def __post_init__(self) -> None:
        _positive('material.young_pa', self.young_pa)
        _positive('material.density_kg_m3', self.density_kg_m3)
        if not 0.0 <= self.poisson < 0.5:
            raise ModelError(f'material.poisson must be in [0, 0.5), got {self.poisson!r}')

    @property
    def shear_pa(self) -> float:
        """Shear modulus G = E / (2 (1 + nu))."""
        return self.young_pa / (2.0 * (1.0 + self.poisson))


@dataclass(frozen=True)
class TimoshenkoBeam:
    """Two-node Timoshenko shaft element, hollow circular section, consistent mass.

    Bending (two planes) follows Przemieniecki's Timoshenko element with shear parameter
    Phi = 12 E I / (kappa G A L^2) and rotary inertia; axial and torsional parts are the
    linear two-node bars. Cowper's shear coefficient of a circular section is used.
    """

    name: str
    node_i: int
    node_j: int
    length_m: float
    outer_diameter_m: float
    inner_diameter_m: float = 0.0
    material: Material = Material()
    #: multiplies the axial and bending stiffness (1: the real shaft; large: laterally rigid)
    stiffening: float = 1.0

    def __post_init__(self) -> None:
        _positive(f'{self.name}.length_m', self.length_m)
        _positive(f'{self.name}.stiffening', self.stiffening)
        _positive(f'{self.name}.outer_diameter_m', self.outer_diameter_m)
        _non_negative(f'{self.name}.inner_diameter_m', self.inner_diameter_m)
        if self.inner_diameter_m >= self.outer_diameter_m:
            raise ModelError(f'{self.name}: inner diameter must be smaller than outer diameter')
        if self.node_i == self.node_j:
            raise ModelError(f'{self.name}: a beam needs two different nodes')

    @property
    def area_m2(self) -> float:
        """Cross-section area."""
        return math.pi / 4.0 * (self.outer_diameter_m**2 - self.inner_diameter_m**2)

    @property
    def second_moment_m4(self) -> float:
        """Diametral second moment of area I (the polar one is 2 I)."""
        return math.pi / 64.0 * (self.outer_diameter_m**4 - self.inner_diameter_m**4)

    @property
    def shear_coefficient(self) -> float:
        """Cowper's shear coefficient of a hollow circular section."""
        nu = self.material.poisson
        m = self.inner_diameter_m / self.outer_diameter_m
        m2 = m * m
        return 6.0 * (1 + nu) * (1 + m2) ** 2 / (
            (7 + 6 * nu) * (1 + m2) ** 2 + (20 + 12 * nu) * m2
        )

    @property
    def shear_parameter(self) -> float:
        """Phi = 12 E I / (kappa G A L^2): 0 gives the Euler-Bernoulli element."""
        mat = self.material
        return 12.0 * mat.young_pa * self.second_moment_m4 / (
            self.shear_coefficient * mat.shear_pa * self.area_m2 * self.length_m**2
        )

    def dofs(self) -> np.ndarray:
        """Return the 12 global DOFs: node i then node j."""
        return np.concatenate([node_dofs(self.node_i), node_dofs(self.node_j)])

    def _bending(self) -> tuple[np.ndarray, np.ndarray]:
        """Return (K, M) of one bending plane on (v1, slope1, v2, slope2)."""
        L = self.length_m
        E = self.material.young_pa
        rho = self.material.density_kg_m3
        inertia = self.second_moment_m4
        phi = self.shear_parameter
        k = E * inertia / ((1 + phi) * L**3) * np.array([
            [12, 6 * L, -12, 6 * L],
            [6 * L, (4 + phi) * L**2, -6 * L, (2 - phi) * L**2],
            [-12, -6 * L, 12, -6 * L],
            [6 * L, (2 - phi) * L**2, -6 * L, (4 + phi) * L**2],
        ])
        p2 = phi * phi
        a = 13 / 35 + 7 * phi / 10 + p2 / 3
        b = (11 / 210 + 11 * phi / 120 + p2 / 24) * L
        c = 9 / 70 + 3 * phi / 10 + p2 / 6
        d = (13 / 420 + 3 * phi / 40 + p2 / 24) * L
        e = (1 / 105 + phi / 60 + p2 / 120) * L**2
        f = (1 / 140 + phi / 60 + p2 / 120) * L**2
        translation = rho * self.area_m2 * L / (1 + phi) ** 2 * np.array([
            [a, b, c, -d],
            [b, e, d, -f],
            [c, d, a, -b],
            [-d, -f, -b, e],
        ])
        rotary = rho * inertia * self._rotary_shape()
        return k, translation + rotary

    def _rotary_shape(self) -> np.ndarray:
        """Return R = int N_r^T N_r dz of one bending plane on (v1, slope1, v2, slope2).

        N_r interpolates the cross-section rotation; rho I R is the rotary-inertia part of the
        consistent mass (Przemieniecki) and 2 rho I R the gyroscopic block (Nelson & McVaugh).
        """
        L = self.length_m
        phi = self.shear_parameter
        p2 = phi * phi
        g = (1 / 10 - phi / 2) * L
        h = (2 / 15 + phi / 6 + p2 / 3) * L**2
        j = (-1 / 30 - phi / 6 + p2 / 6) * L**2
        return 1.0 / ((1 + phi) ** 2 * L) * np.array([
            [6 / 5, g, -6 / 5, g],
            [g, h, -g, j],
            [-6 / 5, -g, 6 / 5, -g],
            [g, j, -g, h],
        ])

    def gyroscopic(self) -> np.ndarray:
        """Return G (12x12 on ``dofs()``, skew) per unit spin about +z: force = -Omega G x'.

        The kinetic energy of the spinning sections, Omega int rho I_p phi' psi dz with
        I_p = 2 I (Nelson & McVaugh 1976; Friswell et al. 2010), with
        psi = N_r q_xz and phi = -N_r t q_yz (the slope of w is -phi), gives by Lagrange
        G[xz, yz] = 2 rho I R t and G[yz, xz] = -2 rho I t R: the matrix of ROSS's
        ShaftElement.G() in this DOF order.
        """
        block = 2.0 * self.material.density_kg_m3 * self.second_moment_m4 * self._rotary_shape()
        xz = [V, PSI, DOFS_PER_NODE + V, DOFS_PER_NODE + PSI]
        yz = [W, PHI, DOFS_PER_NODE + W, DOFS_PER_NODE + PHI]
        t = np.diag([1.0, -1.0, 1.0, -1.0])
        g = np.zeros((12, 12))
        g[np.ix_(xz, yz)] = block @ t
        g[np.ix_(yz, xz)] = -t @ block
        return g

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """Return (K, M), 12x12 on ``dofs()``."""
        L = self.length_m
        mat = self.material
        k = np.zeros((12, 12))
        m = np.zeros((12, 12))
        bar = np.array([[1.0, -1.0], [-1.0, 1.0]])
        bar_mass = np.array([[2.0, 1.0], [1.0, 2.0]]) * L / 6.0
        polar = 2.0 * self.second_moment_m4
        for dof, stiffness, mass in (
            (U, self.stiffening * mat.young_pa * self.area_m2 / L,
             mat.density_kg_m3 * self.area_m2),
            (THETA, mat.shear_pa * polar / L, mat.density_kg_m3 * polar),
        ):
            idx = [dof, DOFS_PER_NODE + dof]
            k[np.ix_(idx, idx)] += stiffness * bar
            m[np.ix_(idx, idx)] += mass * bar_mass
        kb, mb = self._bending()
        # x-z plane: (v, psi) with dv/dz = +psi; y-z plane: (w, phi) with dw/dz = -phi.
        for trans, rot, sign in ((V, PSI, 1.0), (W, PHI, -1.0)):
            idx = [trans, rot, DOFS_PER_NODE + trans, DOFS_PER_NODE + rot]
            t = np.diag([1.0, sign, 1.0, sign])
            k[np.ix_(idx, idx)] += self.stiffening * (t @ kb @ t)
            m[np.ix_(idx, idx)] += t @ mb @ t
        return k, m


@dataclass(frozen=True)
class RigidDisk:
    """Rigid body lumped at a node: a gear body, coupling, slave gear or encoder disk."""

    name: str
    node: int
    mass_kg: float
    polar_inertia_kg_m2: float
    diametral_inertia_kg_m2: float

    def __post_init__(self) -> None:
        _non_negative(f'{self.name}.mass_kg', self.mass_kg)
        _non_negative(f'{self.name}.polar_inertia_kg_m2', self.polar_inertia_kg_m2)
        _non_negative(f'{self.name}.diametral_inertia_kg_m2', self.diametral_inertia_kg_m2)

    @classmethod
    def cylinder(
        cls, name: str, node: int, outer_diameter_m: float, inner_diameter_m: float,
        width_m: float, density_kg_m3: float = 7850.0,
    ) -> RigidDisk:
        """Return the disk of a hollow cylinder (a gear body as the paper's rigid cylinder)."""
        _positive(f'{name}.outer_diameter_m', outer_diameter_m)
        _positive(f'{name}.width_m', width_m)
        _non_negative(f'{name}.inner_diameter_m', inner_diameter_m)
        if inner_diameter_m >= outer_diameter_m:
            raise ModelError(f'{name}: inner diameter must be smaller than outer diameter')
        ro, ri = outer_diameter_m / 2.0, inner_diameter_m / 2.0
        mass = density_kg_m3 * math.pi * (ro**2 - ri**2) * width_m
        polar = 0.5 * mass * (ro**2 + ri**2)
        diametral = mass * ((ro**2 + ri**2) / 4.0 + width_m**2 / 12.0)
        return cls(name, node, mass, polar, diametral)

    def dofs(self) -> np.ndarray:
        """Return the node's six global DOFs."""
        return node_dofs(self.node)

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """Return (K, M): no stiffness, diagonal mass {m, m, m, Id, Id, Ip}."""
        m = np.diag([
            self.mass_kg, self.mass_kg, self.mass_kg,
            self.diametral_inertia_kg_m2, self.diametral_inertia_kg_m2,
            self.polar_inertia_kg_m2,
        ])
        return np.zeros((6, 6)), m

    def gyroscopic(self) -> np.ndarray:
        """Return G (6x6, skew) per unit spin about +z: force = -Omega G x'.

        Euler's equations of a disk spinning at Omega with small tilts phi (about x) and psi
        (about y): I_d phi'' + I_p Omega psi' = M_x, I_d psi'' - I_p Omega phi' = M_y
        (Friswell et al. 2010, rigid rotor and disk models).
        """
        g = np.zeros((6, 6))
        g[PHI, PSI] = self.polar_inertia_kg_m2
        g[PSI, PHI] = -self.polar_inertia_kg_m2
        return g


@dataclass(frozen=True)
class Bearing:
    """Bearing as lumped stiffness to ground (Abousleiman & Velex 2006): radial, axial, tilt."""

    name: str
    node: int
    radial_n_per_m: float
    axial_n_per_m: float
    tilt_nm_per_rad: float = 0.0

    def __post_init__(self) -> None:
        _non_negative(f'{self.name}.radial_n_per_m', self.radial_n_per_m)
        _non_negative(f'{self.name}.axial_n_per_m', self.axial_n_per_m)
        _non_negative(f'{self.name}.tilt_nm_per_rad', self.tilt_nm_per_rad)

    def dofs(self) -> np.ndarray:
        """Return the node's six global DOFs."""
        return node_dofs(self.node)

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """Return (K, M): diagonal stiffness, torsion free, no mass."""
        k = np.diag([
            self.radial_n_per_m, self.radial_n_per_m, self.axial_n_per_m,
            self.tilt_nm_per_rad, self.tilt_nm_per_rad, 0.0,
        ])
        return k, np.zeros((6, 6))


@dataclass(frozen=True)
class TorsionalSpring:
    """Torsional spring on the twist theta_a + ratio * theta_b (node_b None: to ground).

    With ``ratio`` = Z2/Z1 between the pinion- and gear-shaft coupling nodes it is the
    back-to-back loop of the FZG rig (slave gears and torsion shaft) referred to the pinion
    shaft: rigid-body rotations of the loop (theta_b = -theta_a Z1/Z2 about z) do not twist it.
    To ground it is the motor's speed controller holding the loop's rigid-body mode.
    """

    name: str
    node_a: int
    stiffness_nm_per_rad: float
    node_b: int | None = None
    ratio: float = 1.0

    def __post_init__(self) -> None:
        _non_negative(f'{self.name}.stiffness_nm_per_rad', self.stiffness_nm_per_rad)

    def dofs(self) -> np.ndarray:
        """Return the torsion DOF of node a (and of node b)."""
        idx = [node_dofs(self.node_a)[THETA]]
        if self.node_b is not None:
            idx.append(node_dofs(self.node_b)[THETA])
        return np.array(idx)

    def twist_vector(self) -> np.ndarray:
        """Return g such that twist = g . X[dofs()]."""
        return np.array([1.0] if self.node_b is None else [1.0, self.ratio])

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """Return (K, M) = (k g g^T, 0) on ``dofs()``."""
        g = self.twist_vector()
        return self.stiffness_nm_per_rad * np.outer(g, g), np.zeros((g.size, g.size))
