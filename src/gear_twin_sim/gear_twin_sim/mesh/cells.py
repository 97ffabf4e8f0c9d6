"""The per-position cell set: every potential contact cell M_ij as fixed-size numpy arrays."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gear_twin_sim.mesh import kernels


@dataclass(frozen=True)
class CellSet:
    """Potential contact cells at one rigid-body position (arrays of length max_cells, padded).

    Attributes:
        pinion_angle_rad: the rigid-body pinion angle they were evaluated at.
        active: True for a cell on the active flank area (padding and clipped cells False).
        line_coord_m: s along the transverse line of action from T1.
        axial_coord_m: z across the face from its centre.
        length_m: cell length along its contact line.
        compliance_m2_per_N: linear compliance (bending, shear, compression, foundation of both
            teeth in series) per unit contact length.
        separation_m: e(M_ij) of Eq. 1 (modifications, errors, pits; positive = removed).
        radius_m: equivalent radius of curvature in the normal plane (Lundberg).
        pinion_tooth, gear_tooth: 0-based tooth indices of the pair in contact.
        pair_index: absolute tooth-pair count n (pair n = pinion tooth n mod Z1, gear n mod Z2).
        raw_float, raw_int: the kernel arrays the fields are views of.
    """

    pinion_angle_rad: float
    raw_float: np.ndarray
    raw_int: np.ndarray

    @property
    def active(self) -> np.ndarray:
        """Mask of the cells on the active flank area."""
        return self.raw_int[kernels.C_ACTIVE] == 1

    @property
    def line_coord_m(self) -> np.ndarray:
        """Position along the line of action from T1 (m)."""
        return self.raw_float[kernels.F_LINE]

    @property
    def axial_coord_m(self) -> np.ndarray:
        """Axial position from the face centre (m)."""
        return self.raw_float[kernels.F_AXIAL]

    @property
    def length_m(self) -> np.ndarray:
        """Length of each cell along its contact line (m)."""
        return self.raw_float[kernels.F_LENGTH]

    @property
    def compliance_m2_per_N(self) -> np.ndarray:  # noqa: N802 (unit suffix of the interface)
        """Linear compliance per unit contact length (m^2/N)."""
        return self.raw_float[kernels.F_COMPLIANCE]

    @property
    def separation_m(self) -> np.ndarray:
        """Initial separation e(M_ij) (m, positive = material removed)."""
        return self.raw_float[kernels.F_SEPARATION]

    @property
    def radius_m(self) -> np.ndarray:
        """Equivalent radius of curvature for the Lundberg contact (m)."""
        return self.raw_float[kernels.F_RADIUS]

    @property
    def pinion_tooth(self) -> np.ndarray:
        """0-based pinion tooth index of each cell."""
        return self.raw_int[kernels.C_PINION_TOOTH]

    @property
    def gear_tooth(self) -> np.ndarray:
        """0-based gear tooth index of each cell."""
        return self.raw_int[kernels.C_GEAR_TOOTH]

    @property
    def pair_index(self) -> np.ndarray:
        """Absolute tooth-pair count n of each cell."""
        return self.raw_int[kernels.C_PAIR]

    @property
    def max_cells(self) -> int:
        """Padded size of every array."""
        return int(self.raw_float.shape[1])
