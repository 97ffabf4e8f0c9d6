"""Pits and spalls as initial separations (Sec. 2.3, Fig. 3-4): e(M_ij) = Pi_ij B_e(t).

Pi_ij is 1 inside the footprint polygon (roll length x axial position on the faulty tooth) and 0
outside. B_e(t) is a Bezier curve of the relative control values, scaled to the pit's maximum
depth, evaluated at t = the relative position of the point along the footprint's profile chord
through it (t = 0 at the chord's lower-roll end, 1 at its upper end), so that the depth fades at
the profile edges the contact lines cross (Fig. 4).
"""

from __future__ import annotations

from math import comb

import numba
import numpy as np

from gear_twin_sim.gear_config import MEMBERS, Pit

# Columns of the packed integer pit table.
PIT_MEMBER, PIT_TOOTH, PIT_FIRST_VERTEX, PIT_VERTEX_COUNT, PIT_CONTROL_COUNT = range(5)
PIT_INT_FIELDS = 5
MAX_CONTROLS = 8
# Columns of the packed float pit table: depth scale, the Bezier control values, then the
# footprint's bounding box (roll min/max, axial min/max) for a cheap test before any edge work.
PIT_DEPTH_SCALE = 0
PIT_ROLL_MIN, PIT_ROLL_MAX, PIT_AXIAL_MIN, PIT_AXIAL_MAX = range(1 + MAX_CONTROLS,
                                                                5 + MAX_CONTROLS)
PIT_FLOAT_FIELDS = 5 + MAX_CONTROLS


def bezier(t: np.ndarray, control: tuple[float, ...]) -> np.ndarray:
    """Bernstein form sum_i C(n,i) t^i (1-t)^(n-i) c_i of the Bezier curve with values `control`."""
    t = np.asarray(t, dtype=float)
    n = len(control) - 1
    return sum(comb(n, i) * t ** i * (1.0 - t) ** (n - i) * c for i, c in enumerate(control))


def pack_pits(pits: tuple[Pit, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return (pit_ints, pit_floats, pit_vertices) arrays for the kernels."""
    ints = np.zeros((max(len(pits), 1), PIT_INT_FIELDS), dtype=np.int64)
    floats = np.zeros((max(len(pits), 1), PIT_FLOAT_FIELDS))
    vertices = [np.zeros((0, 2))]
    first = 0
    for i, pit in enumerate(pits):
        polygon = np.asarray(pit.vertices_roll_axial_m, dtype=float)
        ints[i] = (MEMBERS.index(pit.member), pit.tooth, first, len(polygon),
                   len(pit.bezier_control))
        peak = float(np.max(bezier(np.linspace(0.0, 1.0, 2001), pit.bezier_control)))
        floats[i, PIT_DEPTH_SCALE] = pit.max_depth_m / peak
        floats[i, 1:1 + len(pit.bezier_control)] = pit.bezier_control
        floats[i, PIT_ROLL_MIN], floats[i, PIT_AXIAL_MIN] = polygon.min(axis=0)
        floats[i, PIT_ROLL_MAX], floats[i, PIT_AXIAL_MAX] = polygon.max(axis=0)
        vertices.append(polygon)
        first += len(polygon)
    return ints, floats, np.concatenate(vertices).reshape(-1, 2)


@numba.njit(cache=True)
def _bezier_value(floats: np.ndarray, row: int, count: int, t: float) -> float:
    n = count - 1
    value = 0.0
    binomial = 1.0
    for i in range(count):
        value += binomial * t ** i * (1.0 - t) ** (n - i) * floats[row, 1 + i]
        binomial = binomial * (n - i) / (i + 1)
    return value


@numba.njit(cache=True)
def pit_depth(ints: np.ndarray, floats: np.ndarray, vertices: np.ndarray, n_pits: int,
              member: int, tooth: int, roll_m: float, axial_m: float) -> float:
    """Total pit depth (m) at (roll, axial) of `tooth` of `member` (0 pinion, 1 gear)."""
    depth = 0.0
    for p in range(n_pits):
        if ints[p, PIT_MEMBER] != member or ints[p, PIT_TOOTH] != tooth:
            continue
        first = ints[p, PIT_FIRST_VERTEX]
        count = ints[p, PIT_VERTEX_COUNT]
        below = -np.inf
        above = np.inf
        crossings_below = 0
        for k in range(count):
            r0 = vertices[first + k, 0]
            z0 = vertices[first + k, 1]
            r1 = vertices[first + (k + 1) % count, 0]
            z1 = vertices[first + (k + 1) % count, 1]
            # Half-open rule so that a vertex on the chord counts once.
            if (z0 <= axial_m < z1) or (z1 <= axial_m < z0):
                r_cross = r0 + (axial_m - z0) * (r1 - r0) / (z1 - z0)
                if r_cross <= roll_m:
                    crossings_below += 1
                    below = max(below, r_cross)
                else:
                    above = min(above, r_cross)
        if crossings_below % 2 == 1 and above > below:
            t = (roll_m - below) / (above - below)
            depth += floats[p, PIT_DEPTH_SCALE] * _bezier_value(
                floats, p, ints[p, PIT_CONTROL_COUNT], t)
    return depth


@numba.njit(cache=True)
def line_meets_pit_box(ints: np.ndarray, floats: np.ndarray, n_pits: int, member: int,
                       tooth: int, roll_at_centre_m: float, roll_per_axial: float,
                       axial_low_m: float, axial_high_m: float) -> bool:
    """True when the contact line segment may touch a pit footprint of `tooth` of `member`.

    The segment is roll = roll_at_centre + roll_per_axial * z for z in [axial_low, axial_high];
    it is tested against each footprint's bounding box (inclusive), so False guarantees that no
    point of the segment lies in a footprint (pit depth 0, no pit edge to split cells at).
    """
    for p in range(n_pits):
        if ints[p, PIT_MEMBER] != member or ints[p, PIT_TOOTH] != tooth:
            continue
        z_low = max(axial_low_m, floats[p, PIT_AXIAL_MIN])
        z_high = min(axial_high_m, floats[p, PIT_AXIAL_MAX])
        if z_low > z_high:
            continue
        roll_a = roll_at_centre_m + roll_per_axial * z_low
        roll_b = roll_at_centre_m + roll_per_axial * z_high
        if min(roll_a, roll_b) <= floats[p, PIT_ROLL_MAX] and \
                max(roll_a, roll_b) >= floats[p, PIT_ROLL_MIN]:
            return True
    return False


@numba.njit(cache=True)
def pit_edge_crossings(ints: np.ndarray, vertices: np.ndarray, n_pits: int, member: int,
                       tooth: int, roll_at_centre_m: float, roll_per_axial: float,
                       out: np.ndarray, count: int) -> int:
    """Append to `out[count:]` the axial positions where a contact line crosses pit edges.

    The contact line on the member's flank is roll = roll_at_centre + roll_per_axial * z.
    Cells are split there so that the window Pi_ij is resolved exactly across the face.

    Returns:
        The new number of values in `out`.
    """
    for p in range(n_pits):
        if ints[p, PIT_MEMBER] != member or ints[p, PIT_TOOTH] != tooth:
            continue
        first = ints[p, PIT_FIRST_VERTEX]
        n = ints[p, PIT_VERTEX_COUNT]
        for k in range(n):
            r0 = vertices[first + k, 0]
            z0 = vertices[first + k, 1]
            r1 = vertices[first + (k + 1) % n, 0]
            z1 = vertices[first + (k + 1) % n, 1]
            denominator = (r1 - r0) - roll_per_axial * (z1 - z0)
            if denominator == 0.0:
                continue
            u = (roll_at_centre_m + roll_per_axial * z0 - r0) / denominator
            if 0.0 <= u < 1.0 and count < out.shape[0]:
                out[count] = z0 + u * (z1 - z0)
                count += 1
    return count
