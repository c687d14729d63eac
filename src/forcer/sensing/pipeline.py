"""The interface-force pipeline of thesis section 3.2 (CFORCE, MAXFOR, CFINT), stage by stage.

Frames and points (monogram names, ``F_<point>_<frame>``): S is the sensor frame, parallel to
the joint-6 frame (eq. 3.48), with origin So at the transducer centre; Tt is the tool tip, LTS
along +z_S from So; W is the world frame. A wrench is [Fx, Fy, Fz, Mx, My, Mz], moments about
the named point, N and N m.

Order (thesis): counts -> scale (eq. 3.36-3.37) -> subtract calibration constants (eq. 3.38)
-> limit check (eq. 3.39) -> shift moments to the tool tip (eq. 3.42-3.46) -> rotate to world
(eq. 3.51) -> remove the tool weight (eq. 3.54-3.60) -> optional deadband.

The result F_int is the wrench the tool applies to the environment (eq. 3.53: equal and
opposite to the environment's force on the tool; gravity is not an environment force).
"""

from __future__ import annotations

import math
import operator
from dataclasses import replace

import numpy as np

from forcer.errors import ModelInputError, SafetyStop, SensorFault
from forcer.model.puma560 import Puma560, as_joint_vector
from forcer.sensing.calibration import (
    Calibration,
    fit_multi_pose,
    ready_pose_constants,
    sensed_mass_from_two_readings,
)
from forcer.sensing.jr3 import AXES, COUNT_MAX, COUNT_MIN, JR3Spec

__all__ = [
    "Calibration",
    "OVER_FORCE",
    "ForcePipeline",
    "apply_deadband",
    "check_limits",
    "remove_tool_weight",
    "rotate_to_world",
    "scale_counts",
    "shift_to_tool_tip",
    "subtract_calibration",
]


# -- stages --------------------------------------------------------------------------------
def scale_counts(counts, count_size) -> np.ndarray:
    """Eq. 3.36-3.37: measured wrench F_m_So_S = diag(Fscale / 2048) counts (N, N m)."""
    return np.asarray(counts, dtype=float) * count_size


def subtract_calibration(F_m_So_S, constants_So_S) -> np.ndarray:
    """Eq. 3.38: total external load on the tool F_totext_So_S = F_m - F_c (sensor frame)."""
    return F_m_So_S - constants_So_S


OVER_FORCE = "MAXFOR"  # the over-force stop's name, the first word of its message


def check_limits(F_totext_So_S, limits, saturated=None, counts=None) -> None:
    """Eq. 3.39 (MAXFOR): stop if any axis exceeds Fmax = Fscale * LIMIT, or saturated, or
    (given the raw ``counts``) at the 12-bit rail, +-2047 counts, with or without its flag.

    Raises SafetyStop naming the axis, the value and the limit.
    """
    if counts is not None:
        rail = np.abs(np.asarray(counts)) >= COUNT_MAX
        if rail.any() and not (saturated is not None and np.asarray(saturated)[rail].all()):
            i = int(np.argmax(rail))
            raise SafetyStop(
                f"{OVER_FORCE}: the JR3's {AXES[i]} reads {int(counts[i])} counts, at "
                f"the 12-bit rail, without its saturation flag"
            )
    over = np.abs(F_totext_So_S) > limits
    if over.any():
        i = int(np.argmax(over))
        unit = "N" if i < 3 else "N m"
        raise SafetyStop(
            f"{OVER_FORCE}: sensor load {AXES[i]} = {F_totext_So_S[i]:+.3f} {unit} "
            f"exceeds the limit +-{limits[i]:.3f} {unit}"
        )
    if saturated is not None and saturated.any():
        i = int(np.argmax(saturated))
        raise SafetyStop(f"{OVER_FORCE}: the JR3 saturated on {AXES[i]} (beyond its full scale)")


def shift_to_tool_tip(F_So_S, sensor_to_tip_m: float) -> np.ndarray:
    """Eq. 3.42-3.46: the same wrench about the tool tip Tt = So + LTS z_S (sensor axes).

    M_Tt = M_So - (LTS z) x F, so only Mx and My change: Mx += LTS Fy, My -= LTS Fx.
    """
    F_Tt_S = np.array(F_So_S, dtype=float)
    F_Tt_S[3] += sensor_to_tip_m * F_So_S[1]
    F_Tt_S[4] -= sensor_to_tip_m * F_So_S[0]
    return F_Tt_S


def rotate_to_world(F_Tt_S, R_WS) -> np.ndarray:
    """Eq. 3.51: express the wrench in world axes with 0R6 (= R_WS, eq. 3.48)."""
    return np.concatenate([R_WS @ F_Tt_S[:3], R_WS @ F_Tt_S[3:]])


def remove_tool_weight(
    F_totext_Tt_W, R_WS, sensed_mass_kg: float, sensed_cg_Tt_S, gravity_m_s2: float
) -> np.ndarray:
    """Eq. 3.54-3.60: F_int = -F_totext + F_g, with F_g the sensed weight (eq. 3.55) and its
    moment about the tip (eq. 3.56-3.59).

    W = -MTS g z_W acts at the sensed centre of gravity, r = R_WS sensed_cg_Tt_S from the tip;
    with the thesis's r = -Lcgs a this is eq. 3.60: F_g = MTS g [0, 0, -1, a_y Lcgs,
    -a_x Lcgs, 0].
    """
    weight = sensed_mass_kg * gravity_m_s2
    rx, ry, _ = R_WS @ sensed_cg_Tt_S
    # r x (0, 0, -W) = (-ry W, rx W, 0)
    F_g = np.array([0.0, 0.0, -weight, -ry * weight, rx * weight, 0.0])
    return F_g - F_totext_Tt_W


def apply_deadband(F, band_N: float, band_Nm: float) -> np.ndarray:
    """Zero every force component within +-band_N and every moment within +-band_Nm; others
    pass unchanged (the tests of chapter 5 used +-6 N)."""
    out = np.array(F, dtype=float)
    out[:3][np.abs(out[:3]) <= band_N] = 0.0
    out[3:][np.abs(out[3:]) <= band_Nm] = 0.0
    return out


# -- the pipeline ----------------------------------------------------------------------------
class ForcePipeline:
    """Counts and joint angles in, interface force F_int_Tt_W out.

    Args:
        arm: the model whose ``fkine`` gives 0R6 from all six joint angles.
        spec: the sensor's full scales.
        sensor_to_tip_m: LTS (eq. 3.43).
        calibration: constants and the sensed tool.
        limit_factors: LIMIT of eq. 3.39 per axis (Fmax = Fscale * LIMIT).
        deadband: (band_N, band_Nm), or None for no deadband.
    """

    def __init__(
        self,
        arm: Puma560,
        spec: JR3Spec,
        sensor_to_tip_m: float,
        calibration: Calibration,
        limit_factors=None,
        deadband: tuple[float, float] | None = None,
    ) -> None:
        self.arm = arm
        self.spec = spec
        self.sensor_to_tip_m = float(sensor_to_tip_m)
        self.calibration = calibration
        factors = np.ones(6) if limit_factors is None else np.asarray(limit_factors, float)
        if factors.shape != (6,) or not np.all(factors > 0):
            raise ModelInputError(f"limit_factors must be 6 positive numbers, got {factors}")
        self.limits = spec.full_scale * factors
        if deadband is not None and (len(deadband) != 2 or min(deadband) < 0):
            raise ModelInputError(f"deadband must be (band_N >= 0, band_Nm >= 0), got {deadband}")
        self.deadband = deadband
        self.gravity_m_s2 = arm.gravity_m_s2
        self._fast: tuple = (None,)  # see _fast_constants

    @classmethod
    def thesis(
        cls, arm: Puma560 | None = None, spec: JR3Spec | None = None, **options
    ) -> ForcePipeline:
        """The thesis's pipeline: Table 4.1 full scales (or ``spec``), Table 4.2 tool (LTS,
        MTS, Lcgs), LIMIT = 1, no deadband, calibration constants zero until calibrated. The
        arm defaults to ``Puma560.from_preset("thesis")`` and must carry a payload."""
        arm = arm if arm is not None else Puma560.from_preset("thesis")
        if arm.payload is None:
            raise ModelInputError(
                "ForcePipeline.thesis needs an arm with a payload "
                "(the tool whose weight it removes)"
            )
        p = arm.payload
        calibration = Calibration(
            constants_So_S=np.zeros(6),
            sensed_mass_kg=p.sensed_mass_kg,
            sensed_cg_Tt_S=np.array([0.0, 0.0, -p.sensed_cg_from_tip_m]),
            joint_offsets_rad=np.zeros(6),
            method="none (constants zero)",
        )
        return cls(
            arm, spec if spec is not None else JR3Spec(), p.sensor_to_tip_m, calibration, **options
        )

    # -- running -----------------------------------------------------------------------------
    def sensor_rotation(self, q) -> np.ndarray:
        """R_WS = 0R6 from all six measured joint angles (plus any calibrated offsets)."""
        q = as_joint_vector(q) + self.calibration.joint_offsets_rad
        return self.arm.fkine(q)[:3, :3]

    def interface_force(self, counts, q, saturated=None, trace: dict | None = None) -> np.ndarray:
        """F_int_Tt_W: the wrench the tool applies to the environment, world axes, about the
        tool tip. Raises SensorFault for non-finite or malformed counts, SafetyStop over the
        limits. ``trace``, if a dict, receives every intermediate wrench by monogram name.

        This is the stages of :meth:`interface_force_staged` (eq. 3.36-3.60) fused on plain
        Python floats, the same numbers to rounding; any input that would raise is handed to
        the staged form, so the errors are its errors."""
        counts_array = np.asarray(counts, dtype=float)
        q_array = np.asarray(q, dtype=float)
        if counts_array.shape != (6,) or q_array.shape != (6,):
            return self.interface_force_staged(counts, q, saturated, trace)
        n = counts_array.tolist()
        if not (math.isfinite(sum(n)) and math.isfinite(sum(q_array.tolist()))):
            return self.interface_force_staged(counts, q, saturated, trace)
        fast = self._fast
        if fast[0] is not self.calibration:
            fast = self._fast = self._fast_constants()
        _, per_count, constants, limits, offsets, lts, weight, (cx, cy, cz) = fast
        # eq. 3.36-3.38: scale the counts, subtract the calibration constants
        F_m = list(map(operator.mul, n, per_count))
        F = list(map(operator.sub, F_m, constants))
        # eq. 3.39: anything over a limit, saturated or at the rail, stops in the staged form
        if (
            any(map(operator.gt, map(abs, F), limits))
            or max(n) >= COUNT_MAX
            or (min(n) <= -COUNT_MAX)
            or (saturated is not None and any(np.asarray(saturated).tolist()))
        ):
            return self.interface_force_staged(counts, q, saturated, trace)
        # eq. 3.42-3.46: moments about the tool tip
        fx, fy, fz, mx, my, mz = F
        mx += lts * fy
        my -= lts * fx
        # eq. 3.51: world axes, R_WS = 0R6 (as fkine, q already checked)
        X_WT = self.arm.dynamics.tool_pose(q_array if offsets is None else q_array + offsets)
        (r00, r01, r02, _), (r10, r11, r12, _), (r20, r21, r22, _), _ = X_WT.tolist()
        Fw = [
            r00 * fx + r01 * fy + r02 * fz,
            r10 * fx + r11 * fy + r12 * fz,
            r20 * fx + r21 * fy + r22 * fz,
            r00 * mx + r01 * my + r02 * mz,
            r10 * mx + r11 * my + r12 * mz,
            r20 * mx + r21 * my + r22 * mz,
        ]
        # eq. 3.54-3.60: F_int = F_g - F_totext, the sensed weight at r = R_WS cg from the tip
        rx = r00 * cx + r01 * cy + r02 * cz
        ry = r10 * cx + r11 * cy + r12 * cz
        F_int = np.array(
            [-Fw[0], -Fw[1], -weight - Fw[2], -ry * weight - Fw[3], rx * weight - Fw[4], -Fw[5]]
        )
        result = F_int if self.deadband is None else apply_deadband(F_int, *self.deadband)
        if trace is not None:
            trace.update(
                F_m_So_S=np.array(F_m),
                F_totext_So_S=np.array(F),
                F_totext_Tt_S=np.array([fx, fy, fz, mx, my, mz]),
                F_totext_Tt_W=np.array(Fw),
                F_int_Tt_W=F_int,
                R_WS=X_WT[:3, :3],
            )
        return result

    def _fast_constants(self) -> tuple:
        """What :meth:`interface_force` needs, as Python floats: rebuilt whenever
        ``calibration`` is replaced (a frozen record); spec, limits, LTS and g are set once, at
        construction."""
        c = self.calibration
        offsets = c.joint_offsets_rad if np.any(c.joint_offsets_rad) else None
        return (
            c,
            self.spec.count_size.tolist(),
            c.constants_So_S.tolist(),
            self.limits.tolist(),
            offsets,
            self.sensor_to_tip_m,
            c.sensed_mass_kg * self.gravity_m_s2,
            tuple(c.sensed_cg_Tt_S.tolist()),
        )

    def interface_force_staged(
        self, counts, q, saturated=None, trace: dict | None = None
    ) -> np.ndarray:
        """:meth:`interface_force` stage by stage, each stage the documented function of this
        module (the reference the fused form is tested against)."""
        counts = np.asarray(counts, dtype=float)
        if counts.shape != (6,) or not np.isfinite(counts).all():
            raise SensorFault(f"force sensor counts must be 6 finite numbers, got {counts}")
        try:
            R_WS = self.sensor_rotation(q)
        except ModelInputError as exc:
            raise SensorFault(f"joint angles for the force pipeline: {exc}") from None
        c = self.calibration
        F_m_So_S = scale_counts(counts, self.spec.count_size)
        F_totext_So_S = subtract_calibration(F_m_So_S, c.constants_So_S)
        check_limits(F_totext_So_S, self.limits, saturated, counts)
        F_totext_Tt_S = shift_to_tool_tip(F_totext_So_S, self.sensor_to_tip_m)
        F_totext_Tt_W = rotate_to_world(F_totext_Tt_S, R_WS)
        F_int_Tt_W = remove_tool_weight(
            F_totext_Tt_W, R_WS, c.sensed_mass_kg, c.sensed_cg_Tt_S, self.gravity_m_s2
        )
        result = F_int_Tt_W
        if self.deadband is not None:
            result = apply_deadband(F_int_Tt_W, *self.deadband)
        if trace is not None:
            trace.update(
                F_m_So_S=F_m_So_S,
                F_totext_So_S=F_totext_So_S,
                F_totext_Tt_S=F_totext_Tt_S,
                F_totext_Tt_W=F_totext_Tt_W,
                F_int_Tt_W=F_int_Tt_W,
                R_WS=R_WS,
            )
        return result

    def counts_for(self, q, F_int_Tt_W=None, constants_So_S=None) -> np.ndarray:
        """The counts (int, 6) a sensor would report at joint angles ``q`` while the tool
        applies ``F_int_Tt_W`` to the environment (world axes, about the tool tip, as
        :meth:`interface_force` returns it; default none): eq. 3.36-3.60 run backwards,

            F_totext_Tt_W = F_g - F_int, F_Tt_S = R_WS^T F_totext_Tt_W (eq. 3.60, 3.51),
            Mx_So = Mx_Tt - LTS Fy, My_So = My_Tt + LTS Fx (eq. 3.42-3.46),
            counts = round((F_totext_So_S + F_c) / (Fscale / 2048)) (eq. 3.36-3.38),

        with this pipeline's sensed tool and R_WS, and the sensor's own offsets F_c
        (``constants_So_S``, N and N m; default this calibration's constants, so that
        ``interface_force(counts_for(q, F), q)`` returns F to within half a count). For
        example readings and tests; a real sensor adds noise. ModelInputError for a load
        beyond the sensor's 12 bits.
        """
        c = self.calibration
        R_WS = self.sensor_rotation(q)
        F_int = np.zeros(6) if F_int_Tt_W is None else np.asarray(F_int_Tt_W, dtype=float)
        bias = c.constants_So_S if constants_So_S is None else np.asarray(constants_So_S, float)
        if (
            F_int.shape != (6,)
            or bias.shape != (6,)
            or not (np.isfinite(F_int).all() and np.isfinite(bias).all())
        ):
            raise ModelInputError(
                f"counts_for needs 6 finite numbers for F_int_Tt_W and for "
                f"constants_So_S, got {F_int} and {bias}"
            )
        # F_int = F_g - F_totext is its own inverse: F_totext = F_g - F_int
        F_totext_Tt_W = remove_tool_weight(
            F_int, R_WS, c.sensed_mass_kg, c.sensed_cg_Tt_S, self.gravity_m_s2
        )
        F_totext_Tt_S = rotate_to_world(F_totext_Tt_W, R_WS.T)  # world -> sensor axes
        F_totext_So_S = shift_to_tool_tip(F_totext_Tt_S, -self.sensor_to_tip_m)  # tip -> So
        counts = np.round((F_totext_So_S + bias) / self.spec.count_size)
        if np.any((counts < COUNT_MIN) | (counts > COUNT_MAX)):
            raise ModelInputError(
                f"counts_for: the load needs counts {counts}, beyond the "
                f"sensor's 12 bits [{COUNT_MIN}, {COUNT_MAX}]"
            )
        return counts.astype(np.int64)

    # -- calibration (thesis procedures) ---------------------------------------------------
    def calibrate_ready_pose(self, counts) -> Calibration:
        """Eq. 3.61-3.65: calibration constants from readings taken at the ready pose
        (0, -90, 90, 0, 0, 0) deg, tool pointing up and out of contact, where 0R6 = I.

        ``counts`` is one reading (6,) or many (n, 6), averaged. F_c equals the measured wrench
        except Fcz = Fmz + MTS g; the weight has no lever arm about the sensor there. The
        result replaces ``self.calibration`` and is returned.
        """
        constants = ready_pose_constants(
            counts, self.spec.count_size, self.calibration.sensed_mass_kg, self.gravity_m_s2
        )
        self.calibration = replace(
            self.calibration,
            constants_So_S=constants,
            joint_offsets_rad=np.zeros(6),
            method="ready pose",
        )
        return self.calibration

    def calibrate_sensed_mass(self, counts_down, counts_up, tool_mass_kg: float) -> Calibration:
        """Eq. 3.66-3.72: the sensed transducer mass Mss from the tool hanging straight down
        and pointing straight up; sets MTS = MTool + Mss and Fcz. Returns the new calibration
        (Mss is its ``sensed_mass_kg`` less ``tool_mass_kg``)."""
        fcz, mss = sensed_mass_from_two_readings(
            counts_down, counts_up, self.spec.count_size, tool_mass_kg, self.gravity_m_s2
        )
        constants = np.array(self.calibration.constants_So_S, dtype=float)
        constants[2] = fcz
        self.calibration = replace(
            self.calibration,
            constants_So_S=constants,
            sensed_mass_kg=tool_mass_kg + mss,
            method="sensed mass",
        )
        return self.calibration

    def calibrate_multi_pose(self, poses, estimate_offsets: bool = False, **options):
        """Least-squares calibration from many poses (beyond the thesis): constants, sensed
        mass and centre of gravity, optionally encoder offsets of joints 4-6. Sets the
        calibration and returns the MultiPoseResult with its residuals (see
        :func:`forcer.sensing.calibration.fit_multi_pose`)."""
        result = fit_multi_pose(self, poses, estimate_offsets=estimate_offsets, **options)
        self.calibration = result.calibration
        return result
