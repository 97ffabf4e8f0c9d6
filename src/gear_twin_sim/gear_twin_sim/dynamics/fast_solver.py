"""The fast solver of one system: modal operators, cell groups and the chunked step loop.

`FastSolver` integrates the same equation with the same scheme as `newmark.run_steps`
(fast_kernel: modal coordinates, contact solve on cell groups); `Simulation` drives either,
by its ``solver`` option ('fast' or 'reference'). docs/performance.md has the accuracy budget
and the measured cost of each part.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from scipy.linalg import eigh

from gear_twin_sim.dynamics import fast_kernel as fk
from gear_twin_sim.dynamics import newmark as nm
from gear_twin_sim.dynamics.errors import SolverError
from gear_twin_sim.dynamics.fast_cells import CellGroups, GroupHistory, event_instants
from gear_twin_sim.mesh.model import MeshModel

if TYPE_CHECKING:
    from gear_twin_sim.dynamics.system import DynamicSystem

#: Entries of Phi^T G1 Phi below this fraction of the largest are the rounding of exact zeros
#: (torsion and bending do not couple gyroscopically).
GYRO_ZERO = 1e-9
#: Largest off-diagonal of Phi^T C Phi, relative to its diagonal, of a damping the modal
#: update can take (pseudo-modal damping is diagonal there to rounding).
DAMPING_OFF_DIAGONAL = 1e-9
#: The gyroscopic force couples only the modes up to this natural frequency (Hz; every mode
#: is kept). Its coupling of a pair of modes scales with Omega1 / omega: on a 1 s run-up
#: 10 -> 50 Hz of the default rig, the TE moves by an RMS of 5.0e-6 of its p-p with the cut
#: at 3 kHz against the force on every mode (1.1e-6 at 6 kHz; 4.0e-5 without the term), and
#: the coupled block is 4 x 6 modes instead of 12 x 18 (6 x 10 at 6 kHz): the first bending
#: pairs of both shafts (1.55-2.46 kHz) and the modes they couple with below 3 kHz
#: (docs/performance.md).
GYRO_MAX_HZ = 3000.0


def gyroscopic_split(gq: np.ndarray, coupled: np.ndarray) -> tuple[
        np.ndarray, np.ndarray, np.ndarray, bool]:
    """The coupled modes of a skew G_q split into two sets X, Y it couples only across.

    The gyroscopic moments of a shaft element couple its two tilts (G. Genta, Dynamics of
    Rotating Systems, Springer 2005): the tilt modes of one bending plane only to those of the
    other, so that the graph of the non-zero entries of G_q is two-coloured.

    Args:
        gq: Phi^T G1 Phi (m x m), entries below GYRO_ZERO of the largest taken as zeros.
        coupled: the modes with a non-zero entry.

    Returns:
        X, Y (mode indices), the block G_q[X, Y] and True; or, when G_q is not skew or has
        no such split, the coupled modes twice, G_q on them and False.
    """
    block = gq[np.ix_(coupled, coupled)]
    scale = max(np.abs(block).max(initial=0.0), 1e-300)
    pattern = np.abs(block) > GYRO_ZERO * scale
    dense = (coupled, coupled, np.ascontiguousarray(block), False)
    if not np.all(np.abs(block + block.T) <= GYRO_ZERO * scale):
        return dense
    colour = np.full(coupled.size, -1)
    for seed in range(coupled.size):
        if colour[seed] >= 0:
            continue
        colour[seed] = 0
        stack = [seed]
        while stack:
            a = stack.pop()
            for c in np.flatnonzero(pattern[a]):
                if colour[c] < 0:
                    colour[c] = 1 - colour[a]
                    stack.append(int(c))
                elif colour[c] == colour[a]:
                    return dense
    x, y = np.flatnonzero(colour == 0), np.flatnonzero(colour == 1)
    if x.size > y.size:  # the longer set inside: longer vector loops
        x, y = y, x
    return (coupled[x], coupled[y], np.ascontiguousarray(block[np.ix_(x, y)]), True)


def _pack(h: GroupHistory, groups: CellGroups) -> fk.GroupsIn:
    return fk.GroupsIn(h.start, h.floats, h.ints, h.n_cells, h.cell_z, h.cell_length,
                       groups.regular_z, groups.regular_length)


def contact_instants(
    mesh: MeshModel, start_angle_rad: float, angles_rad: np.ndarray, sub_steps: int,
    time_of_angle: Callable[[np.ndarray], np.ndarray] | None = None,
    times_s: np.ndarray | None = None, start_time_s: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Steps, sub-step indices and angles of the contact-line events, in time order.

    As `mesh_coupling.contact_events` (the instant's place in its step is its angle fraction
    at a constant speed, its time from ``time_of_angle`` at a varying one), without the cells.
    """
    step, angle, fraction = event_instants(mesh, start_angle_rad, angles_rad)
    if time_of_angle is not None and step.size:
        ends_t = np.asarray(times_s, dtype=float)
        end = ends_t[step]
        begin = np.where(step > 0, ends_t[np.maximum(step - 1, 0)], start_time_s)
        fraction = (time_of_angle(angle) - begin) / (end - begin)
    sub = np.clip(np.round(fraction * sub_steps), 1, sub_steps - 1).astype(np.int64)
    order = np.lexsort((sub, step))
    return step[order], sub[order], angle[order]


class FastSolver:
    """Modal Newmark with the contact solve on cell groups, for one `DynamicSystem`.

    Args:
        system: the assembled system (M, K_c, F0, U, mesh, output DOFs).
        damping: C (n x n), pseudo-modal on the modes of K_bar (damping.modal_damping_matrix).
        mean_moments: G_m, the averaged mesh tangent K_bar = K_c + U G_m U^T was built with.
        dt_s: time step (s).
        tolerance_m, max_iterations: contact-loop convergence (as the reference).
        inertial_load: load per unit rigid-body acceleration (n), F_e2 and the motor's
            feed-forward (simulation._inertial_load).
        gyroscopic: G1 (n x n, force -Omega1 G1 x'), or None.
        max_mode_hz: modes above this natural frequency are dropped (None: every mode).
        gyro_max_hz: the gyroscopic force only on the modes up to this frequency (None: on
            every mode).

    Raises:
        SolverError: the damping is not diagonal in the modes, or no mode is kept.
    """

    def __init__(self, system: DynamicSystem, damping: np.ndarray, mean_moments: np.ndarray,
                 dt_s: float, tolerance_m: float, max_iterations: int,
                 inertial_load: np.ndarray, gyroscopic: np.ndarray | None = None,
                 max_mode_hz: float | None = None,
                 gyro_max_hz: float | None = GYRO_MAX_HZ) -> None:
        self.system = system
        mass = system.mass
        k_bar = system.stiffness + system.basis @ mean_moments @ system.basis.T
        lam, phi = eigh(k_bar, mass)
        frequency = np.sqrt(np.clip(lam, 0.0, None)) / (2.0 * math.pi)
        keep = np.ones(lam.size, bool) if max_mode_hz is None else frequency <= max_mode_hz
        if not keep.any():
            raise SolverError(f'no mode below the cut-off {max_mode_hz} Hz')
        lam, phi = lam[keep], np.ascontiguousarray(phi[:, keep])
        d_full = phi.T @ damping @ phi
        d = np.diag(d_full).copy()
        off = d_full - np.diag(d)
        if np.max(np.abs(off)) > DAMPING_OFF_DIAGONAL * max(np.max(np.abs(d)), 1e-300):
            raise SolverError('the damping matrix is not diagonal in the modes of K_bar: '
                              'use the reference solver')
        #: the kept modes (mass-normalised columns) and their frequencies (Hz)
        self.phi = phi
        self.frequency_hz = frequency[keep]
        self.mass = mass
        b = np.ascontiguousarray(system.basis.T @ phi)
        gq = np.zeros((lam.size, lam.size)) if gyroscopic is None else \
            phi.T @ gyroscopic @ phi
        coupled = np.flatnonzero(np.any(
            np.abs(gq) > GYRO_ZERO * max(np.abs(gq).max(), 1e-300), axis=1))
        if gyro_max_hz is not None:
            coupled = coupled[frequency[keep][coupled] <= gyro_max_hz]
        dofs = system.output_dofs
        rows, cols, gyro_block, skew_pair = gyroscopic_split(gq, coupled)
        outputs = np.stack([phi[dofs[0]] + system.ratio * phi[dofs[1]], phi[dofs[2]],
                            phi[dofs[3]]])
        self.model = fk.ModalModel(b, np.ascontiguousarray(mean_moments),
                                   rows.astype(np.int64), cols.astype(np.int64), gyro_block,
                                   skew_pair, coupled.size > 0,
                                   np.ascontiguousarray(outputs))
        modal_force = phi.T @ system.force
        modal_inertial = phi.T @ inertial_load
        self.dt_s = dt_s
        self.table = fk.operator_table(lam, d, modal_force, modal_inertial, b, mean_moments,
                                       dt_s)
        self.law = fk.ContactLaw(float(system.coefficient), float(system.offset),
                                 float(tolerance_m), int(max_iterations))
        self.groups = CellGroups(system.mesh,
                                 float(getattr(system.rig, 'mesh_stiffness_scale', 1.0)))
        width = system.mesh.max_cells
        self.memory = fk.group_memory(width)
        self._scratch = fk.scratch_arrays(lam.size, width)
        self.q = np.zeros(lam.size)
        self.qd = np.zeros(lam.size)
        self.qdd = np.zeros(lam.size)
        self.pst = np.zeros(15)

    @property
    def modes(self) -> int:
        """Number of modal coordinates."""
        return int(self.q.size)

    def set_state(self, x: np.ndarray, v: np.ndarray, a: np.ndarray, p: np.ndarray) -> None:
        """Set the modal state from a physical one (x, v, a) and the contact state p (15)."""
        pm = self.phi.T @ self.mass
        self.q = pm @ x
        self.qd = pm @ v
        self.qdd = pm @ a
        self.pst = np.array(p, dtype=float)

    def physical(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The state as displacements, velocities and accelerations (n each)."""
        return self.phi @ self.q, self.phi @ self.qd, self.phi @ self.qdd

    def run(self, start_angle_rad: float, angles_rad: np.ndarray, rigid_accel: np.ndarray,
            speed_rad_s: np.ndarray, time_of_angle: Callable | None = None,
            times_s: np.ndarray | None = None,
            start_time_s: float = 0.0,
            out: np.ndarray | None = None) -> tuple[np.ndarray, int]:
        """Integrate one step per rigid-body angle.

        Args:
            start_angle_rad: rigid angle at the start of the first step.
            angles_rad: rigid angles at the step ends.
            rigid_accel: rigid acceleration of each step (rad/s^2), F_e2.
            speed_rad_s: rigid speed at each step end (rad/s), for the gyroscopic term.
            time_of_angle, times_s, start_time_s: at a varying speed, the instants of the
                contact-line events (mesh_coupling.contact_events).
            out: (steps, newmark.N_OUT) C-contiguous array the outputs are written to
                (None: a new one).

        Returns:
            The per-step outputs (steps, newmark.N_OUT) and the number of steps whose contact
            loop missed its tolerance.
        """
        angles = np.ascontiguousarray(angles_rad, dtype=float)
        steps = angles.shape[0]
        ev_step, ev_sub, ev_angle = contact_instants(
            self.system.mesh, start_angle_rad, angles, nm.SUB_STEPS, time_of_angle, times_s,
            start_time_s)
        # just before / after each instant, as mesh_coupling.contact_events
        offset = 1e-9 + 1e-14 * np.abs(ev_angle)
        h = self.groups.at(np.concatenate([angles, ev_angle - offset, ev_angle + offset]))
        if out is None:
            out = np.empty((steps, nm.N_OUT))
        failures = fk.run_fast_steps(
            self.q, self.qd, self.qdd, self.pst, self.table, self.model, self.law,
            np.ascontiguousarray(rigid_accel, float), np.ascontiguousarray(speed_rad_s, float),
            _pack(h, self.groups), ev_step, ev_sub, self.memory, out, *self._scratch)
        return out, int(failures)
