"""The few rig facts the diagnostics need, taken from a ``RigConfig`` once and checked."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from gear_diagnostics.errors import DiagnosticsError

if TYPE_CHECKING:
    from gear_msgs_py.rig_config import RigConfig


@dataclass(frozen=True)
class GearFacts:
    """Tooth counts, pinion encoder resolution and base radius of the analysed pair.

    Attributes:
        pinion_teeth: Z1.
        gear_teeth: Z2.
        pinion_pulses_per_rev: N1, TE samples per pinion revolution (one per pinion edge).
        gear_pulses_per_rev: N2, used only to size the gear TSA when N1 Z2 / Z1 is fractional.
        pinion_base_radius_m: rb1 (TE in m on the base circle = rb1 x TE in rad).
    """

    pinion_teeth: int
    gear_teeth: int
    pinion_pulses_per_rev: int
    gear_pulses_per_rev: int
    pinion_base_radius_m: float

    @classmethod
    def from_config(cls, config: RigConfig) -> GearFacts:
        """Extract the facts from a rig configuration.

        Raises:
            DiagnosticsError: the configuration lacks the pinion or gear encoder.
        """
        try:
            pinion = config.encoder('pinion')
            gear = config.encoder('gear')
        except ValueError as exc:
            raise DiagnosticsError(f'rig config has no usable encoders: {exc}') from exc
        pair = config.gear_pair
        return cls(
            pinion_teeth=int(pair.pinion_teeth),
            gear_teeth=int(pair.gear_teeth),
            pinion_pulses_per_rev=int(pinion.pulses_per_rev),
            gear_pulses_per_rev=int(gear.pulses_per_rev),
            pinion_base_radius_m=float(pair.base_radius_m[0]),
        )

    @property
    def hunting_revs(self) -> int:
        """Pinion revolutions in one hunting period: lcm(Z1, Z2) / Z1 (3 for 16/24)."""
        return math.lcm(self.pinion_teeth, self.gear_teeth) // self.pinion_teeth

    @property
    def hunting_samples(self) -> int:
        """TE samples (pinion edges) in one hunting period."""
        return self.hunting_revs * self.pinion_pulses_per_rev

    @property
    def gear_per_pinion(self) -> float:
        """Gear revolutions per pinion revolution, Z1 / Z2."""
        return self.pinion_teeth / self.gear_teeth

    @property
    def gear_orders(self) -> float:
        """Pinion orders of one gear order (Z1 / Z2): the spacing of gear sidebands."""
        return self.pinion_teeth / self.gear_teeth
