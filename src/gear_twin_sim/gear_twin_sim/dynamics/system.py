"""The assembled 36-DOF system of Eq. 3: structure, mesh coupling, torques, quasi-static state."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gear_twin_sim.dynamics.assembly import Assembly, rigid_body_mode
from gear_twin_sim.dynamics.elements import THETA, node_dofs
from gear_twin_sim.dynamics.errors import ModelError, SolverError
from gear_twin_sim.dynamics.mesh_coupling import (
    CellHistory,
    cell_history,
    cell_moments,
    contact_law,
    structural_basis,
)
from gear_twin_sim.dynamics.newmark import contact_solve, contact_workspace
from gear_twin_sim.dynamics.rig_model import RigModel
from gear_twin_sim.mesh.model import MeshModel

CONTACT_TOLERANCE_M = 1e-9
MAX_CONTACT_ITERATIONS = 60


@dataclass
class QuasiStaticState:
    """Quasi-static solutions K_c X + U g(U^T X) = F0 at a sequence of rigid-body angles."""

    pinion_angle_rad: np.ndarray
    x: np.ndarray            # (n, dofs)
    p: np.ndarray            # (n, 3) mesh coordinates
    mesh_moments: np.ndarray  # (n, 3, 3) tangent G = sum k l c c^T
    force_n: np.ndarray      # total normal mesh force (n)
    te_rad: np.ndarray       # TE at the gear bodies, pinion rad (n)


@dataclass
class DynamicSystem:
    """M, K_c, F0 and the mesh coupling of one rig, gear pair and pinion torque.

    Args:
        rig: the structure.
        mesh: the mesh core model.
        pinion_torque_nm: the loop torque on the pinion shaft (N m).
        lundberg: False makes the cells linear (check cases only).
    """

    rig: RigModel
    mesh: MeshModel
    pinion_torque_nm: float
    lundberg: bool = True
    assembly: Assembly = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not math.isfinite(self.pinion_torque_nm) or self.pinion_torque_nm < 0.0:
            raise ModelError(f'pinion torque must be finite and >= 0, got {self.pinion_torque_nm}')
        self.assembly = self.rig.assembly()
        n = self.assembly.n_dofs
        z1, z2 = self.mesh.geometry.teeth
        self.ratio = z2 / z1
        # the pinion shaft spins at Omega1 about +z, the gear shaft at Omega1 Z1/Z2 about -z
        spin = {node: 1.0 for node in self.rig.pinion_shaft_nodes}
        spin.update({node: -1.0 / self.ratio for node in self.rig.gear_shaft_nodes})
        self.assembly.set_spin(spin)
        self.basis = structural_basis(self.mesh, self.rig.pinion_node, self.rig.gear_node, n)
        # The torque pair of the motor (drive node) and the load (load node), per unit torque.
        self.torque_pattern = np.zeros(n)
        self.torque_pattern[node_dofs(self.rig.drive_node)[THETA]] = 1.0
        self.torque_pattern[node_dofs(self.rig.load_node)[THETA]] = self.ratio
        self.force = self.pinion_torque_nm * self.torque_pattern
        self.rigid_mode = rigid_body_mode(n, self.rig.pinion_shaft_nodes,
                                          self.rig.gear_shaft_nodes, self.ratio)
        self.coefficient, self.offset = contact_law(self.mesh, self.lundberg)
        #: the rig's [mesh] stiffness_scale: cells this many times stiffer (calibration)
        self.mesh_stiffness_scale = float(getattr(self.rig, 'mesh_stiffness_scale', 1.0))
        if self.mesh_stiffness_scale != 1.0:
            self.coefficient /= self.mesh_stiffness_scale
        self.output_dofs = np.array([
            node_dofs(self.rig.pinion_node)[THETA], node_dofs(self.rig.gear_node)[THETA],
            node_dofs(self.rig.pinion_encoder_node)[THETA],
            node_dofs(self.rig.gear_encoder_node)[THETA],
        ], dtype=np.int64)
        try:
            self._k_inv = np.linalg.inv(self.stiffness)
        except np.linalg.LinAlgError:
            raise ModelError('the structure is not held: K_c is singular '
                             '(add bearings or the motor spring)') from None
        self.loop_pretwist_rad = 0.0
        if self.pinion_torque_nm > 0.0 and self.loop_stiffness_nm_per_rad > 0.0:
            self._set_loop_preload()

    @property
    def loop_stiffness_nm_per_rad(self) -> float:
        """Stiffness of the back-to-back loop spring between drive and load nodes (0: none)."""
        total = 0.0
        for spring in self.rig.springs:
            nodes = {spring.node_a, spring.node_b}
            if nodes == {self.rig.drive_node, self.rig.load_node}:
                total += spring.stiffness_nm_per_rad
        return total

    def loop_torque_nm(self, x: np.ndarray) -> np.ndarray:
        """Torque carried by the loop: k_loop (pre-twist - elastic twist) (N m)."""
        twist = np.asarray(x) @ self.torque_pattern
        return self.loop_stiffness_nm_per_rad * (self.loop_pretwist_rad - twist)

    def _set_loop_preload(self) -> None:
        """Pre-twist the loop so that it carries the pinion torque on average (FZG loading).

        The FZG load is set by twisting the locked loop with a lever and weights and bolting
        the load clutch: the loop spring is in series with the test-gear path, so its
        pre-twist phi0 is T / k_loop plus the path's own twist under T. The equivalent nodal
        load of the pre-twist is F0 = k_loop phi0 g (g = torque_pattern).
        """
        k = self.loop_stiffness_nm_per_rad
        torque = self.pinion_torque_nm
        angles = np.arange(8) * self.mesh.mesh_period_rad / 8
        phi0 = torque / k
        for _ in range(30):
            self.loop_pretwist_rad = phi0
            self.force = k * phi0 * self.torque_pattern
            x = self.quasi_static(angles).x
            phi_new = torque / k + float(np.mean(x @ self.torque_pattern))
            if abs(phi_new - phi0) <= 1e-10 * abs(phi0):
                break
            phi0 = phi_new
        self.loop_pretwist_rad = phi0
        self.force = k * phi0 * self.torque_pattern

    @property
    def mass(self) -> np.ndarray:
        """Global mass matrix M."""
        return self.assembly.mass

    @property
    def stiffness(self) -> np.ndarray:
        """Constant stiffness K_c (shafts, bearings, loop, motor)."""
        return self.assembly.stiffness

    @property
    def gyroscopic(self) -> np.ndarray:
        """Skew G1: the gyroscopic force is -Omega1 G1 x' at pinion spin Omega1 (rad/s)."""
        return self.assembly.gyroscopic

    def te_rad(self, x: np.ndarray) -> np.ndarray:
        """TE at the gear bodies (pinion rad): theta2 + (Z2/Z1) theta5 of the elastic DOFs."""
        x = np.asarray(x)
        return x[..., self.output_dofs[0]] + self.ratio * x[..., self.output_dofs[1]]

    def cells(self, angles_rad: np.ndarray, out: CellHistory | None = None) -> CellHistory:
        """Return the packed potential cells at the rigid-body angles.

        With a mesh stiffness scale s != 1 the cells' linear compliance is divided by s (and
        the Lundberg coefficient, in ``__post_init__``): a cell carries about s times the
        load at the same approach.
        """
        history = cell_history(self.mesh, angles_rad, out)
        if self.mesh_stiffness_scale != 1.0:
            history.compliance[...] /= self.mesh_stiffness_scale
        return history

    def solve_contact(self, history: CellHistory, step: int, p: np.ndarray, target: np.ndarray,
                      s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """Solve p + S g(p) = target at one step's cells; return (p, g, tangent k, iterations).

        Raises:
            SolverError: the contact loop did not converge.
        """
        m = history.line.shape[1]
        g = np.zeros(3)
        w = np.zeros(max(m, 1))
        k = np.zeros(max(m, 1))
        p = np.array(p, dtype=float)
        its = contact_solve(p, np.asarray(target, float), np.ascontiguousarray(s),
                            history.line[step], history.axial[step], history.length[step],
                            history.compliance[step], history.separation[step],
                            history.radius[step], int(history.n_cells[step]), self.coefficient,
                            self.offset, CONTACT_TOLERANCE_M, MAX_CONTACT_ITERATIONS, g, w, k,
                            history.pair[step], np.zeros((3, max(m, 1))),
                            np.full(max(m, 1), -1, np.int64), np.zeros((3, 3)),
                            contact_workspace(m))
        if its < 0:
            raise SolverError(f'quasi-static contact did not converge at step {step}')
        return p, g, k, its

    def quasi_static(self, angles_rad: np.ndarray) -> QuasiStaticState:
        """Solve the static equilibrium K_c X + U g(U^T X) = F0 at each rigid-body angle.

        Args:
            angles_rad: rigid-body pinion angles (rad).

        Returns:
            The states, tangent mesh moments, forces and TE.
        """
        angles = np.atleast_1d(np.asarray(angles_rad, dtype=float))
        history = self.cells(angles)
        y = self._k_inv @ self.force
        z = self._k_inv @ self.basis
        s = self.basis.T @ z
        target = self.basis.T @ y
        n = angles.size
        xs = np.zeros((n, self.assembly.n_dofs))
        ps = np.zeros((n, 3))
        moments = np.zeros((n, 3, 3))
        force = np.zeros(n)
        p = target.copy()
        # start above contact: the rigid approach carrying the torque on one tooth pair
        p[0] = abs(target[0]) * 0.5 if target[0] else 1e-6
        for i in range(n):
            p, g, k, _ = self.solve_contact(history, i, p, target, s)
            xs[i] = y - z @ g
            ps[i] = p
            moments[i] = cell_moments(history, i, k)
            force[i] = g[0]
        return QuasiStaticState(angles, xs, ps, moments, force, self.te_rad(xs))

    def mean_mesh_moments(self, positions: int = 32) -> np.ndarray:
        """Return the tangent G averaged over one mesh period at this load (modes, damping)."""
        if positions < 2:
            raise SolverError(f'need at least 2 positions per mesh period, got {positions}')
        angles = np.arange(positions) * self.mesh.mesh_period_rad / positions
        return self.quasi_static(angles).mesh_moments.mean(axis=0)

    def mesh_stiffness_matrix(self, moments: np.ndarray) -> np.ndarray:
        """Return U G U^T (Eq. 4 mesh block on the global DOFs)."""
        return self.basis @ moments @ self.basis.T
