"""Coupling of the thin-slice mesh (gear_twin_sim.mesh) to the 36-DOF structure (Eq. 1-2, 4-5).

Frame (x along the line of action, z along the shafts, origin at the pinion centre O2 in the
mid-face plane): the base plane is y = -r_b1, the pinion tangent point is T1 = (0, -r_b1, 0),
the gear centre is O5 = (T1T2, -(r_b1 + r_b2), 0). A potential contact point with mesh-core
coordinates (s, z) (s along the line of action from T1, z from the face centre) sits at
M = (s, -r_b1, z); the outward pinion-flank normal, in the base plane and perpendicular to the
contact lines s = c + z tan(beta_b), is n = (cos beta_b, 0, -sin beta_b).

Eq. 2: V(M) = {n, O2M x n, -n, -O5M x n} on the pinion-node and gear-node DOFs. It is affine in
(s, z): V(M) = U {1, s, z} with the three constant columns of U (``structural_basis``), so
sum_ij k_ij V V^T (Eq. 4) = U G U^T with G = sum_ij k_ij l_ij c c^T (3 x 3) and
Fe1 (Eq. 5) = U sum_ij k_ij l_ij e_ij c: rank <= 3 whatever the number of cells.
A positive rigid-body pinion rotation is +z; the gear turns about -z (elastic DOFs about +z).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numba as nb
import numpy as np

from gear_twin_sim.dynamics.elements import node_dofs
from gear_twin_sim.mesh import kernels
from gear_twin_sim.mesh.model import MeshModel


def structural_vector(
    s_m: float, z_m: float, base_radius_m: tuple[float, float], line_of_action_m: float,
    base_helix_rad: float,
) -> np.ndarray:
    """Return V(M) of Eq. 2 (12 values: pinion node then gear node DOFs) at base-plane (s, z).

    Args:
        s_m: position along the line of action from T1 (m).
        z_m: axial position from the face centre (m).
        base_radius_m: (r_b1, r_b2).
        line_of_action_m: T1T2 (m).
        base_helix_rad: beta_b.

    Returns:
        {n, O2M x n, -n, -O5M x n}.
    """
    rb1, rb2 = base_radius_m
    n = np.array([math.cos(base_helix_rad), 0.0, -math.sin(base_helix_rad)])
    o2m = np.array([s_m, -rb1, z_m])
    o5m = np.array([s_m - line_of_action_m, rb2, z_m])
    return np.concatenate([n, np.cross(o2m, n), -n, -np.cross(o5m, n)])


def structural_basis(
    mesh: MeshModel, pinion_node: int, gear_node: int, n_dofs: int,
) -> np.ndarray:
    """Return U (n_dofs x 3) with V(M) = U {1, s, z} on the global DOFs (Eq. 2, extended by zeros).

    Args:
        mesh: the mesh model (base radii, line of action, base helix angle).
        pinion_node: 1-based node of the pinion body.
        gear_node: 1-based node of the gear body.
        n_dofs: size of the global DOF vector.

    Returns:
        The basis; column 0 is V at (s, z) = (0, 0), columns 1 and 2 its s and z derivatives.
    """
    g = mesh.geometry
    args = (tuple(g.base_radius_m), g.line_of_action_m, g.base_helix_angle_rad)
    v0 = structural_vector(0.0, 0.0, *args)
    vs = structural_vector(1.0, 0.0, *args) - v0
    vz = structural_vector(0.0, 1.0, *args) - v0
    dofs = np.concatenate([node_dofs(pinion_node), node_dofs(gear_node)])
    if dofs.max() >= n_dofs:
        raise ValueError(f'mesh nodes {pinion_node}, {gear_node} lie beyond {n_dofs} DOFs')
    basis = np.zeros((n_dofs, 3))
    basis[dofs, 0] = v0
    basis[dofs, 1] = vs
    basis[dofs, 2] = vz
    return basis


@dataclass
class CellHistory:
    """Active cells of successive steps, packed to the front of each row (Newmark loop input)."""

    n_cells: np.ndarray      # (steps,) int64
    line: np.ndarray         # (steps, max_cells) s (m)
    axial: np.ndarray        # z (m)
    length: np.ndarray       # cell length (m)
    compliance: np.ndarray   # linear compliance (m^2/N)
    separation: np.ndarray   # e(M_ij) (m)
    radius: np.ndarray       # Lundberg radius (m)
    pair: np.ndarray         # tooth-pair index (int64)

    @classmethod
    def empty(cls, steps: int, max_cells: int) -> CellHistory:
        """Return zeroed buffers for ``steps`` steps."""
        shape = (steps, max_cells)
        return cls(np.zeros(steps, np.int64), *(np.zeros(shape) for _ in range(6)),
                   np.zeros(shape, np.int64))


@nb.njit(cache=True)
def _fill_history(params, angles: np.ndarray, n_cells: np.ndarray, line: np.ndarray,
                  axial: np.ndarray, length: np.ndarray, compliance: np.ndarray,
                  separation: np.ndarray, radius: np.ndarray, pair: np.ndarray) -> None:
    max_cells = line.shape[1]
    cf = np.zeros((kernels.N_FLOAT_FIELDS, max_cells))
    ci = np.zeros((kernels.N_INT_FIELDS, max_cells), dtype=np.int64)
    for i in range(angles.shape[0]):
        kernels.cells_kernel(params, angles[i], cf, ci)
        count = 0
        for c in range(max_cells):
            if ci[kernels.C_ACTIVE, c] == 1:
                line[i, count] = cf[kernels.F_LINE, c]
                axial[i, count] = cf[kernels.F_AXIAL, c]
                length[i, count] = cf[kernels.F_LENGTH, c]
                compliance[i, count] = cf[kernels.F_COMPLIANCE, c]
                separation[i, count] = cf[kernels.F_SEPARATION, c]
                radius[i, count] = cf[kernels.F_RADIUS, c]
                pair[i, count] = ci[kernels.C_PAIR, c]
                count += 1
        n_cells[i] = count


def cell_history(mesh: MeshModel, angles_rad: np.ndarray,
                 out: CellHistory | None = None) -> CellHistory:
    """Evaluate the mesh core's cells (positions from the rigid-body rotation) at every angle.

    Args:
        mesh: the mesh model.
        angles_rad: rigid-body pinion angles of the steps (rad).
        out: optional buffers to reuse (at least len(angles_rad) rows, mesh.max_cells columns).

    Returns:
        The packed cells (views of ``out`` trimmed to the steps when given).
    """
    angles = np.ascontiguousarray(angles_rad, dtype=float)
    steps = angles.shape[0]
    if out is None or out.line.shape[0] < steps or out.line.shape[1] != mesh.max_cells:
        out = CellHistory.empty(steps, mesh.max_cells)
    h = CellHistory(out.n_cells[:steps], out.line[:steps], out.axial[:steps],
                    out.length[:steps], out.compliance[:steps], out.separation[:steps],
                    out.radius[:steps], out.pair[:steps])
    _fill_history(mesh.kernel_params(), angles, h.n_cells, h.line, h.axial, h.length,
                  h.compliance, h.separation, h.radius, h.pair)
    return h


@dataclass
class ContactEvents:
    """Instants inside steps where a spur contact line enters or leaves the active area.

    A spur line is parallel to the face, so it enters (at the gear tip, s_A) and leaves (at
    the pinion tip, s_E) the active area all at once: the mesh force jumps at that instant.
    run_steps splits such a step there (newmark.run_steps).

    Attributes:
        step: index of the step (in the chunk) containing each event, ascending.
        sub: sub-step index of the event, 1 .. sub_steps - 1 (the instant in units of
            dt / sub_steps from the step start, rounded).
        angle_rad: exact rigid-body pinion angle of each event.
        before: the packed cells just before each event (one row per event).
        after: the packed cells just after it.
    """

    step: np.ndarray
    sub: np.ndarray
    angle_rad: np.ndarray
    before: CellHistory
    after: CellHistory

    def kernel_args(self, table_args: tuple) -> tuple:
        """Return the `events` argument of `newmark.run_steps` (with the sub-step table)."""
        def pack(h: CellHistory) -> tuple:
            return (h.n_cells, h.line, h.axial, h.length, h.compliance, h.separation, h.radius,
                    h.pair)
        return (self.step, self.sub, pack(self.before), pack(self.after), table_args)


def contact_events(mesh: MeshModel, start_angle_rad: float, angles_rad: np.ndarray,
                   sub_steps: int, time_of_angle: Callable[[np.ndarray], np.ndarray] | None = None,
                   times_s: np.ndarray | None = None, start_time_s: float = 0.0,
                   stiffness_scale: float = 1.0) -> ContactEvents:
    """Find the spur contact-line entries and exits inside the steps ending at ``angles_rad``.

    Pair m's line lies at s = r_b1 theta + s_I - m p_b (mesh.kernels); it is in the active
    area for s_A <= s <= s_E, so it enters at theta = (s_A - s_I + m p_b) / r_b1 and leaves
    just after theta = (s_E - s_I + m p_b) / r_b1. A helical line's active length changes
    continuously (it is clipped at the area's corners): no events.

    The event's place in its step is its time: at a constant speed the angle's fraction of
    the step; at a varying speed the instant t(theta*) from ``time_of_angle`` (the inverse of
    the rigid angle theta_r(t), rigid_motion.RigidMotion.time_of_angle).

    Args:
        mesh: the mesh model.
        start_angle_rad: rigid-body pinion angle at the start of the first step.
        angles_rad: rigid-body angles at the ends of the steps (ascending).
        sub_steps: sub-steps per step (newmark.SUB_STEPS).
        time_of_angle: t(theta_r) at a varying speed (None: constant speed).
        times_s: times of the step ends (with ``time_of_angle``).
        start_time_s: time of the first step's start (with ``time_of_angle``).
        stiffness_scale: the rig's ``[mesh] stiffness_scale`` s: the cells' linear compliance
            is divided by s, as in DynamicSystem.cells (the Lundberg coefficient is scaled in
            the system's contact law).

    Returns:
        The events in time order, with the cells on both sides of each.
    """
    g = mesh.geometry
    ends = np.asarray(angles_rad, dtype=float)
    starts = np.concatenate([[start_angle_rad], ends[:-1]])
    steps, subs, angles = [], [], []
    if g.axial_shift_m == 0.0 and ends.size:
        period = g.base_pitch_m / g.base_radius_m[0]
        for boundary, leaves in ((g.active_path_m[0], False), (g.active_path_m[1], True)):
            origin = (boundary - g.pitch_point_m) / g.base_radius_m[0]
            # entry: the line is in from theta* on, so theta* in (start, end];
            # exit: it is in up to theta*, so theta* in [start, end)
            rounding = np.ceil if leaves else np.floor
            first = rounding((starts - origin) / period) + (0 if leaves else 1)
            last = rounding((ends - origin) / period) - (1 if leaves else 0)
            for i in np.flatnonzero(last >= first):
                for m in range(int(first[i]), int(last[i]) + 1):
                    angle = origin + m * period
                    steps.append(int(i))
                    if time_of_angle is None:
                        fraction = (angle - starts[i]) / (ends[i] - starts[i])
                        subs.append(int(min(max(round(fraction * sub_steps), 1),
                                            sub_steps - 1)))
                    angles.append(angle)
    if time_of_angle is not None and steps:
        index = np.array(steps, dtype=np.int64)
        ends_t = np.asarray(times_s, dtype=float)
        starts_t = np.concatenate([[start_time_s], ends_t[:-1]])
        fraction = ((time_of_angle(np.array(angles)) - starts_t[index])
                    / (ends_t[index] - starts_t[index]))
        subs = list(np.clip(np.round(fraction * sub_steps), 1, sub_steps - 1).astype(np.int64))
    order = np.lexsort((np.array(subs, dtype=np.int64), np.array(steps, dtype=np.int64)))
    step = np.array(steps, dtype=np.int64)[order]
    sub = np.array(subs, dtype=np.int64)[order]
    angle = np.array(angles, dtype=float)[order]
    if angle.size == 0:
        empty = CellHistory.empty(1, mesh.max_cells)
        return ContactEvents(step, sub, angle, empty, empty)
    # just before / after the instant: far below any physical length (3e-11 m on the base
    # circle), far above the rounding of the angle
    offset = 1e-9 + 1e-14 * np.abs(angle)
    before = cell_history(mesh, angle - offset)
    after = cell_history(mesh, angle + offset)
    if stiffness_scale != 1.0:
        before.compliance[...] /= stiffness_scale
        after.compliance[...] /= stiffness_scale
    return ContactEvents(step, sub, angle, before, after)


def contact_law(mesh: MeshModel, lundberg: bool = True) -> tuple[float, float]:
    """Return (c_L, A0) of the cells' load law; c_L = 0 makes the cells linear (no Hertz).

    Args:
        mesh: the mesh model.
        lundberg: False drops the non-linear Lundberg term (a linear check case).

    Returns:
        The two scalars the compiled contact loop takes.
    """
    scalars = mesh.kernel_params()[0]
    if not lundberg:
        return 0.0, 0.0
    return float(scalars[kernels.S_CONTACT_COEF]), float(scalars[kernels.S_CONTACT_OFFSET])


def mesh_stiffness_matrix(basis: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Return the mesh block of Eq. 4, U G U^T, for the 3 x 3 moment matrix G."""
    return basis @ g @ basis.T


def cell_moments(history: CellHistory, step: int, tangent: np.ndarray) -> np.ndarray:
    """Return G = sum k l c c^T (c = {1, s, z}) of one step for per-cell stiffness ``tangent``."""
    n = int(history.n_cells[step])
    c = np.stack([np.ones(n), history.line[step, :n], history.axial[step, :n]])
    kl = tangent[:n] * history.length[step, :n]
    return (c * kl) @ c.T
