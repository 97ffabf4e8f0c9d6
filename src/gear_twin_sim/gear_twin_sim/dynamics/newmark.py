"""Implicit Newmark integration of Eq. 3 with the unilateral contact loop at every step.

Eq. 3, M X'' + C X' + K(t, X) X = F0 + Fe1(t, X) + Fe2(t), is integrated with Newmark's
average-acceleration scheme (beta 1/4, gamma 1/2). The mesh terms of Eq. 4-5 are written as
the non-linear mesh force U g(p): every potential contact point M_ij has the structural vector
V(M_ij) = U c_ij (Eq. 2 is affine in the point's base-plane coordinates, c_ij = {1, s, z}),
so the mesh sees the structure only through the three numbers p = U^T X (mesh_coupling.py).

Per step the structural part is linear and constant: with Khat = K_c + a0 M + a1 C factorised
once (its inverse kept dense, 36x36), X_{n+1} = y - Z g(p) where y = Khat^-1 r_n (Newmark
right-hand side) and Z = Khat^-1 U. The contact problem then reduces to three unknowns,
p + S g(p) = U^T y with S = U^T Z, solved by a semi-smooth Newton iteration: each iterate
recomputes Delta(M_ij) = c_ij . p - e(M_ij) (Eq. 1) at every potential cell, drops the cells with
Delta <= 0 (Heaviside of Eq. 4-5: compressive loads only, no penetration outside the contact
zone), updates the Lundberg tangent stiffness, and repeats until the contact set and loads are
consistent. This is algebraically the full 36-DOF Newton step (Woodbury identity), not a
reduction: the physics is identical to assembling K(t, X) of Eq. 4 every iteration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from gear_twin_sim.dynamics.errors import SolverError
from gear_twin_sim.mesh.lundberg import cell_load

BETA = 0.25
GAMMA = 0.5
#: A step is split at a contact-line entry or exit into whole multiples of dt / SUB_STEPS.
SUB_STEPS = 64

#: Per-step output channels of the compiled loop (columns of the ``out`` array).
OUT_TE_RAD = 0          # true TE at the gear bodies, pinion rad (theta2 + Z2/Z1 theta5)
OUT_DEFLECTION_M = 1    # mesh approach A^T X at the face centre (m)
OUT_FORCE_N = 2         # total normal mesh force (N)
OUT_LOADED_CELLS = 3    # number of cells carrying load
OUT_ACTIVE_CELLS = 4    # number of potential cells inside the contact zone
OUT_TOOTH_PAIRS = 5     # tooth pairs carrying load (contact ratio in use)
OUT_ITERATIONS = 6      # contact-loop iterations of the step
OUT_PINION_ANGLE = 7    # elastic angle of the pinion encoder node (rad, about z)
OUT_GEAR_ANGLE = 8      # elastic angle of the gear encoder node (rad, about z)
OUT_PINION_SPEED = 9    # elastic speed of the pinion encoder node (rad/s)
OUT_GEAR_SPEED = 10     # elastic speed of the gear encoder node (rad/s)
OUT_CONVERGED = 11      # 1 when the contact loop met its tolerance
N_OUT = 12


@dataclass(frozen=True)
class NewmarkOperators:
    """Constant matrices of one time step size (see the module docstring)."""

    dt_s: float
    a_state: np.ndarray  # Khat^-1 [a0 M + a1 C, a2 M + a4 C, a3 M + a5 C] (n x 3n)
    y_force: np.ndarray  # Khat^-1 F0
    y_inertial: np.ndarray  # Khat^-1 (-M R): Fe2 per unit rigid-body acceleration
    z: np.ndarray        # Khat^-1 U
    s: np.ndarray        # U^T Khat^-1 U
    u: np.ndarray        # structural basis U (n x 3)
    coefficients: np.ndarray  # a0..a5


def newmark_coefficients(dt_s: float) -> np.ndarray:
    """Return Newmark's a0..a5 for beta 1/4, gamma 1/2 and step ``dt_s``."""
    if not np.isfinite(dt_s) or dt_s <= 0.0:
        raise SolverError(f'time step must be a finite number > 0, got {dt_s!r}')
    b, g, h = BETA, GAMMA, dt_s
    return np.array([
        1.0 / (b * h * h), g / (b * h), 1.0 / (b * h), 1.0 / (2 * b) - 1.0,
        g / b - 1.0, h * (g / (2 * b) - 1.0),
    ])


def newmark_operators(
    mass: np.ndarray, damping: np.ndarray, stiffness: np.ndarray, force: np.ndarray,
    basis: np.ndarray, rigid_mode: np.ndarray, dt_s: float, *,
    gyroscopic: np.ndarray | None = None, inertial_load: np.ndarray | None = None,
) -> NewmarkOperators:
    """Factorise the structural part for step ``dt_s`` and return the step operators.

    Args:
        mass, damping, stiffness: M, C and K_c (n x n).
        force: F0, the nominal torque vector (n).
        basis: U (n x 3), V(M) = U {1, s, z} (mesh_coupling.structural_basis); zeros if no mesh.
        rigid_mode: R (n), the DOF pattern of a unit rigid-body rotation (Fe2 = -M R theta_r'').
        dt_s: time step (s).
        gyroscopic: Omega1 G1 (n x n, skew) at the speed the operators are for, added to C
            (M x'' + (C + Omega1 G1) x' + K x = F); None: none (Khat^-1 then symmetric).
        inertial_load: the load per unit rigid-body acceleration (n); None: -M R (Fe2 alone).

    Returns:
        The operators of the compiled loop.
    """
    a = newmark_coefficients(dt_s)
    if gyroscopic is not None:
        damping = damping + gyroscopic
    k_hat = stiffness + a[0] * mass + a[1] * damping
    k_inv = np.linalg.inv(k_hat)
    if gyroscopic is None:
        k_inv = 0.5 * (k_inv + k_inv.T)
    load = -(mass @ rigid_mode) if inertial_load is None else np.asarray(inertial_load, float)
    z = k_inv @ basis
    return NewmarkOperators(
        dt_s=dt_s,
        a_state=np.ascontiguousarray(np.hstack([
            k_inv @ (a[0] * mass + a[1] * damping),
            k_inv @ (a[2] * mass + a[4] * damping),
            k_inv @ (a[3] * mass + a[5] * damping)])),
        y_force=k_inv @ force,
        y_inertial=k_inv @ load,
        z=np.ascontiguousarray(z),
        s=np.ascontiguousarray(basis.T @ z),
        u=np.ascontiguousarray(basis),
        coefficients=a,
    )


@dataclass(frozen=True)
class SubStepTable:
    """Operators of the sub-steps k dt / SUB_STEPS, k = 1 .. SUB_STEPS - 1 (row k - 1).

    A step containing a contact-line entry or exit is integrated as two such sub-steps
    (run_steps); minv_u = M^-1 U turns the jump of the mesh force into the jump of the
    acceleration at that instant.
    """

    a_state: np.ndarray       # (SUB_STEPS - 1, n, 3n)
    y_force: np.ndarray       # (SUB_STEPS - 1, n)
    y_inertial: np.ndarray    # (SUB_STEPS - 1, n)
    z: np.ndarray             # (SUB_STEPS - 1, n, 3)
    s: np.ndarray             # (SUB_STEPS - 1, 3, 3)
    coefficients: np.ndarray  # (SUB_STEPS - 1, 6)
    h: np.ndarray             # (SUB_STEPS - 1,) sub-step lengths (s)
    minv_u: np.ndarray        # (n, 3)

    def kernel_args(self) -> tuple:
        """Return the arrays in the order `run_steps` unpacks them."""
        return (self.a_state, self.y_force, self.y_inertial, self.z, self.s, self.coefficients,
                self.h, self.minv_u)


def sub_step_table(
    mass: np.ndarray, damping: np.ndarray, stiffness: np.ndarray, force: np.ndarray,
    basis: np.ndarray, rigid_mode: np.ndarray, dt_s: float, sub_steps: int = SUB_STEPS, *,
    gyroscopic: np.ndarray | None = None, inertial_load: np.ndarray | None = None,
) -> SubStepTable:
    """Return the operators of every sub-step length k dt / sub_steps (k = 1 .. sub_steps - 1).

    Args: as `newmark_operators`, plus the number of sub-steps per step.

    Returns:
        The table `run_steps` uses at contact-line entries and exits.
    """
    if sub_steps < 2:
        raise SolverError(f'sub_steps must be >= 2, got {sub_steps}')
    # all sub-step lengths at once (stacked inverses and products): the same operators as
    # newmark_operators per length, built in a few ms (they are rebuilt per speed bin with a
    # gyroscopic term)
    h = np.array([k * dt_s / sub_steps for k in range(1, sub_steps)])
    a = np.stack([newmark_coefficients(x) for x in h])
    if gyroscopic is not None:
        damping = damping + gyroscopic
    k_hat = stiffness + a[:, 0, None, None] * mass + a[:, 1, None, None] * damping
    k_inv = np.linalg.inv(k_hat)
    if gyroscopic is None:
        k_inv = 0.5 * (k_inv + np.swapaxes(k_inv, 1, 2))
    load = -(mass @ rigid_mode) if inertial_load is None else np.asarray(inertial_load, float)
    z = k_inv @ basis
    state = np.concatenate([
        a[:, 0, None, None] * mass + a[:, 1, None, None] * damping,
        a[:, 2, None, None] * mass + a[:, 4, None, None] * damping,
        a[:, 3, None, None] * mass + a[:, 5, None, None] * damping], axis=2)
    return SubStepTable(
        a_state=np.ascontiguousarray(k_inv @ state),
        y_force=np.ascontiguousarray(k_inv @ force),
        y_inertial=np.ascontiguousarray(k_inv @ load),
        z=np.ascontiguousarray(z),
        s=np.ascontiguousarray(basis.T @ z),
        coefficients=np.ascontiguousarray(a),
        h=h,
        minv_u=np.ascontiguousarray(np.linalg.solve(mass, basis)),
    )


def no_events(n_dofs: int) -> tuple:
    """Return the `events` argument of `run_steps` for a run without contact-line events."""
    cells = (np.zeros(1, np.int64), *(np.zeros((1, 1)) for _ in range(6)),
             np.zeros((1, 1), np.int64))
    table = (np.zeros((1, n_dofs, 3 * n_dofs)), np.zeros((1, n_dofs)), np.zeros((1, n_dofs)),
             np.zeros((1, n_dofs, 3)), np.zeros((1, 3, 3)), np.zeros((1, 6)), np.ones(1),
             np.zeros((n_dofs, 3)))
    return (np.zeros(0, np.int64), np.zeros(0, np.int64), cells, cells, table)


WORK_FIXED = 30


def contact_workspace(max_cells: int) -> np.ndarray:
    """Return the scratch array `contact_solve` needs for up to ``max_cells`` cells."""
    return np.zeros(WORK_FIXED + 2 * max(max_cells, 1))


@nb.njit(cache=True)
def _solve3(j: np.ndarray, f: np.ndarray, out: np.ndarray) -> None:
    """Solve the 3x3 system j out = f by Cramer's rule (j is well conditioned: I + S G)."""
    c00 = j[1, 1] * j[2, 2] - j[1, 2] * j[2, 1]
    c01 = j[1, 2] * j[2, 0] - j[1, 0] * j[2, 2]
    c02 = j[1, 0] * j[2, 1] - j[1, 1] * j[2, 0]
    det = j[0, 0] * c00 + j[0, 1] * c01 + j[0, 2] * c02
    inv = 1.0 / det
    out[0] = inv * (f[0] * c00 + f[1] * (j[0, 2] * j[2, 1] - j[0, 1] * j[2, 2])
                    + f[2] * (j[0, 1] * j[1, 2] - j[0, 2] * j[1, 1]))
    out[1] = inv * (f[0] * c01 + f[1] * (j[0, 0] * j[2, 2] - j[0, 2] * j[2, 0])
                    + f[2] * (j[0, 2] * j[1, 0] - j[0, 0] * j[1, 2]))
    out[2] = inv * (f[0] * c02 + f[1] * (j[0, 1] * j[2, 0] - j[0, 0] * j[2, 1])
                    + f[2] * (j[0, 0] * j[1, 1] - j[0, 1] * j[1, 0]))


@nb.njit(cache=True)
def contact_solve(
    p: np.ndarray, p_target: np.ndarray, s: np.ndarray,
    line: np.ndarray, axial: np.ndarray, length: np.ndarray, compliance: np.ndarray,
    separation: np.ndarray, radius: np.ndarray, n_cells: int, coefficient: float, offset: float,
    tolerance_m: float, max_iterations: int, g: np.ndarray, w: np.ndarray, k: np.ndarray,
    pair: np.ndarray, memory: np.ndarray, memory_pair: np.ndarray, moments: np.ndarray,
    work: np.ndarray,
) -> int:
    """Solve p + S g(p) = p_target for the mesh coordinates p (the unilateral contact loop).

    Unknowns are p and every cell load w; the equations are the three structural ones and,
    per cell, Lundberg's Delta(w) = lam w + c_L w (A0 - ln(R)/2 - ln(w)/2) = c . p - e (Eq. 1,
    the same law as gear_twin_sim.mesh.lundberg). Each iteration is one semi-smooth Newton
    step on all of them together (one logarithm per cell): cells whose load would turn
    tensile leave the contact set, cells of the contact zone with Delta > 0 join it, and the
    loop ends when the contact set is unchanged and p moved by less than the tolerance.

    Args:
        p: start value, overwritten by the solution (3).
        p_target: U^T y (3).
        s: S (3 x 3).
        line: s of each potential cell (m), first ``n_cells`` used.
        axial: z of each cell (m).
        length: cell length (m).
        compliance: linear compliance per unit length (m^2/N).
        separation: e(M_ij) (m).
        radius: equivalent radius of curvature (m).
        n_cells: number of potential cells.
        coefficient: Lundberg's c_L (0: linear cells).
        offset: Lundberg's A0 (mesh.lundberg.lundberg_offset).
        tolerance_m: convergence bound on the deflection change of every cell (m).
        max_iterations: iteration limit.
        g: out, generalised mesh force {sum F, sum F s, sum F z} (3).
        w: out, per-cell load (N/m).
        k: out, per-cell tangent stiffness (N/m^2).
        pair: tooth-pair index of each cell.
        memory: (3, max_cells) the previous solve's per-cell w, k and Delta, updated here; it
            only gives the Newton iteration its start value (w + k dDelta).
        memory_pair: the tooth pair each memory column belongs to (-1: none), updated here.
        moments: out, the tangent G = sum k l c c^T of the last iteration (3 x 3).
        work: scratch space from `contact_workspace` (no allocation in the hot loop).

    Returns:
        Iterations used, negated when the tolerance was not met.
    """
    big_g = work[0:9].reshape((3, 3))
    jac = work[9:18].reshape((3, 3))
    res = work[18:21]
    rhs = work[21:24]
    dp = work[24:27]
    h = work[27:30]
    m = max(n_cells, 1)
    a = work[WORK_FIXED:WORK_FIXED + m]
    r = work[WORK_FIXED + m:WORK_FIXED + 2 * m]
    s_max = 0.0
    z_max = 0.0
    # The cells of a spur line share s, hence R and (without crowning) Delta and w: a logarithm
    # equal to the previous cell's argument is reused (bit-identical, ~20 times fewer logs).
    last_radius = -1.0
    last_a = 0.0
    for c in range(n_cells):
        s_max = max(s_max, abs(line[c]))
        z_max = max(z_max, abs(axial[c]))
        if coefficient == 0.0:
            a[c] = 0.0
        else:
            if radius[c] != last_radius:
                last_radius = radius[c]
                last_a = offset - 0.5 * math.log(last_radius)
            a[c] = last_a
        w[c] = 0.0
        if memory_pair[c] == pair[c] and memory[0, c] > 0.0:
            delta = p[0] + line[c] * p[1] + axial[c] * p[2] - separation[c]
            w[c] = max(memory[0, c] + memory[1, c] * (delta - memory[2, c]), 0.0)
    for it in range(1, max_iterations + 1):
        g[:] = 0.0
        h[:] = 0.0
        big_g[:, :] = 0.0
        changed = False
        last_w = -1.0
        log_w = 0.0
        for c in range(n_cells):
            delta = p[0] + line[c] * p[1] + axial[c] * p[2] - separation[c]
            if w[c] <= 0.0:
                if delta <= 0.0:
                    k[c] = 0.0
                    continue
                changed = True
                # joins the contact set: start from the linear estimate at a typical load
                w[c] = delta / (compliance[c] + coefficient * (a[c] - 0.5 * math.log(3.0e5)))
            if coefficient != 0.0:
                if w[c] != last_w:
                    last_w = w[c]
                    log_w = math.log(last_w)
                slope = compliance[c] + coefficient * (a[c] - 0.5 - 0.5 * log_w)
                r[c] = compliance[c] * w[c] + coefficient * w[c] * (a[c] - 0.5 * log_w) - delta
            else:
                slope = compliance[c]
                r[c] = compliance[c] * w[c] - delta
            k[c] = 1.0 / slope
            fl = w[c] * length[c]
            kl = k[c] * length[c]
            hl = r[c] * kl
            cs = line[c]
            cz = axial[c]
            g[0] += fl
            g[1] += fl * cs
            g[2] += fl * cz
            h[0] += hl
            h[1] += hl * cs
            h[2] += hl * cz
            big_g[0, 0] += kl
            big_g[0, 1] += kl * cs
            big_g[0, 2] += kl * cz
            big_g[1, 1] += kl * cs * cs
            big_g[1, 2] += kl * cs * cz
            big_g[2, 2] += kl * cz * cz
        big_g[1, 0] = big_g[0, 1]
        big_g[2, 0] = big_g[0, 2]
        big_g[2, 1] = big_g[1, 2]
        # (I + S G) dp = -(p + S g - p_target) + S h, then dw_c = k_c (c . dp - r_c)
        for i in range(3):
            res[i] = p[i] - p_target[i] + s[i, 0] * g[0] + s[i, 1] * g[1] + s[i, 2] * g[2]
            rhs[i] = -res[i] + s[i, 0] * h[0] + s[i, 1] * h[1] + s[i, 2] * h[2]
            for j in range(3):
                jac[i, j] = (1.0 if i == j else 0.0) + (
                    s[i, 0] * big_g[0, j] + s[i, 1] * big_g[1, j] + s[i, 2] * big_g[2, j])
        _solve3(jac, rhs, dp)
        for i in range(3):
            p[i] += dp[i]
        g[:] = 0.0
        for c in range(n_cells):
            if k[c] > 0.0:
                w_new = w[c] + k[c] * (dp[0] + line[c] * dp[1] + axial[c] * dp[2] - r[c])
                if w_new <= 0.0:
                    # tensile: the cell leaves the contact set (Heaviside of Eq. 4-5)
                    w_new = 0.0
                    k[c] = 0.0
                    changed = True
                elif coefficient != 0.0 and w_new < 1e-3 * w[c]:
                    w_new = 1e-3 * w[c]  # keep the logarithm's Newton step safe
                    changed = True
                w[c] = w_new
                fl = w_new * length[c]
                g[0] += fl
                g[1] += fl * line[c]
                g[2] += fl * axial[c]
        change = abs(dp[0]) + s_max * abs(dp[1]) + z_max * abs(dp[2])
        if change < tolerance_m and not changed:
            for c in range(n_cells):
                memory[0, c] = w[c]
                memory[1, c] = k[c]
                memory[2, c] = p[0] + line[c] * p[1] + axial[c] * p[2] - separation[c]
                memory_pair[c] = pair[c]
            for c in range(n_cells, memory_pair.shape[0]):
                memory_pair[c] = -1
            moments[:, :] = big_g
            return it
    return -max_iterations


@nb.njit(cache=True)
def cell_forces(
    p: np.ndarray, n_cells: int, line: np.ndarray, axial: np.ndarray, length: np.ndarray,
    compliance: np.ndarray, separation: np.ndarray, radius: np.ndarray, pair: np.ndarray,
    coefficient: float, offset: float, g: np.ndarray, moments: np.ndarray,
    memory: np.ndarray, memory_pair: np.ndarray,
) -> None:
    """Mesh force g and tangent G of a cell set at fixed mesh coordinates p (no contact solve).

    Each cell carries the load of the mesh core's law at Delta = c . p - e (Eq. 1, zero for
    Delta <= 0); used where the contact set changes at an instant (a spur line entering or
    leaving the active area), when p is continuous but g jumps.

    Args:
        p: mesh coordinates (3).
        n_cells .. pair: the cells (packed, first ``n_cells`` used).
        coefficient, offset: Lundberg's c_L and A0.
        g: out, {sum F, sum F s, sum F z} (3).
        moments: out, G = sum k l c c^T (3 x 3).
        memory, memory_pair: out, the per-cell start values of the next contact solve.
    """
    g[:] = 0.0
    moments[:, :] = 0.0
    for c in range(n_cells):
        delta = p[0] + line[c] * p[1] + axial[c] * p[2] - separation[c]
        w, k = cell_load(delta, compliance[c], radius[c], coefficient, offset)
        memory[0, c] = w
        memory[1, c] = k
        memory[2, c] = delta
        memory_pair[c] = pair[c]
        fl = w * length[c]
        kl = k * length[c]
        g[0] += fl
        g[1] += fl * line[c]
        g[2] += fl * axial[c]
        moments[0, 0] += kl
        moments[0, 1] += kl * line[c]
        moments[0, 2] += kl * axial[c]
        moments[1, 1] += kl * line[c] * line[c]
        moments[1, 2] += kl * line[c] * axial[c]
        moments[2, 2] += kl * axial[c] * axial[c]
    moments[1, 0] = moments[0, 1]
    moments[2, 0] = moments[0, 2]
    moments[2, 1] = moments[1, 2]
    for c in range(n_cells, memory_pair.shape[0]):
        memory_pair[c] = -1


@nb.njit(cache=True)
def _newmark_step(
    x: np.ndarray, v: np.ndarray, acc: np.ndarray, state: np.ndarray, p: np.ndarray,
    g: np.ndarray, moments: np.ndarray, a_state: np.ndarray, y_force: np.ndarray,
    y_inertial: np.ndarray, z: np.ndarray, s: np.ndarray, u: np.ndarray,
    coefficients: np.ndarray, h: float, ra: float, nc: int, line: np.ndarray,
    axial: np.ndarray, length: np.ndarray, compliance: np.ndarray, separation: np.ndarray,
    radius: np.ndarray, pair: np.ndarray, coefficient: float, offset: float,
    tolerance_m: float, max_iterations: int, w: np.ndarray, k: np.ndarray,
    memory: np.ndarray, memory_pair: np.ndarray, work: np.ndarray, y: np.ndarray,
    step_work: np.ndarray,
) -> int:
    """One Newmark step of length h onto the given end-of-step cells; return the iterations."""
    n = x.size
    a0 = coefficients[0]
    a2 = coefficients[2]
    a3 = coefficients[3]
    p_target = step_work[0:3]
    p_new = step_work[3:6]
    rhs_p = step_work[6:9]
    jac_p = step_work[9:18].reshape((3, 3))
    np.dot(a_state, state, y)
    for i in range(n):
        y[i] += y_force[i] + ra * y_inertial[i]
    for r in range(3):
        total = 0.0
        for i in range(n):
            total += u[i, r] * y[i]
        p_target[r] = total
    # start value: the previous step's mesh force linearised about its p (tangent G),
    # (I + S G) p = p_target - S (g - G p_prev); the loop then only corrects the change
    for i in range(3):
        rhs_p[i] = p_target[i]
        for j in range(3):
            gp = 0.0
            for q in range(3):
                gp += moments[j, q] * p[q]
            rhs_p[i] -= s[i, j] * (g[j] - gp)
            jac_p[i, j] = (1.0 if i == j else 0.0)
            for q in range(3):
                jac_p[i, j] += s[i, q] * moments[q, j]
    _solve3(jac_p, rhs_p, p_new)
    its = contact_solve(
        p_new, p_target, s, line, axial, length, compliance, separation, radius, nc,
        coefficient, offset, tolerance_m, max_iterations, g, w, k, pair, memory, memory_pair,
        moments, work,
    )
    for r in range(3):
        p[r] = p_new[r]
    for i in range(n):
        x_new = y[i] - (z[i, 0] * g[0] + z[i, 1] * g[1] + z[i, 2] * g[2])
        acc_new = a0 * (x_new - x[i]) - a2 * v[i] - a3 * acc[i]
        v[i] += h * 0.5 * (acc[i] + acc_new)
        acc[i] = acc_new
        x[i] = x_new
        state[i] = x_new
        state[n + i] = v[i]
        state[2 * n + i] = acc_new
    return its


@nb.njit(cache=True)
def run_steps(
    x: np.ndarray, v: np.ndarray, acc: np.ndarray, p: np.ndarray,
    a_state: np.ndarray, y_force: np.ndarray,
    y_inertial: np.ndarray, z: np.ndarray, s: np.ndarray, u: np.ndarray,
    coefficients: np.ndarray, dt_s: float, rigid_accel: np.ndarray,
    n_cells: np.ndarray, line: np.ndarray, axial: np.ndarray, length: np.ndarray,
    compliance: np.ndarray, separation: np.ndarray, radius: np.ndarray, pair: np.ndarray,
    coefficient: float, offset: float, dofs: np.ndarray, ratio: float,
    tolerance_m: float, max_iterations: int, memory: np.ndarray, memory_pair: np.ndarray,
    out: np.ndarray, events: tuple,
) -> int:
    """Advance the state (x, v, acc, p) by ``out.shape[0]`` Newmark steps (compiled hot loop).

    A step inside which a spur contact line enters or leaves the active area (a jump of the
    mesh force at one instant) is split at that instant: a sub-step onto the cells just before
    it, the jump of the mesh force at fixed displacement (acc -= M^-1 U dg, so that the
    equilibrium holds on both sides), and a sub-step onto the step-end cells. Sub-steps are
    whole multiples of dt / SUB_STEPS (operators precomputed), so the instant is placed within
    dt / SUB_STEPS instead of being moved to the step end.

    Args:
        x, v, acc: displacement, velocity and acceleration (n), updated in place.
        p: contact state (15), updated in place: mesh coordinates U^T x (3), the generalised
            mesh force g (3) and its tangent G (3 x 3, row-major) of the last step; they give
            the contact loop its start value.
        a_state .. coefficients: NewmarkOperators fields.
        dt_s: time step (s).
        rigid_accel: rigid-body pinion angular acceleration at the end of each step (rad/s^2).
        n_cells: potential cells at the end of each step; the per-cell 2-D arrays below hold
            them packed in their first n_cells[i] columns (mesh_coupling.CellHistory).
        pair: per-cell tooth-pair index (for the count of pairs in contact).
        coefficient, offset: Lundberg parameters (c_L = 0: linear cells).
        dofs: global DOF of theta at [pinion gear node, gear gear node, pinion encoder node,
            gear encoder node].
        ratio: Z2 / Z1.
        tolerance_m, max_iterations: contact-loop convergence.
        memory, memory_pair: per-cell start values of the Lundberg solves (contact_solve),
            part of the state: keep them between calls.
        out: (steps, N_OUT) per-step outputs, filled.
        events: `ContactEvents.kernel_args(table)` (mesh_coupling): event steps (sorted),
            sub-step index of each event (1 .. SUB_STEPS - 1), the packed cells just before
            and just after each event, and the `SubStepTable` arrays.

    Returns:
        Number of steps whose contact loop missed its tolerance.
    """
    n = x.size
    max_cells = line.shape[1]
    event_step, event_sub, before, after, table = events
    t_a_state, t_y_force, t_y_inertial, t_z, t_s, t_coefficients, t_h, minv_u = table
    n_events = event_step.shape[0]
    sub_steps = t_h.shape[0] + 1
    state = np.empty(3 * n)
    state[:n] = x
    state[n:2 * n] = v
    state[2 * n:] = acc
    # contact-loop memory carried between steps (and calls) in p: g and the tangent G
    g = np.empty(3)
    for r in range(3):
        g[r] = p[3 + r]
    moments = p[6:15].reshape(3, 3)
    g_before = np.empty(3)
    g_after = np.empty(3)
    moments_before = np.empty((3, 3))
    w = np.zeros(max(max_cells, 1))
    k = np.zeros(max(max_cells, 1))
    seen = np.empty(max(max_cells, 1), dtype=np.int64)
    work = np.zeros(WORK_FIXED + 2 * max(max_cells, 1))
    y = np.empty(n)
    step_work = np.empty(18)
    failures = 0
    e = 0
    for step in range(out.shape[0]):
        ra = rigid_accel[step]
        nc = n_cells[step]
        done = 0  # sub-steps of this step already integrated
        iterations = 0
        converged = True
        while e < n_events and event_step[e] == step:
            j = event_sub[e]
            if j > done:
                its = _newmark_step(
                    x, v, acc, state, p, g, moments, t_a_state[j - done - 1],
                    t_y_force[j - done - 1], t_y_inertial[j - done - 1], t_z[j - done - 1],
                    t_s[j - done - 1], u, t_coefficients[j - done - 1], t_h[j - done - 1], ra,
                    before[0][e], before[1][e], before[2][e], before[3][e], before[4][e],
                    before[5][e], before[6][e], before[7][e], coefficient, offset,
                    tolerance_m, max_iterations, w, k, memory, memory_pair, work, y, step_work)
                iterations += abs(its)
                converged = converged and its > 0
                done = j
            # the contact set changes at this instant: p (and x) are continuous, g jumps
            cell_forces(p, before[0][e], before[1][e], before[2][e], before[3][e],
                        before[4][e], before[5][e], before[6][e], before[7][e], coefficient,
                        offset, g_before, moments_before, memory, memory_pair)
            cell_forces(p, after[0][e], after[1][e], after[2][e], after[3][e], after[4][e],
                        after[5][e], after[6][e], after[7][e], coefficient, offset, g_after,
                        moments, memory, memory_pair)
            for r in range(3):
                g[r] += g_after[r] - g_before[r]
            for i in range(n):
                acc[i] -= (minv_u[i, 0] * (g_after[0] - g_before[0])
                           + minv_u[i, 1] * (g_after[1] - g_before[1])
                           + minv_u[i, 2] * (g_after[2] - g_before[2]))
                state[2 * n + i] = acc[i]
            e += 1
        if done == 0:
            its = _newmark_step(
                x, v, acc, state, p, g, moments, a_state, y_force, y_inertial, z, s, u,
                coefficients, dt_s, ra, nc, line[step], axial[step], length[step],
                compliance[step], separation[step], radius[step], pair[step], coefficient,
                offset, tolerance_m, max_iterations, w, k, memory, memory_pair, work, y, step_work)
        else:
            r_ = sub_steps - done - 1
            its = _newmark_step(
                x, v, acc, state, p, g, moments, t_a_state[r_], t_y_force[r_],
                t_y_inertial[r_], t_z[r_], t_s[r_], u, t_coefficients[r_], t_h[r_], ra, nc,
                line[step], axial[step], length[step], compliance[step], separation[step],
                radius[step], pair[step], coefficient, offset, tolerance_m, max_iterations, w,
                k, memory, memory_pair, work, y, step_work)
        iterations += abs(its)
        converged = converged and its > 0
        if not converged:
            failures += 1
        for r in range(3):
            p[3 + r] = g[r]
        loaded = 0
        pairs = 0
        for c in range(nc):
            if w[c] > 0.0:
                loaded += 1
                new_pair = True
                for q in range(pairs):
                    if seen[q] == pair[step, c]:
                        new_pair = False
                        break
                if new_pair:
                    seen[pairs] = pair[step, c]
                    pairs += 1
        row = out[step]
        row[OUT_TE_RAD] = x[dofs[0]] + ratio * x[dofs[1]]
        row[OUT_DEFLECTION_M] = p[0]
        row[OUT_FORCE_N] = g[0]
        row[OUT_LOADED_CELLS] = loaded
        row[OUT_ACTIVE_CELLS] = nc
        row[OUT_TOOTH_PAIRS] = pairs
        row[OUT_ITERATIONS] = iterations
        row[OUT_PINION_ANGLE] = x[dofs[2]]
        row[OUT_GEAR_ANGLE] = x[dofs[3]]
        row[OUT_PINION_SPEED] = v[dofs[2]]
        row[OUT_GEAR_SPEED] = v[dofs[3]]
        row[OUT_CONVERGED] = 1.0 if converged else 0.0
    return failures


def check_failures(failures: int, steps: int) -> None:
    """Raise SolverError when the contact loop failed on any step.

    Raises:
        SolverError: ``failures`` > 0.
    """
    if failures:
        raise SolverError(
            f'the contact loop missed its tolerance on {failures} of {steps} steps; '
            'reduce the time step or raise max_iterations'
        )


@dataclass
class LinearRun:
    """Displacements and velocities of a mesh-free run, one row per step end."""

    x: np.ndarray
    v: np.ndarray


def integrate_linear(
    mass: np.ndarray, damping: np.ndarray, stiffness: np.ndarray, force: np.ndarray,
    x0: np.ndarray, v0: np.ndarray, dt_s: float, steps: int,
    rigid_mode: np.ndarray | None = None, rigid_accel: np.ndarray | None = None,
) -> LinearRun:
    """Integrate M x'' + C x' + K x = F (+ Fe2) without mesh, through the compiled loop.

    Args:
        mass, damping, stiffness: n x n matrices.
        force: constant load (n).
        x0, v0: initial state (n); the initial acceleration follows from the equation.
        dt_s: time step (s).
        steps: number of steps.
        rigid_mode, rigid_accel: optional Fe2 = -M R theta_r'' (R pattern, per-step values).

    Returns:
        The state after every step (steps x n each).
    """
    n = mass.shape[0]
    if steps < 1:
        raise SolverError(f'steps must be >= 1, got {steps}')
    mode = np.zeros(n) if rigid_mode is None else np.asarray(rigid_mode, float)
    accel = np.zeros(steps) if rigid_accel is None else np.asarray(rigid_accel, float)
    ops = newmark_operators(mass, damping, stiffness, force, np.zeros((n, 3)), mode, dt_s)
    x = np.array(x0, dtype=float)
    v = np.array(v0, dtype=float)
    acc = np.linalg.solve(mass, force - damping @ v - stiffness @ x) - mode * accel[0]
    xs = np.empty((steps, n))
    vs = np.empty((steps, n))
    empty = np.zeros((1, 0))
    dofs = np.zeros(4, dtype=np.int64)
    p = np.zeros(15)
    events = no_events(n)
    for step in range(steps):
        out = np.empty((1, N_OUT))
        run_steps(
            x, v, acc, p, ops.a_state, ops.y_force, ops.y_inertial, ops.z,
            ops.s, ops.u, ops.coefficients, dt_s, accel[step:step + 1], np.zeros(1, np.int64),
            empty, empty, empty, empty, empty, empty, np.zeros((1, 0), np.int64), 0.0, 0.0,
            dofs, 1.0, 1e-12, 5, np.zeros((3, 1)), np.full(1, -1, np.int64), out,
            events,
        )
        xs[step] = x
        vs[step] = v
    return LinearRun(xs, vs)
