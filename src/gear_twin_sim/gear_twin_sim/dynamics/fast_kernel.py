"""Fast Newmark integration of Eq. 3 in modal coordinates, with the contact solve on groups.

The same equation and scheme as `newmark.run_steps` (average acceleration, the unilateral
contact loop at every step, steps split at contact-line entries and exits), in other
coordinates:

- Structure: with the mass-normalised modes Phi of (K_bar, M), K_bar = K_c + U G_m U^T the
  structure with the averaged mesh stiffness G_m (the modes the pseudo-modal damping is built
  on, damping.py), x = Phi q turns Eq. 3 into
      q'' + D q' + Lambda q = Phi^T (F0 + Fe2) - B^T (g(p) - G_m p),   p = B q,  B = U^T Phi,
  with Lambda and D = Phi^T C Phi diagonal: the structural part of a step is one scalar update
  per mode instead of the 36 x 108 product, and it is exact (the mesh's averaged stiffness
  moved from the left to the right-hand side). With all modes kept it is the reference
  solution in another basis; a cut-off drops the modes above it.
- Contact: p + S g(p) = p_target with S = U^T Khat^-1 U as in newmark.contact_solve, and the
  same semi-smooth Newton iteration on p, where g and its tangent are summed over cell groups
  (fast_cells): w at each cell of a group is w(Delta_bar + d_j) with d_j = (z_j - z_bar) p_2 a
  small fraction of Delta_bar, summed to third order from w and its derivatives at
  Delta_bar (one Lundberg solve per group, not per cell). A group whose spread exceeds
  SPREAD_LIMIT of Delta_bar (partly loaded lines, line ends, tilted pitted lines) is
  evaluated cell by cell with the mesh core's law (lundberg.cell_load).
- Gyroscopic coupling, when given: the force -Omega1(t) G_q q' (G_q = Phi^T G1 Phi) at the
  step end uses the velocity extrapolated from the step start
  (q' + h q''), with the exact speed of each step: this keeps the modal update diagonal, at
  an error of O(h^2) in that force (the reference takes it implicitly with the operators of
  a 1 Hz speed bin; the run-up of the accuracy test compares both). G_q is skew and couples
  the tilt modes of one bending plane only to those of the other: with the coupled modes
  split into those two sets X and Y, G_q = [[0, A], [-A^T, 0]] and the force is A v_Y on X
  and -A^T v_X on Y, one pass over the dense |X| x |Y| block A (a quarter of the dense
  product on X and Y together, half its multiplications; a G_q without that split is taken
  as one dense block).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba as nb
import numpy as np

from gear_twin_sim.dynamics import newmark as nm
from gear_twin_sim.dynamics.fast_cells import (
    Q_A,
    Q_CELLS,
    Q_COMPLIANCE,
    Q_FIRST,
    Q_LENGTH,
    Q_LINE,
    Q_M2,
    Q_M3,
    Q_M4,
    Q_PAIR,
    Q_RADIUS,
    Q_SEPARATION,
    Q_ZDEV,
    Q_ZMEAN,
)
from gear_twin_sim.mesh.lundberg import NEWTON_ITERATIONS, NEWTON_TOLERANCE, cell_load

#: Largest relative spread |p_2| max|z_j - z_bar| / Delta_bar of a group summed by its series;
#: the dropped fourth-order term is below SPREAD_LIMIT^4 / 24 of the group's force (2.6e-7).
SPREAD_LIMIT = 0.05
SIXTH = 1.0 / 6.0
#: Scratch floats of the step (after the m of y).
WORK_SIZE = 48
#: Scratch floats of the step per mode (y, the gyroscopic force, the velocities on X and Y
#: and the force on Y).
Y_SIZE = 5


def scratch_arrays(modes: int, max_groups: int) -> tuple[np.ndarray, np.ndarray]:
    """Return the float and int scratch arrays `run_fast_steps` works in."""
    ints = np.zeros(2 * max(max_groups, 1) + 1, np.int64)
    ints[-1] = -1  # no step before: the first contact solve takes at least two iterations
    return np.zeros(Y_SIZE * modes + WORK_SIZE + 27), ints


class StepOperators(NamedTuple):
    """Per-mode Newmark coefficients of one step length h (y = c0 q + c1 q' + c2 q'' + ...)."""

    c0: np.ndarray     # (m,) (a0 + a1 d) / khat
    c1: np.ndarray     # (a2 + a4 d) / khat
    c2: np.ndarray     # (a3 + a5 d) / khat
    y_force: np.ndarray     # Phi^T F0 / khat
    y_inertial: np.ndarray  # Phi^T (-M R) / khat
    inv_khat: np.ndarray    # 1 / khat
    z: np.ndarray      # (m, 3) B^T / khat
    s: np.ndarray      # (3, 3) U^T Khat^-1 U (the reference's S)
    t: np.ndarray      # (3, 3) (I - B z G_m)^-1: p_target of the reference form
    coefficients: np.ndarray  # (6,) a0..a5
    h: float


class ModalModel(NamedTuple):
    """Constant modal data of one system (independent of the step length)."""

    b: np.ndarray          # (3, m) U^T Phi
    mean_moments: np.ndarray  # (3, 3) G_m
    gyro_rows: np.ndarray     # modes X (kx,): the rows of the block of G_q = Phi^T G1 Phi
    gyro_cols: np.ndarray     # modes Y (ky,): its columns
    gyro_block: np.ndarray    # G_q[X, Y] (kx x ky, dense: the loops vectorise)
    gyro_skew_pair: bool      # G_q[Y, X] = -block^T and G_q[X, X] = G_q[Y, Y] = 0
    has_gyroscopic: bool
    outputs: np.ndarray    # (3, m) rows of Phi: TE (theta2 + ratio theta5), pinion, gear enc.


class ContactLaw(NamedTuple):
    """The cells' law and the contact-loop convergence."""

    coefficient: float
    offset: float
    tolerance_m: float
    max_iterations: int


class OperatorTable(NamedTuple):
    """StepOperators stacked: row 0 the step dt, row k the sub-step k dt / SUB_STEPS."""

    c0: np.ndarray
    c1: np.ndarray
    c2: np.ndarray
    y_force: np.ndarray
    y_inertial: np.ndarray
    inv_khat: np.ndarray
    z: np.ndarray
    s: np.ndarray
    t: np.ndarray
    coefficients: np.ndarray
    h: np.ndarray


class GroupsIn(NamedTuple):
    """Cell groups (fast_cells.GroupHistory arrays) and the regular grid.

    Positions 0 .. steps - 1 are the step ends, then the positions just before each event,
    then those just after.
    """

    start: np.ndarray
    floats: np.ndarray
    ints: np.ndarray
    n_cells: np.ndarray
    cell_z: np.ndarray
    cell_length: np.ndarray
    regular_z: np.ndarray
    regular_length: np.ndarray


#: Columns of the group memory (slots x MEMORY_FIELDS): start values of the group solves,
#: carried between steps: tooth pair, z_bar, w, k and Delta_bar of the last solve.
M_PAIR, M_Z, M_W, M_K, M_DELTA = range(5)
MEMORY_FIELDS = 5


def group_memory(slots: int) -> np.ndarray:
    """Return an empty group memory (no slot in use)."""
    memory = np.zeros((max(slots, 1), MEMORY_FIELDS))
    memory[:, M_PAIR] = -1.0
    return memory


def step_operators(lam: np.ndarray, damping: np.ndarray, modal_force: np.ndarray,
                   modal_inertial: np.ndarray, b: np.ndarray, mean_moments: np.ndarray,
                   h: float) -> StepOperators:
    """Return the operators of step length ``h`` (see the module docstring)."""
    a = nm.newmark_coefficients(h)
    khat = lam + a[0] + a[1] * damping
    inv = 1.0 / khat
    z = np.ascontiguousarray(b.T * inv[:, None])
    s_tilde = b @ z
    t = np.linalg.inv(np.eye(3) - s_tilde @ mean_moments)
    return StepOperators(
        c0=(a[0] + a[1] * damping) * inv, c1=(a[2] + a[4] * damping) * inv,
        c2=(a[3] + a[5] * damping) * inv, y_force=modal_force * inv,
        y_inertial=modal_inertial * inv, inv_khat=inv, z=z,
        s=np.ascontiguousarray(t @ s_tilde), t=np.ascontiguousarray(t), coefficients=a, h=h)


def operator_table(lam: np.ndarray, damping: np.ndarray, modal_force: np.ndarray,
                   modal_inertial: np.ndarray, b: np.ndarray, mean_moments: np.ndarray,
                   dt_s: float, sub_steps: int = nm.SUB_STEPS) -> OperatorTable:
    """Return the operators of the step dt (row 0) and of k dt / sub_steps (row k)."""
    ops = [step_operators(lam, damping, modal_force, modal_inertial, b, mean_moments,
                          (k if k else sub_steps) * dt_s / sub_steps)
           for k in range(sub_steps)]
    ops[0] = step_operators(lam, damping, modal_force, modal_inertial, b, mean_moments, dt_s)
    return OperatorTable(*(np.ascontiguousarray(np.stack([getattr(o, f) for o in ops]))
                           if f != 'h' else np.array([o.h for o in ops])
                           for f in StepOperators._fields))


@nb.njit(cache=True)
def _group_solve(delta: float, lam: float, a: float, coefficient: float,
                 start: float) -> tuple[float, float]:
    """Solve lam w + c_L w (a - ln(w)/2) = delta (> 0) for w by Newton from ``start``.

    Returns:
        w and the slope dDelta/dw there (lundberg.cell_load's law and tolerance).
    """
    if coefficient == 0.0:
        return delta / lam, lam
    w = start
    if not w > 0.0:
        w = delta / (lam + coefficient * (a - 0.5 * math.log(3.0e5)))
    slope = lam
    for _ in range(NEWTON_ITERATIONS):
        log_w = math.log(w)
        residual = lam * w + coefficient * w * (a - 0.5 * log_w) - delta
        slope = lam + coefficient * (a - 0.5 - 0.5 * log_w)
        step = residual / slope
        w_next = w - step
        if w_next <= 0.0:
            w_next = 0.1 * w
        if abs(step) <= NEWTON_TOLERANCE * w_next:
            # the slope at the new w: ln(w_next) = ln(w) - step / w to within (step / w)^2 / 2
            slope -= 0.5 * coefficient * (w_next - w) / w
            return w_next, slope
        w = w_next
    return w, lam + coefficient * (a - 0.5 - 0.5 * math.log(w))


@nb.njit(cache=True, _nrt=False)
def group_forces(p: np.ndarray, n_groups: int, floats: np.ndarray, ints: np.ndarray,
                 cell_z: np.ndarray, cell_length: np.ndarray, regular_z: np.ndarray,
                 regular_length: np.ndarray, coefficient: float, offset: float,
                 memory: np.ndarray, g: np.ndarray, moments: np.ndarray) -> int:
    """Mesh force g = sum w l c and tangent G = sum k l c c^T over the groups at p.

    Returns:
        The number of loaded cells.
    """
    g[:] = 0.0
    moments[:, :] = 0.0
    loaded = 0
    for q in range(n_groups):
        row = floats[q]
        s = row[Q_LINE]
        zbar = row[Q_ZMEAN]
        u = p[2]
        delta = p[0] + s * p[1] + zbar * u - row[Q_SEPARATION]
        spread = abs(u) * row[Q_ZDEV]
        if delta + spread <= 0.0:
            continue
        lam = row[Q_COMPLIANCE]
        radius = row[Q_RADIUS]
        pair = ints[q, Q_PAIR]
        if delta - spread > 0.0 and spread <= SPREAD_LIMIT * delta:
            a = row[Q_A]
            # start value from the memory slot of the same group (pair and z_bar)
            slots = memory.shape[0]
            fpair = float(pair)
            slot = -1
            if q < slots and memory[q, M_PAIR] == fpair and memory[q, M_Z] == zbar:
                slot = q
            else:
                for j in range(slots):
                    if memory[j, M_PAIR] == fpair and memory[j, M_Z] == zbar:
                        slot = j
                        break
            start = -1.0
            if slot >= 0:
                start = memory[slot, M_W] + memory[slot, M_K] * (delta - memory[slot, M_DELTA])
            w, f1 = _group_solve(delta, lam, a, coefficient, start)
            inv_w = 1.0 / w
            f2 = -0.5 * coefficient * inv_w
            f3 = -f2 * inv_w
            w1 = 1.0 / f1
            w1_2 = w1 * w1
            w2 = -f2 * w1_2 * w1
            w3 = (3.0 * f2 * f2 - f1 * f3) * w1_2 * w1_2 * w1
            big_l = row[Q_LENGTH]
            m2 = row[Q_M2]
            m3 = row[Q_M3]
            m4 = row[Q_M4]
            u2 = u * u
            w3u = w3 * u2 * u * SIXTH
            f_0 = big_l * w + 0.5 * w2 * u2 * m2 + w3u * m3
            f_1 = w1 * u * m2 + 0.5 * w2 * u2 * m3 + w3u * m4
            k_0 = big_l * w1 + 0.5 * w3 * u2 * m2
            k_1 = w2 * u * m2 + 0.5 * w3 * u2 * m3
            k_2 = w1 * m2 + w2 * u * m3 + 0.5 * w3 * u2 * m4
            if slot < 0:
                slot = q if q < slots else slots - 1
            memory[slot, M_PAIR] = fpair
            memory[slot, M_Z] = zbar
            memory[slot, M_W] = w
            memory[slot, M_K] = w1
            memory[slot, M_DELTA] = delta
            loaded += ints[q, Q_CELLS]
        else:
            # cell by cell: the mesh core's law at each cell's own Delta
            first = ints[q, Q_FIRST]
            f_0 = 0.0
            f_1 = 0.0
            k_0 = 0.0
            k_1 = 0.0
            k_2 = 0.0
            for c in range(ints[q, Q_CELLS]):
                if first < 0:
                    zc = regular_z[c]
                    lc = regular_length[c]
                else:
                    zc = cell_z[first + c]
                    lc = cell_length[first + c]
                d = zc - zbar
                delta_c = delta + d * u
                if delta_c <= 0.0:
                    continue
                wc, kc = cell_load(delta_c, lam, radius, coefficient, offset)
                f_0 += lc * wc
                f_1 += lc * wc * d
                k_0 += lc * kc
                k_1 += lc * kc * d
                k_2 += lc * kc * d * d
                loaded += 1
        z_f = zbar * f_0 + f_1
        z_k = zbar * k_0 + k_1
        g[0] += f_0
        g[1] += s * f_0
        g[2] += z_f
        moments[0, 0] += k_0
        moments[0, 1] += s * k_0
        moments[0, 2] += z_k
        moments[1, 1] += s * s * k_0
        moments[1, 2] += s * z_k
        moments[2, 2] += zbar * zbar * k_0 + 2.0 * zbar * k_1 + k_2
    moments[1, 0] = moments[0, 1]
    moments[2, 0] = moments[0, 2]
    moments[2, 1] = moments[1, 2]
    return loaded


@nb.njit(cache=True)
def _solve3(j: np.ndarray, f: np.ndarray, out: np.ndarray) -> None:
    nm._solve3(j, f, out)


# reassociation lets the modal loops' sums vectorise (a different summation order only)
@nb.njit(cache=True, _nrt=False, fastmath={'reassoc', 'contract'})
def _modal_step(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, pst: np.ndarray,
                table: OperatorTable, r: int, ra: float, speed: float, model: ModalModel,
                law: ContactLaw, n_groups: int, floats: np.ndarray, ints: np.ndarray,
                cell_z: np.ndarray, cell_length: np.ndarray, regular_z: np.ndarray,
                regular_length: np.ndarray, memory: np.ndarray, y: np.ndarray,
                work: np.ndarray, loaded_prev: int) -> tuple[int, int]:
    """One Newmark step of length table.h[r] in modal coordinates onto the given groups.

    pst: p (3), g (3), G (3 x 3 row-major) of the last step, updated.

    Returns:
        (iterations, negated when the tolerance was not met; loaded cells).
    """
    c0 = table.c0[r]
    c1 = table.c1[r]
    c2 = table.c2[r]
    y_force = table.y_force[r]
    y_inertial = table.y_inertial[r]
    inv_khat = table.inv_khat[r]
    z = table.z[r]
    s = table.s[r]
    t = table.t[r]
    coefficients = table.coefficients[r]
    h = table.h[r]
    m = q.shape[0]
    a0 = coefficients[0]
    a2 = coefficients[2]
    a3 = coefficients[3]
    b = model.b
    gm = model.mean_moments
    pt = work[0:3]
    pt0 = 0.0
    pt1 = 0.0
    pt2 = 0.0
    # gyroscopic force Omega1 G_q q' at the step end, q' extrapolated from the step start
    # (force stays 0 without the term: the scratch is zeroed once)
    force_g = y[m:2 * m]
    if model.has_gyroscopic:
        rows = model.gyro_rows
        cols = model.gyro_cols
        block = model.gyro_block
        pair = model.gyro_skew_pair
        kx = rows.shape[0]
        ky = cols.shape[0]
        vx = y[2 * m:2 * m + kx]
        vy = y[3 * m:3 * m + ky]
        fy = y[4 * m:4 * m + ky]
        for a in range(kx):
            vx[a] = qd[rows[a]] + h * qdd[rows[a]]
        for c in range(ky):
            vy[c] = qd[cols[c]] + h * qdd[cols[c]]
            fy[c] = 0.0
        for a in range(kx):
            row_g = block[a]
            acc = 0.0
            for c in range(ky):
                acc += row_g[c] * vy[c]
            force_g[rows[a]] = speed * acc
            if pair:
                va = vx[a]
                for c in range(ky):
                    fy[c] -= row_g[c] * va
        if pair:
            for c in range(ky):
                force_g[cols[c]] = speed * fy[c]
    for i in range(m):
        yi = (c0[i] * q[i] + c1[i] * qd[i] + c2[i] * qdd[i] + y_force[i] + ra * y_inertial[i]
              - force_g[i] * inv_khat[i])
        y[i] = yi
        pt0 += b[0, i] * yi
        pt1 += b[1, i] * yi
        pt2 += b[2, i] * yi
    pt[0] = pt0
    pt[1] = pt1
    pt[2] = pt2
    target = work[3:6]
    rhs = work[6:9]
    dp = work[9:12]
    jac = work[12:21].reshape((3, 3))
    g = work[21:24]
    big_g = work[24:33].reshape((3, 3))
    p = work[33:36]
    hvec = work[36:39]
    for r in range(3):
        target[r] = t[r, 0] * pt[0] + t[r, 1] * pt[1] + t[r, 2] * pt[2]
    # start value: the previous step's mesh force linearised about its p (as newmark)
    pp = pst[0:3]
    gp_prev = pst[3:6]
    mom = pst[6:15].reshape((3, 3))
    for i in range(3):
        rhs[i] = target[i]
        for j in range(3):
            gp = 0.0
            for k in range(3):
                gp += mom[j, k] * pp[k]
            rhs[i] -= s[i, j] * (gp_prev[j] - gp)
            jac[i, j] = 1.0 if i == j else 0.0
            for k in range(3):
                jac[i, j] += s[i, k] * mom[k, j]
    _solve3(jac, rhs, p)
    s_max = 0.0
    z_max = 0.0
    for qg in range(n_groups):
        s_max = max(s_max, abs(floats[qg, Q_LINE]))
        z_max = max(z_max, abs(floats[qg, Q_ZMEAN]) + floats[qg, Q_ZDEV])
    its = -law.max_iterations
    loaded = 0
    previous = loaded_prev
    for it in range(1, law.max_iterations + 1):
        loaded = group_forces(p, n_groups, floats, ints, cell_z, cell_length, regular_z,
                              regular_length, law.coefficient, law.offset, memory, g, big_g)
        for i in range(3):
            res = p[i] - target[i] + s[i, 0] * g[0] + s[i, 1] * g[1] + s[i, 2] * g[2]
            rhs[i] = -res
            for j in range(3):
                jac[i, j] = (1.0 if i == j else 0.0) + (
                    s[i, 0] * big_g[0, j] + s[i, 1] * big_g[1, j] + s[i, 2] * big_g[2, j])
        _solve3(jac, rhs, dp)
        change = abs(dp[0]) + s_max * abs(dp[1]) + z_max * abs(dp[2])
        for i in range(3):
            p[i] += dp[i]
        if change < law.tolerance_m and loaded == previous:
            for i in range(3):
                g[i] += big_g[i, 0] * dp[0] + big_g[i, 1] * dp[1] + big_g[i, 2] * dp[2]
            its = it
            break
        previous = loaded
    for i in range(3):
        pst[i] = p[i]
        pst[3 + i] = g[i]
        for j in range(3):
            pst[6 + 3 * i + j] = big_g[i, j]
    for i in range(3):
        hvec[i] = g[i] - (gm[i, 0] * p[0] + gm[i, 1] * p[1] + gm[i, 2] * p[2])
    o = model.outputs
    h0 = hvec[0]
    h1 = hvec[1]
    h2 = hvec[2]
    half_h = 0.5 * h
    te = 0.0
    pa = 0.0
    ga = 0.0
    ps = 0.0
    gs = 0.0
    for i in range(m):
        q_new = y[i] - (z[i, 0] * h0 + z[i, 1] * h1 + z[i, 2] * h2)
        acc_new = a0 * (q_new - q[i]) - a2 * qd[i] - a3 * qdd[i]
        v_new = qd[i] + half_h * (qdd[i] + acc_new)
        qd[i] = v_new
        qdd[i] = acc_new
        q[i] = q_new
        te += o[0, i] * q_new
        pa += o[1, i] * q_new
        ga += o[2, i] * q_new
        ps += o[1, i] * v_new
        gs += o[2, i] * v_new
    work[40] = te
    work[41] = pa
    work[42] = ga
    work[43] = ps
    work[44] = gs
    return its, loaded


@nb.njit(cache=True)
def _pairs(n_groups: int, ints: np.ndarray, seen: np.ndarray, loaded_groups: np.ndarray) -> int:
    pairs = 0
    for qg in range(n_groups):
        if loaded_groups[qg] == 0:
            continue
        new = True
        for j in range(pairs):
            if seen[j] == ints[qg, Q_PAIR]:
                new = False
                break
        if new:
            seen[pairs] = ints[qg, Q_PAIR]
            pairs += 1
    return pairs


@nb.njit(cache=True, _nrt=False, nogil=True)
def run_fast_steps(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, pst: np.ndarray,
                   table: OperatorTable, model: ModalModel, law: ContactLaw,
                   rigid_accel: np.ndarray, speed: np.ndarray, groups: GroupsIn,
                   event_step: np.ndarray, event_sub: np.ndarray, memory: np.ndarray,
                   out: np.ndarray, scratch: np.ndarray, int_scratch: np.ndarray) -> int:
    """Advance (q, q', q'', contact state) by ``out.shape[0]`` steps; return failed steps.

    A step inside which a contact line enters or leaves the active area is split there as in
    newmark.run_steps: a sub-step onto the cells just before the instant, the jump of the mesh
    force at fixed displacement (q'' -= B^T dg), a sub-step onto the step-end cells.

    Args:
        q, qd, qdd: modal state (m), updated.
        pst: contact state p, g, G (15), updated (as newmark.run_steps' ``p``).
        table: OperatorTable (row 0: dt; row k: k dt / SUB_STEPS).
        model, law: modal data and contact law.
        rigid_accel: rigid-body pinion acceleration of each step (rad/s^2), F_e2.
        speed: rigid-body pinion speed at each step end (rad/s), for the gyroscopic term.
        groups: the cell groups at the step ends, then just before and just after each event.
        event_step, event_sub: the step of each event (sorted) and its sub-step index
            (1 .. SUB_STEPS - 1).
        memory: group start values, carried between calls.
        out: (steps, newmark.N_OUT) per-step outputs (the reference's channels).
        scratch, int_scratch: from `scratch_arrays` (no allocation here: the loop runs without
            reference counting); int_scratch's last entry carries the loaded-cell count of the
            last step between calls (-1 at the start).
    """
    m = q.shape[0]
    steps = out.shape[0]
    n_events = event_step.shape[0]
    sub_steps = table.h.shape[0]
    y = scratch[0:Y_SIZE * m]
    work = scratch[Y_SIZE * m:Y_SIZE * m + WORK_SIZE]
    rest = Y_SIZE * m + WORK_SIZE
    forces = scratch[rest:rest + 6].reshape((2, 3))
    moments = scratch[rest + 6:rest + 24].reshape((2, 3, 3))
    pvec = scratch[rest + 24:rest + 27]
    width = (int_scratch.shape[0] - 1) // 2
    seen = int_scratch[0:width]
    loaded_groups = int_scratch[width:2 * width]
    b = model.b
    start = groups.start
    failures = 0
    e = 0
    loaded = int_scratch[int_scratch.shape[0] - 1]
    for step in range(steps):
        ra = rigid_accel[step]
        om = speed[step]
        done = 0
        iterations = 0
        converged = True
        # segments of the step: a sub-step to each event in it, then one to the step end
        while True:
            event = e < n_events and event_step[e] == step
            if event:
                r = event_sub[e] - done
                row = steps + e
            else:
                r = 0 if done == 0 else sub_steps - done
                row = step
            if r > 0 or not event:
                g0 = start[row]
                g1 = start[row + 1]
                its, loaded = _modal_step(
                    q, qd, qdd, pst, table, r, ra, om, model, law, g1 - g0, groups.floats[g0:g1],
                    groups.ints[g0:g1], groups.cell_z, groups.cell_length,
                    groups.regular_z, groups.regular_length, memory, y, work, loaded)
                iterations += abs(its)
                converged = converged and its > 0
            if not event:
                break
            done = event_sub[e]
            # the contact set changes at this instant: p and q continuous, g jumps
            for i in range(3):
                pvec[i] = pst[i]
            for side in range(2):
                row = steps + e + side * n_events
                g0 = start[row]
                g1 = start[row + 1]
                loaded = group_forces(pvec, g1 - g0, groups.floats[g0:g1], groups.ints[g0:g1],
                                      groups.cell_z, groups.cell_length, groups.regular_z,
                                      groups.regular_length, law.coefficient, law.offset,
                                      memory, forces[side], moments[side])
            for r_ in range(3):
                pst[3 + r_] += forces[1, r_] - forces[0, r_]
                for c in range(3):
                    pst[6 + 3 * r_ + c] = moments[1, r_, c]
            for i in range(m):
                qdd[i] -= (b[0, i] * (forces[1, 0] - forces[0, 0])
                           + b[1, i] * (forces[1, 1] - forces[0, 1])
                           + b[2, i] * (forces[1, 2] - forces[0, 2]))
            e += 1
        if not converged:
            failures += 1
        # tooth pairs carrying load: a group is loaded when its central deflection, or its
        # most compressed cell, is positive
        g0 = start[step]
        g1 = start[step + 1]
        for qg in range(g0, g1):
            row_f = groups.floats[qg]
            d = pst[0] + row_f[Q_LINE] * pst[1] + row_f[Q_ZMEAN] * pst[2] - row_f[Q_SEPARATION]
            loaded_groups[qg - g0] = 1 if d + abs(pst[2]) * row_f[Q_ZDEV] > 0.0 else 0
        pairs = _pairs(g1 - g0, groups.ints[g0:g1], seen, loaded_groups)
        row_o = out[step]
        row_o[nm.OUT_TE_RAD] = work[40]
        row_o[nm.OUT_DEFLECTION_M] = pst[0]
        row_o[nm.OUT_FORCE_N] = pst[3]
        row_o[nm.OUT_LOADED_CELLS] = loaded
        row_o[nm.OUT_ACTIVE_CELLS] = groups.n_cells[step]
        row_o[nm.OUT_TOOTH_PAIRS] = pairs
        row_o[nm.OUT_ITERATIONS] = iterations
        row_o[nm.OUT_PINION_ANGLE] = work[41]
        row_o[nm.OUT_GEAR_ANGLE] = work[42]
        row_o[nm.OUT_PINION_SPEED] = work[43]
        row_o[nm.OUT_GEAR_SPEED] = work[44]
        row_o[nm.OUT_CONVERGED] = 1.0 if converged else 0.0
    int_scratch[int_scratch.shape[0] - 1] = loaded
    return failures
