"""Where the task believes the refuelling port is: the port pose estimate (the stand-in for
the thesis's vision step) and the directions the phases move along, all in world (x, y, z)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

__all__ = ["PortEstimate"]


def _turned(azimuth_deg: float, x: float, y: float, z: float) -> np.ndarray:
    """(x, y, z) turned about world z by the azimuth."""
    a = math.radians(azimuth_deg)
    return np.array([math.cos(a) * x - math.sin(a) * y, math.sin(a) * x + math.cos(a) * y, z])


@dataclass(frozen=True)
class PortEstimate:
    """Where the task believes the port is (the stand-in for the thesis's vision step), world
    (x, y, z) in m.

    Attributes:
        mouth_W_m: centre of the port mouth.
        lip_W_m: where the slipway ramp meets the mouth (the lower lip).
        axis_elevation_deg: the port axis's angle below the horizontal platform surface.
        azimuth_deg: the mock-up's turn about the vertical (0: the axis points into the port
            towards -x and down, the slipway rises towards +x).
        ramp_deg: the slipway ramp's slope (it rises from the lip, away from the port).
        poppet_depth_m: depth of the closed poppet's face from the mouth, along the axis.
        poppet_stroke_m: the poppet's travel to the latch.
    """

    mouth_W_m: tuple
    lip_W_m: tuple
    axis_elevation_deg: float = 30.0
    azimuth_deg: float = 0.0
    ramp_deg: float = 15.0
    poppet_depth_m: float = 0.0793
    poppet_stroke_m: float = 0.009

    @property
    def u(self) -> np.ndarray:
        """Unit port axis, pointing into the port."""
        a = math.radians(self.axis_elevation_deg)
        return _turned(self.azimuth_deg, -math.cos(a), 0.0, -math.sin(a))

    @property
    def down(self) -> np.ndarray:
        """Unit vector across the bore, towards the lower lip (u turned by 90 deg in its
        vertical plane)."""
        a = math.radians(self.axis_elevation_deg)
        return _turned(self.azimuth_deg, math.sin(a), 0.0, -math.cos(a))

    @property
    def side(self) -> np.ndarray:
        """Unit horizontal vector across the slipway (and the bore): down x u."""
        return _turned(self.azimuth_deg, 0.0, 1.0, 0.0)

    @property
    def up_ramp(self) -> np.ndarray:
        """Unit vector up the slipway ramp, away from the port."""
        r = math.radians(self.ramp_deg)
        return _turned(self.azimuth_deg, math.cos(r), 0.0, math.sin(r))

    @property
    def ramp_normal(self) -> np.ndarray:
        """The ramp's normal, out of the surface (up)."""
        r = math.radians(self.ramp_deg)
        return _turned(self.azimuth_deg, -math.sin(r), 0.0, math.cos(r))

    @property
    def mouth(self) -> np.ndarray:
        """The mouth's centre as an array (m, world)."""
        return np.asarray(self.mouth_W_m, dtype=float)

    @property
    def lip(self) -> np.ndarray:
        """The lower lip as an array (m, world)."""
        return np.asarray(self.lip_W_m, dtype=float)

    def shifted(self, move_W_m) -> PortEstimate:
        """The estimate moved by ``move_W_m`` (m, world): mouth and lip together."""
        return replace(
            self, mouth_W_m=tuple(self.mouth + move_W_m), lip_W_m=tuple(self.lip + move_W_m)
        )
