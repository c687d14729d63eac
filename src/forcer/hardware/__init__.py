"""The hardware level: the arm interface a coordinator may use, and the MuJoCo plant behind it."""

from forcer.hardware.interface import ArmInterface

__all__ = ["ArmInterface"]
