"""Potential contact cells gathered into groups of equal law, for the fast solver (fast_kernel).

The cells of one contact line that share the line coordinate s, the linear compliance, the
initial separation e and the Lundberg radius (every cell of an intact spur line: Eq. 1 then
differs between them only by the axial tilt term z p_2) obey one load law Delta -> w(Delta) at
deflections Delta_j = Delta_bar + (z_j - z_bar) p_2 that differ by a small fraction. A group
keeps its cells' length moments about the length-weighted mean z_bar, so that the sums of the
mesh force over its cells follow from w and its derivatives at Delta_bar (fast_kernel).

An intact line (spur, no pit footprint, no added tooth compliance, no crowning or helix slope)
is one group built directly from the line's position: its s, compliance, radius and e are
those `mesh.kernels.cells_kernel` computes for each of its cells, by the same expressions, and
its cells are the regular grid of the face. Any other position is evaluated by
`cells_kernel` itself and its active cells gathered into groups of equal (s, compliance, e,
radius, tooth pair): pits, breaks, cracks, crowning, helical lines keep the mesh core's exact
cells.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from gear_twin_sim.mesh import kernels
from gear_twin_sim.mesh.model import MeshModel
from gear_twin_sim.mesh.pits import line_meets_pit_box
from gear_twin_sim.mesh.separations import CROWNING, HELIX_SLOPE, modification_separation

# group float fields
(Q_LINE, Q_COMPLIANCE, Q_SEPARATION, Q_RADIUS, Q_A, Q_LENGTH, Q_ZMEAN, Q_M2, Q_M3, Q_M4,
 Q_ZDEV) = range(11)
N_GROUP_FLOATS = 11
# group int fields
Q_PAIR, Q_CELLS, Q_FIRST = range(3)
N_GROUP_INTS = 3


@dataclass
class GroupHistory:
    """Cell groups of successive positions (fast_kernel input), one flat run of groups.

    Attributes:
        start: (positions + 1,) the groups of position i are rows start[i]:start[i + 1].
        floats: (capacity, N_GROUP_FLOATS) Q_* float fields.
        ints: (capacity, N_GROUP_INTS): tooth pair, cell count and the index of the group's
            first cell in ``cell_z`` / ``cell_length`` (-1: the regular face grid).
        n_cells: active cells at each position.
        cell_z, cell_length: (cell capacity,) the cells of the irregular groups.
    """

    start: np.ndarray
    floats: np.ndarray
    ints: np.ndarray
    n_cells: np.ndarray
    cell_z: np.ndarray
    cell_length: np.ndarray

    @classmethod
    def empty(cls, positions: int, groups: int, cells: int) -> GroupHistory:
        """Return zeroed buffers for ``positions`` positions and the given capacities."""
        return cls(np.zeros(positions + 1, np.int64), np.zeros((groups, N_GROUP_FLOATS)),
                   np.zeros((groups, N_GROUP_INTS), np.int64), np.zeros(positions, np.int64),
                   np.zeros(cells), np.zeros(cells))


def regular_grid(mesh: MeshModel) -> tuple[np.ndarray, np.ndarray]:
    """Return (z, length) of the cells of an intact spur line (cells_kernel's regular grid)."""
    g = mesh.geometry
    face = g.face_width_m
    per_line = mesh.cells_per_line
    dz = face / per_line
    cos_b = math.cos(g.base_helix_angle_rad)
    z = np.empty(per_line)
    length = np.empty(per_line)
    for j in range(per_line):
        z0 = -0.5 * face + j * dz
        z1 = min(-0.5 * face + (j + 1) * dz, math.inf)
        z[j] = 0.5 * (z0 + z1)
        length[j] = (z1 - z0) / cos_b
    return z, length


@nb.njit(cache=True, nogil=True)
def _moments(z: np.ndarray, length: np.ndarray, first: int, count: int, out: np.ndarray) -> None:
    """Length, mean z and central length moments 2..4 and max |z - z_bar| of cells."""
    total = 0.0
    zl = 0.0
    for c in range(first, first + count):
        total += length[c]
        zl += length[c] * z[c]
    mean = zl / total
    m2 = 0.0
    m3 = 0.0
    m4 = 0.0
    dev = 0.0
    for c in range(first, first + count):
        d = z[c] - mean
        ld2 = length[c] * d * d
        m2 += ld2
        m3 += ld2 * d
        m4 += ld2 * d * d
        dev = max(dev, abs(d))
    out[Q_LENGTH] = total
    out[Q_ZMEAN] = mean
    out[Q_M2] = m2
    out[Q_M3] = m3
    out[Q_M4] = m4
    out[Q_ZDEV] = dev


@nb.njit(cache=True, nogil=True)
def _gather(cf: np.ndarray, ci: np.ndarray, offset: float, scale: float, floats: np.ndarray,
            ints: np.ndarray, first_group: int, cell_z: np.ndarray, cell_length: np.ndarray,
            first_cell: int) -> tuple[int, int]:
    """Gather cells_kernel's active cells into groups of equal law; return (groups, cells)."""
    n_groups = first_group
    n_cells = first_cell
    for c in range(cf.shape[1]):
        if ci[kernels.C_ACTIVE, c] != 1:
            continue
        s = cf[kernels.F_LINE, c]
        lam = cf[kernels.F_COMPLIANCE, c] / scale
        e = cf[kernels.F_SEPARATION, c]
        radius = cf[kernels.F_RADIUS, c]
        pair = ci[kernels.C_PAIR, c]
        if not (n_groups > first_group and ints[n_groups - 1, Q_PAIR] == pair
                and floats[n_groups - 1, Q_LINE] == s
                and floats[n_groups - 1, Q_COMPLIANCE] == lam
                and floats[n_groups - 1, Q_SEPARATION] == e
                and floats[n_groups - 1, Q_RADIUS] == radius):
            row = floats[n_groups]
            row[Q_LINE] = s
            row[Q_COMPLIANCE] = lam
            row[Q_SEPARATION] = e
            row[Q_RADIUS] = radius
            row[Q_A] = offset - 0.5 * math.log(radius)
            ints[n_groups, Q_PAIR] = pair
            ints[n_groups, Q_CELLS] = 0
            ints[n_groups, Q_FIRST] = n_cells
            n_groups += 1
        cell_z[n_cells] = cf[kernels.F_AXIAL, c]
        cell_length[n_cells] = cf[kernels.F_LENGTH, c]
        ints[n_groups - 1, Q_CELLS] += 1
        n_cells += 1
    for q in range(first_group, n_groups):
        _moments(cell_z, cell_length, ints[q, Q_FIRST], ints[q, Q_CELLS], floats[q])
    return n_groups - first_group, n_cells - first_cell


@nb.njit(cache=True, nogil=True)
def fill_groups(params, regular: np.ndarray, angles: np.ndarray, scale: float,
                start: np.ndarray, floats: np.ndarray, ints: np.ndarray, n_cells: np.ndarray,
                cell_z: np.ndarray, cell_length: np.ndarray) -> int:
    """Fill the cell groups at every rigid-body pinion angle.

    Args:
        params: `MeshModel.kernel_params()`.
        regular: (N_GROUP_FLOATS,) moments of the regular face grid (Q_LENGTH .. Q_ZDEV).
        angles: rigid-body pinion angles (rad).
        scale: the mesh stiffness scale (the cells' compliance is divided by it).
        start .. cell_length: GroupHistory buffers, filled.

    Returns:
        The number of positions evaluated by `cells_kernel` (not intact), or -1 when the
        buffers are too small (nothing usable written).
    """
    scalars, ints_p, table, modifications = params[0], params[1], params[2], params[3]
    pitch_pinion, pitch_gear = params[4], params[5]
    pit_ints, pit_floats = params[6], params[7]
    tooth_ints = params[9]
    n_tables = ints_p[kernels.I_TOOTH_TABLES]
    z1 = ints_p[kernels.I_PINION_TEETH]
    z2 = ints_p[kernels.I_GEAR_TEETH]
    per_line = ints_p[kernels.I_CELLS_PER_LINE]
    n_lines = ints_p[kernels.I_MAX_LINES]
    n_pits = ints_p[kernels.I_PITS]
    pb = scalars[kernels.S_BASE_PITCH]
    s_start = scalars[kernels.S_PATH_START]
    s_end = scalars[kernels.S_PATH_END]
    tan_b = scalars[kernels.S_TAN_BETA_B]
    face = scalars[kernels.S_FACE_WIDTH]
    loa = scalars[kernels.S_LINE_OF_ACTION]
    cos_b = scalars[kernels.S_COS_BETA_B]
    table_start = scalars[kernels.S_TABLE_START]
    table_step = scalars[kernels.S_TABLE_STEP]
    offset = scalars[kernels.S_CONTACT_OFFSET]
    max_cells = ints_p[kernels.I_MAX_CELLS]
    cf = np.zeros((kernels.N_FLOAT_FIELDS, max_cells))
    ci = np.zeros((kernels.N_INT_FIELDS, max_cells), dtype=np.int64)
    pinion_modified = kernels._flank_modified(modifications[0])
    gear_modified = kernels._flank_modified(modifications[1])
    # crowning, helix slope or helical lines: every position through the mesh core's cells
    uniform_lines = (tan_b == 0.0 and modifications[0, CROWNING] == 0.0
                     and modifications[1, CROWNING] == 0.0
                     and modifications[0, HELIX_SLOPE] == 0.0
                     and modifications[1, HELIX_SLOPE] == 0.0)
    full = 0
    group = 0
    cell = 0
    start[0] = 0
    for i in range(angles.shape[0]):
        if group + max_cells > floats.shape[0] or cell + max_cells > cell_z.shape[0]:
            return -1
        angle = angles[i]
        centre0 = scalars[kernels.S_BASE_RADIUS_PINION] * angle + scalars[kernels.S_PITCH_POINT]
        first_pair = math.ceil((centre0 - s_end - 0.5 * face * tan_b) / pb - 1e-12)
        intact = uniform_lines
        if intact:
            for line in range(n_lines):
                pair = first_pair + line
                centre = centre0 - pair * pb
                if not s_start <= centre <= s_end:
                    continue
                pinion_tooth = pair % z1
                gear_tooth = pair % z2
                for t in range(n_tables):
                    if (tooth_ints[t, 0] == 0 and tooth_ints[t, 1] == pinion_tooth) or \
                            (tooth_ints[t, 0] == 1 and tooth_ints[t, 1] == gear_tooth):
                        intact = False
                if n_pits > 0 and (
                        line_meets_pit_box(pit_ints, pit_floats, n_pits, 0, pinion_tooth,
                                           centre, tan_b, -0.5 * face, 0.5 * face)
                        or line_meets_pit_box(pit_ints, pit_floats, n_pits, 1, gear_tooth,
                                              loa - centre, -tan_b, -0.5 * face, 0.5 * face)):
                    intact = False
                if not intact:
                    break
        if not intact:
            full += 1
            kernels.cells_kernel(params, angle, cf, ci)
            added, cells = _gather(cf, ci, offset, scale, floats, ints, group, cell_z,
                                   cell_length, cell)
            group += added
            cell += cells
            n_cells[i] = cells
            start[i + 1] = group
            continue
        eccentric = kernels._eccentricity_separation(modifications, angle, z1 / z2, cos_b)
        count = group
        for line in range(n_lines):
            pair = first_pair + line
            centre = centre0 - pair * pb
            if not s_start <= centre <= s_end:
                continue
            pinion_tooth = pair % z1
            gear_tooth = pair % z2
            s = centre
            roll_gear = loa - s
            # the same expressions, in the same order, as cells_kernel for each of its cells
            e = 0.0
            if pinion_modified:
                e += modification_separation(modifications[0], s, s_end, s_start, 0.0, face)
            if gear_modified:
                e += modification_separation(modifications[1], roll_gear, loa - s_start,
                                             loa - s_end, 0.0, face)
            e += pitch_pinion[pinion_tooth] + pitch_gear[gear_tooth]
            if eccentric != 0.0:
                e += eccentric
            row = floats[count]
            row[Q_LINE] = s
            row[Q_COMPLIANCE] = kernels._table_value(table, table_start, table_step,
                                                     s) * cos_b / scale
            row[Q_SEPARATION] = e
            radius = s * roll_gear / (loa * cos_b)
            row[Q_RADIUS] = radius
            row[Q_A] = offset - 0.5 * math.log(radius)
            for f in range(Q_LENGTH, N_GROUP_FLOATS):
                row[f] = regular[f]
            ints[count, Q_PAIR] = pair
            ints[count, Q_CELLS] = per_line
            ints[count, Q_FIRST] = -1
            count += 1
        n_cells[i] = (count - group) * per_line
        group = count
        start[i + 1] = group
    return full


class CellGroups:
    """The cell-group generator of one mesh model (buffers and the regular grid kept).

    Args:
        mesh: the mesh model.
        stiffness_scale: the cells' linear stiffness is this many times the mesh model's
            (the rig's ``[mesh] stiffness_scale``; 1: the model's own).
    """

    def __init__(self, mesh: MeshModel, stiffness_scale: float = 1.0) -> None:
        self.mesh = mesh
        self.stiffness_scale = float(stiffness_scale)
        self.regular_z, self.regular_length = regular_grid(mesh)
        self.regular = np.zeros(N_GROUP_FLOATS)
        _moments(self.regular_z, self.regular_length, 0, self.regular_z.size, self.regular)
        self._buffer: GroupHistory | None = None

    def at(self, angles_rad: np.ndarray) -> GroupHistory:
        """Return the groups at the rigid-body angles.

        The result views buffers kept for the next call: it is valid until then.
        """
        angles = np.ascontiguousarray(angles_rad, dtype=float)
        positions = angles.shape[0]
        width = self.mesh.max_cells
        out = self._buffer
        if out is None or out.start.shape[0] < positions + 1:
            # intact positions have at most max_lines groups and no irregular cells; the
            # number of events per call grows with the speed in a run-up, so room for a
            # quarter more positions, and capacities that earlier calls grew are kept (not
            # one reallocation and a failed fill per call)
            room = positions + positions // 4 + 64
            groups = room * self.mesh.max_lines + width
            cells = 4 * width
            if out is not None:
                groups = max(groups, out.floats.shape[0])
                cells = max(cells, out.cell_z.shape[0])
            out = GroupHistory.empty(room, groups, cells)
        while True:
            h = GroupHistory(out.start[:positions + 1], out.floats, out.ints,
                             out.n_cells[:positions], out.cell_z, out.cell_length)
            full = fill_groups(self.mesh.kernel_params(), self.regular, angles,
                               self.stiffness_scale, h.start, h.floats, h.ints, h.n_cells,
                               h.cell_z, h.cell_length)
            if full >= 0:
                self._buffer = out
                return h
            # pitted positions need more room: grow both buffers and fill again
            out = GroupHistory.empty(out.start.shape[0] - 1, 2 * out.floats.shape[0],
                                     2 * out.cell_z.shape[0] + positions * width)


@nb.njit(cache=True, nogil=True)
def _event_instants(origin: float, period: float, leaves: bool, start_angle: float,
                    ends: np.ndarray, steps: np.ndarray, angles: np.ndarray,
                    fractions: np.ndarray, count: int) -> int:
    """Append the instants theta* = origin + m period inside each step (mesh_coupling rules)."""
    start = start_angle
    for i in range(ends.shape[0]):
        end = ends[i]
        # entry: the line is in from theta* on, so theta* in (start, end];
        # exit: it is in up to theta*, so theta* in [start, end)
        if leaves:
            first = math.ceil((start - origin) / period)
            last = math.ceil((end - origin) / period) - 1
        else:
            first = math.floor((start - origin) / period) + 1
            last = math.floor((end - origin) / period)
        for m in range(first, last + 1):
            if count == steps.shape[0]:
                return -1
            angle = origin + m * period
            steps[count] = i
            angles[count] = angle
            fractions[count] = (angle - start) / (end - start)
            count += 1
        start = end
    return count


def event_instants(mesh: MeshModel, start_angle_rad: float, angles_rad: np.ndarray,
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Steps, angles and angle fractions of the spur contact-line entries and exits.

    The instants of `mesh_coupling.contact_events` (the same expressions), in one compiled
    pass, unsorted: entries first, then exits.
    """
    g = mesh.geometry
    ends = np.ascontiguousarray(angles_rad, dtype=float)
    if g.axial_shift_m != 0.0 or ends.size == 0:
        return np.zeros(0, np.int64), np.zeros(0), np.zeros(0)
    period = g.base_pitch_m / g.base_radius_m[0]
    span = abs(ends[-1] - start_angle_rad)
    size = 2 * (int(span / period) + 2) + 8
    steps = np.empty(size, np.int64)
    angles = np.empty(size)
    fractions = np.empty(size)
    count = 0
    for boundary, leaves in ((g.active_path_m[0], False), (g.active_path_m[1], True)):
        origin = (boundary - g.pitch_point_m) / g.base_radius_m[0]
        count = _event_instants(origin, period, leaves, float(start_angle_rad), ends, steps,
                                angles, fractions, count)
        if count < 0:
            raise ValueError('rigid-body angles must increase')
    return steps[:count], angles[:count], fractions[:count]
