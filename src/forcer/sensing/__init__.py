"""Force sensing: the JR3 device model, the interface-force pipeline and its calibration.
No simulator here: everything runs on plain numbers."""

from forcer.sensing.calibration import Calibration
from forcer.sensing.jr3 import (
    JR3Defects,
    JR3Reading,
    JR3Sensor,
    JR3Spec,
    decode_packet,
    encode_packet,
)
from forcer.sensing.pipeline import ForcePipeline

__all__ = [
    "Calibration",
    "ForcePipeline",
    "JR3Defects",
    "JR3Reading",
    "JR3Sensor",
    "JR3Spec",
    "decode_packet",
    "encode_packet",
]
