"""Joint friction and the motor side: the V(q_dot) of eq. 3.19 and torque <-> current.

Sign convention: every torque here is one the *actuators must supply* (the left-hand side of
eq. 3.19), like ``Puma560.gravity``. Friction opposes motion, so overcoming it takes a torque
of the same sign as the joint velocity.

Sources: viscous and Coulomb friction and the gear ratios are Corke & Armstrong-Helouvry's
(motor-referenced, converted to the joint side as B G^2 and |G| Tc); static friction and the
Stribeck velocity are assumptions written in the parameter files; torque constants and current
limits are nominal values stated there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forcer.model.parameters import Puma560Parameters

__all__ = ["FrictionModel", "MotorModel"]


def _frozen(values) -> np.ndarray:
    array = np.array(values, dtype=float)
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class FrictionModel:
    """Per-joint friction parameters, joint side (arrays of 6).

    Attributes:
        viscous_Nm_s_per_rad: viscous coefficient B G^2.
        coulomb_positive_Nm, coulomb_negative_Nm: kinetic (Coulomb) level when moving in the
            positive / negative direction; the negative one is <= 0.
        static_positive_Nm, static_negative_Nm: breakaway (static) level, |static| >= |Coulomb|.
        stribeck_velocity_rad_s: speed over which friction falls from static to Coulomb.
    """

    viscous_Nm_s_per_rad: np.ndarray
    coulomb_positive_Nm: np.ndarray
    coulomb_negative_Nm: np.ndarray
    static_positive_Nm: np.ndarray
    static_negative_Nm: np.ndarray
    stribeck_velocity_rad_s: np.ndarray

    @property
    def breakaway_Nm(self) -> np.ndarray:
        """Per joint, the larger of the two breakaway levels' magnitudes (N m)."""
        return np.maximum(np.abs(self.static_positive_Nm), np.abs(self.static_negative_Nm))

    @classmethod
    def from_parameters(cls, params: Puma560Parameters) -> FrictionModel:
        """Joint-side friction of a parameter set."""
        coulomb = np.array([d.coulomb_joint_Nm for d in params.drives])
        static = np.array([d.static_joint_Nm for d in params.drives])
        return cls(
            viscous_Nm_s_per_rad=_frozen([d.viscous_joint_Nm_s_per_rad for d in params.drives]),
            coulomb_positive_Nm=_frozen(coulomb[:, 0]),
            coulomb_negative_Nm=_frozen(coulomb[:, 1]),
            static_positive_Nm=_frozen(static[:, 0]),
            static_negative_Nm=_frozen(static[:, 1]),
            stribeck_velocity_rad_s=_frozen([d.stribeck_velocity_rad_s for d in params.drives]),
        )

    def torque(self, qd: np.ndarray) -> np.ndarray:
        """Coulomb + viscous friction while moving, V(q_dot) of eq. 3.19 (N m).

        ``B qd + Tc+`` for qd > 0, ``B qd + Tc-`` for qd < 0, and 0 at exactly qd = 0 (at rest
        friction is whatever holds the joint, up to the static level; see ``stribeck_torque``).
        """
        coulomb = np.where(
            qd > 0.0, self.coulomb_positive_Nm, np.where(qd < 0.0, self.coulomb_negative_Nm, 0.0)
        )
        return self.viscous_Nm_s_per_rad * qd + coulomb

    def stribeck_torque(self, qd: np.ndarray) -> np.ndarray:
        """Steady-state friction with the Stribeck effect (N m), for plants and compensators.

        ``B qd + Tc + (Ts - Tc) exp(-(qd / vs)^2)`` with the levels of the direction of motion:
        it starts at the static level just off zero speed and falls to Coulomb + viscous.
        """
        positive = qd > 0.0
        kinetic = np.where(positive, self.coulomb_positive_Nm, self.coulomb_negative_Nm)
        static = np.where(positive, self.static_positive_Nm, self.static_negative_Nm)
        decay = np.exp(-((qd / self.stribeck_velocity_rad_s) ** 2))
        level = np.where(qd == 0.0, 0.0, kinetic + (static - kinetic) * decay)
        return self.viscous_Nm_s_per_rad * qd + level


@dataclass(frozen=True)
class MotorModel:
    """Motor current <-> joint torque, per joint (arrays of 6).

    joint torque = G * Km * current. A negative gear ratio (joints 1 and 3 of the PUMA) means a
    positive current turns the joint the negative way.
    """

    gear_ratio: np.ndarray
    torque_constant_Nm_per_A: np.ndarray
    current_limit_A: np.ndarray

    @classmethod
    def from_parameters(cls, params: Puma560Parameters) -> MotorModel:
        """The motors of a parameter set."""
        return cls(
            gear_ratio=_frozen([d.gear_ratio for d in params.drives]),
            torque_constant_Nm_per_A=_frozen([d.torque_constant_Nm_per_A for d in params.drives]),
            current_limit_A=_frozen([d.current_limit_A for d in params.drives]),
        )

    @property
    def torque_limit_Nm(self) -> np.ndarray:
        """Joint torque reached at the current limit, |G| Km I_max."""
        return np.abs(self.gear_ratio) * self.torque_constant_Nm_per_A * self.current_limit_A

    def torque_to_current(self, joint_torque_Nm: np.ndarray) -> np.ndarray:
        """Motor currents (A) that produce the given joint torques (not saturated)."""
        return np.asarray(joint_torque_Nm) / (self.gear_ratio * self.torque_constant_Nm_per_A)

    def current_to_torque(self, current_A: np.ndarray) -> np.ndarray:
        """Joint torques (N m) produced by the given motor currents."""
        return np.asarray(current_A) * self.gear_ratio * self.torque_constant_Nm_per_A
