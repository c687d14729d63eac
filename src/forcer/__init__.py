"""Forcer: a compliant-motion control environment for the PUMA 560 (after a 1988 thesis)."""

from forcer.errors import (
    CalibrationError,
    ConfigError,
    ForcerError,
    ModelInputError,
    ReachError,
    SafetyStop,
    SensorFault,
    SensorTimeout,
    SingularityError,
)
from forcer.model import Payload, Puma560

__version__ = "0.1.0"

__all__ = [
    "CalibrationError",
    "ConfigError",
    "ForcerError",
    "ModelInputError",
    "Payload",
    "Puma560",
    "ReachError",
    "SafetyStop",
    "SensorFault",
    "SensorTimeout",
    "SingularityError",
    "__version__",
]
