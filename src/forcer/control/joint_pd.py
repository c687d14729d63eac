"""PD control of the joints outside the impedance law (thesis section 3.3, eq. 3.73-3.79),
friction compensation, and the force deadband hook.

tau = Kp (q0 - q) - Kv q_d, with Kp = Jmin wn^2 and Kv = 2 zeta wn Jmin (eq. 3.79). Low wn makes
the wrist an "electronic remote centre of compliance".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forcer.model.friction import FrictionModel

__all__ = ["JMIN_KG_M2", "JointPD", "friction_compensation"]

# Minimum effective inertia per joint (kg m^2). Joints 4-6: Table 3.1. Joints 1-3: not in the
# thesis; Forcer's defaults are the smallest joint-1/2/3 inertias of the thesis model over 3000
# random poses in its joint ranges (2.37, 4.77, 1.23 kg m^2), rounded down. They are used only
# when those joints run under PD: joint 1 always, joints 2-3 while moving to a pose.
JMIN_KG_M2 = np.array([2.3, 4.7, 1.2, 0.18, 0.15, 0.18])


@dataclass(frozen=True)
class JointPD:
    """Per-joint PD gains (arrays of 6)."""

    kp: np.ndarray
    kv: np.ndarray

    @classmethod
    def from_design(cls, wn_rad_s, zeta, jmin_kg_m2=JMIN_KG_M2) -> JointPD:
        """Kp = Jmin wn^2, Kv = 2 zeta wn Jmin (eq. 3.79); wn, zeta scalars or per joint."""
        wn = np.broadcast_to(np.asarray(wn_rad_s, float), (6,))
        z = np.broadcast_to(np.asarray(zeta, float), (6,))
        jmin = np.asarray(jmin_kg_m2, float)
        return cls(kp=jmin * wn**2, kv=2.0 * z * wn * jmin)

    def torque(self, q_ref, q, qd) -> np.ndarray:
        """Eq. 3.73-3.78: Kp (q_ref - q) - Kv q_d (N m)."""
        return self.kp * (np.asarray(q_ref) - np.asarray(q)) - self.kv * np.asarray(qd)


def friction_compensation(
    friction: FrictionModel,
    qd,
    velocity_deadband_rad_s: float = 0.002,
    stiction: bool = False,
    torque_demand=None,
    demand_band_Nm=0.0,
) -> np.ndarray:
    """Torque that cancels the controller model's friction (N m, to add to the command).

    Moving (|q_d| above the deadband): Coulomb + viscous, V(q_d) of eq. 3.19. At rest, with
    ``stiction``, the breakaway level in the direction of ``torque_demand`` (the thesis's
    recommendation, section 6.2) where |torque_demand| exceeds ``demand_band_Nm`` (per joint);
    otherwise nothing, so encoder noise does not chatter the Coulomb term.

    The band is the model's measured gravity error (``Puma560.gravity_error_Nm``): the demand
    is the torque beyond the model's gravity, so at the arm's true equilibrium it equals that
    error, not zero. A push at rest within the band would point towards the set point however
    the joint sits, and ratchet it off its equilibrium (measured on the stationary test with the
    thesis gravity: 1.2 mm towards the set point, more the longer joints count as at rest).
    """
    qd = np.asarray(qd, dtype=float)
    moving = np.abs(qd) > velocity_deadband_rad_s
    comp = np.where(moving, friction.torque(qd), 0.0)
    if stiction and torque_demand is not None:
        demand = np.asarray(torque_demand, dtype=float)
        band = np.asarray(demand_band_Nm, dtype=float)
        static = np.where(
            demand > band,
            friction.static_positive_Nm,
            np.where(demand < -band, friction.static_negative_Nm, 0.0),
        )
        comp = np.where(moving, comp, static)
    return comp
