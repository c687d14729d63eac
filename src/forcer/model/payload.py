"""The tool and payload carried on the joint-6 flange (thesis Table 4.2).

The payload is a description of its own, attached to an arm by ``Puma560.from_preset(...,
payload=...)``. All lengths are along the tool axis (joint-6 z) and measured from the flange
unless the name says otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from forcer.config import load_toml
from forcer.errors import ConfigError

__all__ = ["Payload", "available_payloads", "load_payload"]


@dataclass(frozen=True)
class Payload:
    """Force transducer plus tool (Table 4.2).

    Attributes:
        transducer_mass_kg: the whole JR3 transducer (0.3040 kg).
        sensed_transducer_mass_kg: the part of it beyond the strain gauges, Mss (0.0771 kg).
        tool_mass_kg: the nozzle tool, MTool.
        tool_length_m: LTool, flange to tool tip.
        sensor_to_tip_m: LTS, sensor centre to tip (eq. 3.43).
        cg_from_flange_m: centre of gravity of the whole payload, from the flange.
        sensed_cg_from_tip_m: Lcgs, centre of gravity of the sensed mass MTS, from the tip.
        inertia_about_cg_kg_m2: 3x3 rotational inertia of the whole payload about its
            centre of gravity, tool axes (an estimate; the thesis gives none).
        shaft_segment_length_m, shaft_segments: how the mock-up nozzle shaft is built.
    """

    name: str
    transducer_mass_kg: float
    sensed_transducer_mass_kg: float
    tool_mass_kg: float
    tool_length_m: float
    sensor_to_tip_m: float
    cg_from_flange_m: float
    sensed_cg_from_tip_m: float
    inertia_about_cg_kg_m2: np.ndarray
    shaft_segment_length_m: float
    shaft_segments: int

    @property
    def mass_kg(self) -> float:
        """Whole payload mass (transducer + tool; 0.6034 kg for the thesis's)."""
        return self.transducer_mass_kg + self.tool_mass_kg

    @property
    def sensed_mass_kg(self) -> float:
        """MTS = MTool + Mss: the mass whose weight the sensor feels (0.37651 kg)."""
        return self.tool_mass_kg + self.sensed_transducer_mass_kg

    @property
    def sensor_from_flange_m(self) -> float:
        """Distance from the flange to the sensor centre, LTool - LTS."""
        return self.tool_length_m - self.sensor_to_tip_m


def available_payloads() -> list[str]:
    """Names of the payload descriptions shipped with Forcer."""
    folder = resources.files("forcer.data") / "payload"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def load_payload(name_or_path: str | Path) -> Payload:
    """A payload by preset name (``"thesis"``) or from a TOML file of the same format."""
    if isinstance(name_or_path, str) and name_or_path in available_payloads():
        path = Path(str(resources.files("forcer.data") / "payload" / f"{name_or_path}.toml"))
    else:
        path = Path(name_or_path)
        if path.suffix != ".toml":
            raise ConfigError(
                f"unknown payload {str(name_or_path)!r}; available: "
                f"{', '.join(available_payloads())}, or a path to a .toml file"
            )
    t = load_toml(path)
    name = t.string("name")
    t.string("description", default="")
    transducer = t.number("transducer_mass_kg", low=0.0, high=20.0)
    sensed_transducer = t.number("sensed_transducer_mass_kg", low=0.0, high=20.0)
    if sensed_transducer > transducer:
        raise t.error(
            "sensed_transducer_mass_kg",
            f"{sensed_transducer:g} kg exceeds the transducer mass {transducer:g} kg",
        )
    tool_mass = t.number("tool_mass_kg", low=0.0, high=20.0)
    tool_length = t.number("tool_length_m", low=0.0, high=2.0)
    sensor_to_tip = t.number("sensor_to_tip_m", low=0.0, high=2.0)
    if sensor_to_tip > tool_length:
        raise t.error(
            "sensor_to_tip_m",
            f"{sensor_to_tip:g} m is longer than tool_length_m "
            f"{tool_length:g} m; the sensor sits between flange and tip",
        )
    cg = t.number("cg_from_flange_m", low=0.0, high=tool_length)
    sensed_cg = t.number("sensed_cg_from_tip_m", low=0.0, high=tool_length)
    inertia = t.vector("inertia_about_cg_kg_m2", 3, low=0.0, high=10.0)
    segment = t.number("shaft_segment_length_m", low=0.0, high=2.0)
    segments = t.integer("shaft_segments", low=0, high=100)
    t.finish()
    frozen = np.diag(inertia)
    frozen.setflags(write=False)
    return Payload(
        name,
        transducer,
        sensed_transducer,
        tool_mass,
        tool_length,
        sensor_to_tip,
        cg,
        sensed_cg,
        frozen,
        segment,
        segments,
    )
