"""The thesis's closed forms for links 2 and 3 (section 3.1.6), joints 1, 4, 5, 6 at zero.

With those joints at zero the arm moves in the world xz plane and the impedance law needs only
the 2x2 pieces of its model. Two families are given:

* exact closed forms, derived here from the arm's own parameter set (links, wrist and payload
  lumped rigidly onto link 3 at q4 = q5 = q6 = 0): they equal the 6-DOF model restricted to
  joints 2 and 3, which the tests check against Pinocchio;
* the thesis's printed forms (``inertia_thesis``, ``gravity_thesis``, eq. 3.32-3.35) with its
  constants and approximations, kept as the thesis's variant.

Angles are ``q23 = (q2, q3)`` in rad; positions (px, pz) of the tool tip in world, m.
"""

from __future__ import annotations

import math

import numpy as np

from forcer.errors import ConfigError, ModelInputError, ReachError, SingularityError
from forcer.spatial import combine_mass_properties, transform_mass_properties, translation_z

__all__ = ["PlanarArm", "TARN_LINK3"]

# Tarn & Bejczy's lumped link 3 + wrist, as quoted in thesis section 3.1.6.3 (eq. 3.32-3.34).
TARN_LINK3 = {
    "mass_kg": 6.97,  # m3 + m_wrist
    "x_m": 0.0136,  # unloaded centre of mass, across the forearm
    "z_m": 0.1522,  # unloaded centre of mass, along the forearm
    "k3y_m": 0.28035,  # radius of gyration about y3, kept constant with payload
}

_FGL_ALPHA = np.deg2rad([-90.0, 0.0, 90.0, -90.0, 90.0, 0.0])


def _q23(values) -> tuple[float, float]:
    try:
        if len(values) != 2:
            raise TypeError
        q2, q3 = float(values[0]), float(values[1])
    except (TypeError, ValueError):
        raise ModelInputError(
            f"q23 must be two finite joint angles (q2, q3) in rad, got {values!r}"
        ) from None
    if not (math.isfinite(q2) and math.isfinite(q3)):
        raise ModelInputError(
            f"q23 must be two finite joint angles (q2, q3) in rad, got {values!r}"
        )
    return q2, q3


class PlanarArm:
    """Links 2-3 of a :class:`~forcer.model.puma560.Puma560` in closed form (thesis 3.1.6).

    Args:
        arm: the arm whose parameter set and payload the forms are derived from.
        singularity_margin_deg: ``inverse_jacobian`` raises within this angle (in q3) of the
            2-DOF singularity (q3 = 91.39 deg and -88.61 deg for the thesis arm).
    """

    def __init__(self, arm, singularity_margin_deg: float = 2.0) -> None:
        p = arm.parameters
        if not np.allclose(p.alpha_rad, _FGL_ALPHA, atol=1e-9):
            raise ConfigError(
                f"{p.source}: kinematics.alpha_deg: the planar closed forms are "
                "derived for the Fu-Gonzalez-Lee twists (-90, 0, 90, -90, 90, 0)"
            )
        zero = {"a_m": [0, 3, 4, 5], "d_m": [0, 2, 4]}
        for key, joints in zero.items():
            values = getattr(p, key)
            for j in joints:
                if abs(values[j]) > 1e-12:
                    raise ConfigError(
                        f"{p.source}: kinematics.{key}[{j}] = {values[j]:g}: the "
                        "planar closed forms assume it is 0, as in the FGL table"
                    )
        if not 0.0 <= singularity_margin_deg < 90.0:
            raise ModelInputError(
                f"singularity_margin_deg must be in [0, 90), got {singularity_margin_deg}"
            )
        self.singularity_margin_rad = math.radians(singularity_margin_deg)
        self.a2 = float(p.a_m[1])
        self.a3 = float(p.a_m[2])
        self.d2 = float(p.d_m[1])
        self.d64 = float(p.d_m[3] + p.d_m[5] + arm.tool_length_m)  # eq. 3.24
        self.g = p.gravity_m_s2
        # Effective forearm (joint 3 -> tip) as one vector a3 x3 + d64 z3.
        self._forearm_m = math.hypot(self.a3, self.d64)
        self._psi = math.atan2(self.a3, self.d64)

        # Link 2 in its frame: joint axes z1 || z2, so the planar inertia is its Izz.
        link2 = p.links[1]
        self.m2 = link2.mass_kg
        self.x2c, self.y2c = float(link2.com_m[0]), float(link2.com_m[1])
        self.I2_axis = float(link2.inertia_kg_m2[2, 2])
        # Link 3 with the wrist links (and payload) at q4 = q5 = q6 = 0, in frame 3. The joint-3
        # axis z2 is +y3 for alpha3 = +90 deg.
        poses = arm.link_poses(np.zeros(6))
        X_3W = np.linalg.inv(poses[2])
        bodies = []
        for i in range(2, 6):
            link = p.links[i]
            bodies.append(
                transform_mass_properties(
                    X_3W @ poses[i], link.mass_kg, link.com_m, link.inertia_kg_m2
                )
            )
        payload = arm.payload
        self.payload_mass_kg = 0.0 if payload is None else payload.mass_kg
        self.payload_cg_along_forearm_m = 0.0
        if payload is not None:
            X_3cg = X_3W @ poses[5] @ translation_z(payload.cg_from_flange_m)
            bodies.append(
                transform_mass_properties(
                    X_3cg, payload.mass_kg, np.zeros(3), payload.inertia_about_cg_kg_m2
                )
            )
            self.payload_cg_along_forearm_m = float(X_3cg[2, 3])
        self.m3, com3, inertia3 = combine_mass_properties(bodies)
        self.x3c, self.z3c = float(com3[0]), float(com3[2])
        self.I3_axis = float(inertia3[1, 1])
        self.armature2 = p.drives[1].armature_kg_m2
        self.armature3 = p.drives[2].armature_kg_m2

    @property
    def psi(self) -> float:
        """atan2(a3, d64): the angle of the forearm vector (joint 3 to the tip) from z3
        (rad); the links 2-3 singularity is at q3 = pi/2 - psi (mod pi)."""
        return self._psi

    # -- kinematics ------------------------------------------------------------------------
    def position(self, q23) -> np.ndarray:
        """Tool-tip (px, pz) in world, eq. 3.23 (with the OCR's '- a2 cos q2' in pz read as
        '- a2 sin q2', which eq. 3.30 and the thesis poses require); py = d2 always."""
        q2, q3 = _q23(q23)
        s2, c2 = math.sin(q2), math.cos(q2)
        s23, c23 = math.sin(q2 + q3), math.cos(q2 + q3)
        return np.array(
            [
                self.d64 * s23 + self.a3 * c23 + self.a2 * c2,
                self.d64 * c23 - self.a3 * s23 - self.a2 * s2,
            ]
        )

    def inverse_position(self, px: float, pz: float, elbow: str = "up") -> np.ndarray:
        """Joint angles (q2, q3) that put the tool tip at (px, pz).

        ``elbow="up"``: det J > 0, q3 between the singularities (-88.6, 91.4 deg for the
        thesis arm), the branch of the chapter-5 linear and circular tests; ``"down"``:
        det J < 0, e.g. the stationary test pose (0, -135, 135, 0, 0, 0) deg. Angles are
        returned in (-pi, pi]. Raises ReachError outside the annulus the arm can reach.
        """
        if elbow not in ("up", "down"):
            raise ModelInputError(f"elbow must be 'up' or 'down', got {elbow!r}")
        if not (math.isfinite(px) and math.isfinite(pz)):
            raise ModelInputError(f"px, pz must be finite, got ({px}, {pz})")
        r2 = px * px + pz * pz
        R = self._forearm_m
        s = (r2 - self.a2**2 - R**2) / (2.0 * self.a2 * R)  # = sin(q3 + psi)
        if abs(s) > 1.0 + 1e-12:  # allow rounding at the boundary of the annulus
            raise ReachError(
                f"tool position (px, pz) = ({px:.4f}, {pz:.4f}) m is {math.sqrt(r2):.4f} m from "
                f"the shoulder; links 2-3 reach from {abs(R - self.a2):.4f} to "
                f"{R + self.a2:.4f} m"
            )
        s = min(1.0, max(-1.0, s))
        angle = math.asin(s) if elbow == "up" else math.pi - math.asin(s)
        q3 = angle - self._psi
        A = self.a2 + self.a3 * math.cos(q3) + self.d64 * math.sin(q3)
        B = -self.a3 * math.sin(q3) + self.d64 * math.cos(q3)
        q2 = math.atan2(B, A) - math.atan2(pz, px)
        return np.array([_wrap(q2), _wrap(q3)])

    def jacobian(self, q23) -> np.ndarray:
        """2x2 Jacobian d(px, pz)/d(q2, q3), eq. 3.30."""
        q2, q3 = _q23(q23)
        s2, c2 = math.sin(q2), math.cos(q2)
        s23, c23 = math.sin(q2 + q3), math.cos(q2 + q3)
        j12 = self.d64 * c23 - self.a3 * s23
        j22 = -self.d64 * s23 - self.a3 * c23
        return np.array([[j12 - self.a2 * s2, j12], [j22 - self.a2 * c2, j22]])

    def jacobian_determinant(self, q23) -> float:
        """det J = a2 (d64 cos q3 - a3 sin q3). (The thesis prints the negative, eq. 3.31.)"""
        _, q3 = _q23(q23)
        return self.a2 * (self.d64 * math.cos(q3) - self.a3 * math.sin(q3))

    def singularity_distance_rad(self, q23) -> float:
        """How far q3 is from the nearest 2-DOF singularity (tan q3 = d64 / a3), rad."""
        _, q3 = _q23(q23)
        d = (q3 + self._psi - math.pi / 2.0) % math.pi
        return min(d, math.pi - d)

    def inverse_jacobian(self, q23) -> np.ndarray:
        """J^-1 (eq. 3.31), from the adjugate of J over det J = a2 (d64 cos q3 - a3 sin q3).

        Raises SingularityError within ``singularity_margin_deg`` of the singularity instead
        of returning huge numbers (the ready pose, q3 = 90 deg, is 1.39 deg from it).
        """
        distance = self.singularity_distance_rad(q23)
        if distance < self.singularity_margin_rad:
            q3 = float(np.asarray(q23, dtype=float)[1])
            raise SingularityError(
                f"q3 = {math.degrees(q3):.2f} deg is {math.degrees(distance):.2f} deg from the "
                f"links 2-3 singularity (q3 = {math.degrees(math.pi / 2 - self._psi):.2f} or "
                f"{math.degrees(-math.pi / 2 - self._psi):.2f} deg); the margin is "
                f"{math.degrees(self.singularity_margin_rad):.2f} deg (singularity_margin_deg)"
            )
        J = self.jacobian(q23)
        det = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
        return np.array([[J[1, 1], -J[0, 1]], [-J[1, 0], J[0, 0]]]) / det

    # -- exact dynamics --------------------------------------------------------------------
    def inertia(self, q23) -> np.ndarray:
        """2x2 inertia I(q) of joints 2-3 (rotors included), exact for this parameter set.

        With r3 = (a3 + x3) x3 + z3 z3 the composite link-3 centre of mass seen from the
        joint-3 axis and u = x2 . r3 = (a3 + x3) cos q3 + z3 sin q3:
        I11 = I2 + m2 |c2|^2 + Jr2 + I3 + m3 (a2^2 + |r3|^2 + 2 a2 u),
        I12 = I3 + m3 (|r3|^2 + a2 u), I22 = I3 + m3 |r3|^2 + Jr3.
        """
        _, q3 = _q23(q23)
        ux, uz = self.a3 + self.x3c, self.z3c
        r3_sq = ux * ux + uz * uz
        u = ux * math.cos(q3) + uz * math.sin(q3)
        c2_sq = (self.a2 + self.x2c) ** 2 + self.y2c**2
        i22 = self.I3_axis + self.m3 * r3_sq
        i12 = i22 + self.m3 * self.a2 * u
        i11 = (
            self.I2_axis
            + self.m2 * c2_sq
            + self.armature2
            + i22
            + self.m3 * (self.a2**2 + 2.0 * self.a2 * u)
        )
        return np.array([[i11, i12], [i12, i22 + self.armature3]])

    def gravity(self, q23) -> np.ndarray:
        """S(q) of joints 2-3 (torques that hold the arm still), exact for this parameter set:
        S2 = -g m3 [(a3 + x3) cos q23 + z3 sin q23],
        S1 = S2 - g m3 a2 cos q2 + g m2 [y2 sin q2 - (a2 + x2) cos q2] (FGL link-frame COMs)."""
        q2, q3 = _q23(q23)
        s2, c2 = math.sin(q2), math.cos(q2)
        s23, c23 = math.sin(q2 + q3), math.cos(q2 + q3)
        s_3 = -self.g * self.m3 * ((self.a3 + self.x3c) * c23 + self.z3c * s23)
        s_2 = (
            s_3
            - self.g * self.m3 * self.a2 * c2
            + self.g * self.m2 * (self.y2c * s2 - (self.a2 + self.x2c) * c2)
        )
        return np.array([s_2, s_3])

    def coriolis(self, q23, qd23) -> np.ndarray:
        """C(q, q_d) of joints 2-3, exact: I depends on q3 only, so with D = dI/dq3
        C = D q3_d q_d - 1/2 [0, q_d^T D q_d]."""
        _, q3 = _q23(q23)
        qd = np.asarray(qd23, dtype=float)
        du = -(self.a3 + self.x3c) * math.sin(q3) + self.z3c * math.cos(q3)
        D = self.m3 * self.a2 * du * np.array([[2.0, 1.0], [1.0, 0.0]])
        return D @ qd * qd[1] - 0.5 * np.array([0.0, qd @ D @ qd])

    def jacobian_dot(self, q23, qd23) -> np.ndarray:
        """dJ/dt of eq. 3.30 along q_d (for the full law's J_dot q_d term)."""
        q2, q3 = _q23(q23)
        qd2, qd3 = np.asarray(qd23, dtype=float)
        w23 = qd2 + qd3
        s2, c2 = math.sin(q2), math.cos(q2)
        s23, c23 = math.sin(q2 + q3), math.cos(q2 + q3)
        dj12 = (-self.d64 * s23 - self.a3 * c23) * w23
        dj22 = (-self.d64 * c23 + self.a3 * s23) * w23
        return np.array([[dj12 - self.a2 * c2 * qd2, dj12], [dj22 + self.a2 * s2 * qd2, dj22]])

    def cartesian_inertia(self, q23) -> np.ndarray:
        """Lambda = (J I^-1 J^T)^-1: the arm's inertia felt at the tool tip in x, z (kg)."""
        J = self.jacobian(q23)
        return np.linalg.inv(J @ np.linalg.solve(self.inertia(q23), J.T))

    # -- the thesis's printed forms --------------------------------------------------------
    def loaded_link3_thesis(self) -> tuple[float, float, float]:
        """(m3h, x3h, z3h) of eq. 3.33-3.34: Tarn's lumped link 3 + wrist with the payload as a
        point mass on the joint-6 axis, ``payload_cg_along_forearm_m`` along z3."""
        m = TARN_LINK3["mass_kg"]
        m3h = m + self.payload_mass_kg
        x3h = m * TARN_LINK3["x_m"] / m3h
        z3h = (m * TARN_LINK3["z_m"] + self.payload_mass_kg * self.payload_cg_along_forearm_m) / m3h
        return m3h, x3h, z3h

    def inertia_thesis(self, q23) -> np.ndarray:
        """Eq. 3.32 with its printed constants:

        I11 = m3h [0.8636 (z3h sin q3 + (x3h - 0.0191) cos q3) + k3y^2 - 0.0382 x3h + 0.18682]
              + 3.5654
        I12 = m3h [0.4318 (z3h sin q3 + (x3h - 0.0191) cos q3) + k3y^2 - 0.0382 x3h + 0.00036]
        I22 = m3h [k3y^2 - 0.0382 x3h + 0.00036] + 0.5827

        Reading of the OCR: the scan shows a bar-3 variable multiplying sin q3 and one with
        0.0191 multiplying cos q3, and loses which is x and which z. The reading above puts the
        along-forearm z3h on sin q3 and the across-forearm x3h with Tarn's 0.0191 elbow offset,
        the only one consistent with eq. 3.35 and with the rigid-body model (the other reading
        puts 0.1522 m across the forearm and is 30 % off where q3 = 135 deg). The I12 constant
        the OCR lost is taken as 0.

        Where it differs from ``inertia`` (same parameter set): k3y is kept at its unloaded
        value, so the payload's own inertia m_p z_p^2 about the joint axes is mostly missing
        (about 0.16 kg m^2 with the thesis payload); the payload is a point mass; Tarn's elbow
        offset 0.0191 m stands for FGL's a3 = 0.02032 m; the constants 3.5654 and 0.5827 are
        link 2 plus rotors for Tarn's values only.
        """
        _, q3 = _q23(q23)
        m3h, x3h, z3h = self.loaded_link3_thesis()
        k_sq = TARN_LINK3["k3y_m"] ** 2
        cross = z3h * math.sin(q3) + (x3h - 0.0191) * math.cos(q3)
        base = k_sq - 0.0382 * x3h
        i11 = m3h * (0.8636 * cross + base + 0.18682) + 3.5654
        i12 = m3h * (0.4318 * cross + base + 0.00036)
        i22 = m3h * (base + 0.00036) + 0.5827
        return np.array([[i11, i12], [i12, i22]])

    def gravity_thesis(self, q23) -> np.ndarray:
        """Eq. 3.35 with the thesis's lumped link 3 (eq. 3.33-3.34):

        S2 = -g m3h [(x3h + a3) cos(q2 + q3) + z3h sin(q2 + q3)]
        S1 = S2 - g a2 m3h cos q2 + g m2 [x2 sin q2 - (y2 + a2) cos q2]

        The OCR prints '--' before the z3h term; '+' is the sign that holds the forearm up
        (with '-' S2 has the wrong sign wherever the forearm is horizontal). Tarn's m2, x2, y2
        are illegible, so link 2 comes from this arm's parameter set, with Tarn's x2, y2 being
        FGL's y2, x2 (the link-2 axes are named the other way round).
        """
        q2, q3 = _q23(q23)
        s2, c2 = math.sin(q2), math.cos(q2)
        s23, c23 = math.sin(q2 + q3), math.cos(q2 + q3)
        m3h, x3h, z3h = self.loaded_link3_thesis()
        x2_tarn, y2_tarn = self.y2c, self.x2c
        s_3 = -self.g * m3h * ((x3h + self.a3) * c23 + z3h * s23)
        s_2 = (
            s_3
            - self.g * self.a2 * m3h * c2
            + self.g * self.m2 * (x2_tarn * s2 - (y2_tarn + self.a2) * c2)
        )
        return np.array([s_2, s_3])


def _wrap(angle: float) -> float:
    """Angle in (-pi, pi]."""
    wrapped = math.remainder(angle, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped
