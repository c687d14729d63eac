"""The PUMA 560 model: no time, no simulator."""

from forcer.model.friction import FrictionModel, MotorModel
from forcer.model.parameters import Puma560Parameters, available_presets, load_parameters
from forcer.model.payload import Payload, available_payloads, load_payload
from forcer.model.planar import PlanarArm
from forcer.model.puma560 import Puma560

__all__ = [
    "FrictionModel",
    "MotorModel",
    "Payload",
    "PlanarArm",
    "Puma560",
    "Puma560Parameters",
    "available_payloads",
    "available_presets",
    "load_parameters",
    "load_payload",
]
