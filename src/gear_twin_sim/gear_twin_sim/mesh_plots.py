"""Plots of mesh results (matplotlib imported lazily, Agg backend; never imported by the core)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from gear_twin_sim.mesh.model import MeshModel
    from gear_twin_sim.mesh.static import StaticResult


def plot_static(result: StaticResult, model: MeshModel, path: str | Path) -> None:
    """Draw TE and mesh stiffness against pinion angle and the contact pattern of one tooth.

    The contact pattern shows the load per unit length over the flank (roll length x axial
    position) of the first pit's tooth, or of pinion tooth 0 without pits.

    Args:
        result: quasi-static result.
        model: the model it was computed with.
        path: PNG file to write.
    """
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from gear_twin_sim.mesh import kernels

    angle_deg = np.degrees(result.pinion_angle_rad)
    fig, axes = plt.subplots(3, 1, figsize=(8, 10), constrained_layout=True)
    axes[0].plot(angle_deg, result.te_um)
    axes[0].set_ylabel('loaded TE (um, pinion base circle)')
    axes[1].plot(angle_deg, result.mesh_stiffness_n_per_m / 1e8)
    axes[1].set_ylabel('mesh stiffness (1e8 N/m)')
    axes[1].set_xlabel('pinion angle (deg)')
    pits = model.config.pits
    member, tooth = (0, 0) if not pits else (('pinion', 'gear').index(pits[0].member),
                                             pits[0].tooth)
    row = kernels.C_PINION_TOOTH if member == 0 else kernels.C_GEAR_TOOTH
    mask = (result.cells_int[:, kernels.C_ACTIVE] == 1) & (result.cells_int[:, row] == tooth)
    line = result.cells_float[:, kernels.F_LINE][mask]
    roll = line if member == 0 else model.geometry.line_of_action_m - line
    axial = result.cells_float[:, kernels.F_AXIAL][mask]
    patch = axes[2].scatter(roll * 1e3, axial * 1e3, c=result.load_n_per_m[mask] / 1e3, s=6,
                            cmap='viridis')
    fig.colorbar(patch, ax=axes[2], label='load (N/mm)')
    for pit in pits:
        polygon = np.asarray(pit.vertices_roll_axial_m + pit.vertices_roll_axial_m[:1]) * 1e3
        axes[2].plot(polygon[:, 0], polygon[:, 1], 'r-', lw=1)
    axes[2].set_xlabel(f"roll length on {('pinion', 'gear')[member]} tooth {tooth} (mm)")
    axes[2].set_ylabel('axial position (mm)')
    axes[0].set_title(f'quasi-static loaded TE, pinion torque {result.pinion_torque_nm:g} N m')
    fig.savefig(path, dpi=110)
    plt.close(fig)
