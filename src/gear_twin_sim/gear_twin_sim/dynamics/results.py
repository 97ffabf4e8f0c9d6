"""Per-step outputs of the dynamic model (what the Newmark loop records at every step)."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from gear_twin_sim.dynamics import newmark as nm


@dataclass(frozen=True)
class StepResults:
    """One row per solver step (arrays of equal length).

    Attributes:
        time_s: simulated time at the end of the step.
        pinion_angle_rad: rigid-body pinion angle (drive direction).
        te_rad: true TE at the gear bodies (pinion rad): positive when the pinion leads.
        te_um: the same on the pinion base circle (um).
        mesh_deflection_m: mesh approach along the normal at the face centre, A^T X (m).
        mesh_force_n: total normal mesh force (N).
        tooth_pairs: tooth pairs carrying load (the contact ratio in use).
        loaded_cells: cells carrying load; active_cells: cells inside the contact zone.
        contact_loss: True when no cell carries load (total contact loss).
        partial_loss: True when some cell in the contact zone is unloaded (Delta <= 0).
        iterations: contact-loop iterations of the step.
        pinion_encoder_angle_rad, gear_encoder_angle_rad: total angles (rigid + elastic) of
            the encoder nodes, each in its own drive direction (rad).
        pinion_encoder_speed_rad_s, gear_encoder_speed_rad_s: their speeds (rad/s).
        encoder_te_rad: TE seen at the encoder nodes, theta1_enc - (Z2/Z1) theta2_enc less
            its rigid-body part (pinion rad): what the encoders measure (Sec. 3.2), the gear-body
            TE plus the shaft twist between the gears and the encoders.
    """

    time_s: np.ndarray
    pinion_angle_rad: np.ndarray
    te_rad: np.ndarray
    te_um: np.ndarray
    mesh_deflection_m: np.ndarray
    mesh_force_n: np.ndarray
    tooth_pairs: np.ndarray
    loaded_cells: np.ndarray
    active_cells: np.ndarray
    contact_loss: np.ndarray
    partial_loss: np.ndarray
    iterations: np.ndarray
    pinion_encoder_angle_rad: np.ndarray
    gear_encoder_angle_rad: np.ndarray
    pinion_encoder_speed_rad_s: np.ndarray
    gear_encoder_speed_rad_s: np.ndarray
    encoder_te_rad: np.ndarray

    @classmethod
    def from_loop(cls, time_s: np.ndarray, pinion_angle_rad: np.ndarray, out: np.ndarray,
                  pinion_speed_rad_s: np.ndarray | float, ratio: float,
                  base_radius_m: float) -> StepResults:
        """Convert the compiled loop's output array into named channels (total encoder angles).

        The gear shaft turns about -z: its angle in its own drive direction is
        theta_rigid / ratio minus its elastic DOF theta (about +z).

        Args:
            time_s: step-end times (s).
            pinion_angle_rad: rigid-body pinion angle theta_r at those times (rad).
            out: the compiled loop's (steps, N_OUT) array.
            pinion_speed_rad_s: rigid-body pinion speed omega(t) at each step (rad/s), an
                array of the steps' length (a float: the same at every step).
            ratio: Z2 / Z1.
            base_radius_m: pinion base radius (m), for the TE in um.
        """
        speed = np.broadcast_to(np.asarray(pinion_speed_rad_s, dtype=float), time_s.shape)
        te = out[:, nm.OUT_TE_RAD].copy()
        loaded = out[:, nm.OUT_LOADED_CELLS].astype(np.int64)
        active = out[:, nm.OUT_ACTIVE_CELLS].astype(np.int64)
        return cls(
            time_s=time_s, pinion_angle_rad=pinion_angle_rad, te_rad=te,
            te_um=te * base_radius_m * 1e6,
            mesh_deflection_m=out[:, nm.OUT_DEFLECTION_M].copy(),
            mesh_force_n=out[:, nm.OUT_FORCE_N].copy(),
            tooth_pairs=out[:, nm.OUT_TOOTH_PAIRS].astype(np.int64),
            loaded_cells=loaded, active_cells=active, contact_loss=loaded == 0,
            partial_loss=(loaded > 0) & (loaded < active),
            iterations=out[:, nm.OUT_ITERATIONS].astype(np.int64),
            pinion_encoder_angle_rad=pinion_angle_rad + out[:, nm.OUT_PINION_ANGLE],
            gear_encoder_angle_rad=pinion_angle_rad / ratio - out[:, nm.OUT_GEAR_ANGLE],
            pinion_encoder_speed_rad_s=speed + out[:, nm.OUT_PINION_SPEED],
            gear_encoder_speed_rad_s=speed / ratio - out[:, nm.OUT_GEAR_SPEED],
            # theta1 + e1 - ratio (theta1 / ratio - e2): the rigid parts cancel exactly
            encoder_te_rad=out[:, nm.OUT_PINION_ANGLE] + ratio * out[:, nm.OUT_GEAR_ANGLE],
        )

    @classmethod
    def concatenate(cls, parts: list[StepResults]) -> StepResults:
        """Join successive chunks."""
        return cls(**{f.name: np.concatenate([getattr(p, f.name) for p in parts])
                      for f in fields(cls)})

    @property
    def contact_loss_events(self) -> int:
        """Number of separate intervals of total contact loss."""
        loss = self.contact_loss.astype(np.int8)
        return int(np.count_nonzero(np.diff(np.concatenate([[0], loss])) == 1))

    @property
    def mean_contact_ratio(self) -> float:
        """Mean number of loaded tooth pairs (the contact ratio in use)."""
        return float(np.mean(self.tooth_pairs)) if self.tooth_pairs.size else 0.0
