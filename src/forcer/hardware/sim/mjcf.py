"""MJCF for the PUMA 560, generated from a parameter set and a payload (no hand-kept copy).

Body i carries link i and rotates about its own z axis; its frame is DH frame i-1 turned by
q_i, placed in body i-1 by the fixed part ``Tz(d) Tx(a) Rx(alpha)`` of DH transform i-1 (as in
forcer.model.dynamics). Link i's centre of mass and inertia, given in DH frame i, are moved into
body i through the fixed part of its own transform. So the plant's kinematics and mass
properties are the model's.

The payload is split at the strain gauges: the transducer's unsensed part is welded to the
flange, the sensed part (Mss) and the tool hang below the F/T site at the sensor centre. Both
parts together have the payload's mass, centre of gravity and inertia.

Friction (per joint, joint side): viscous as joint damping B G^2; Coulomb and stiction as a
LuGre element on a passive dcmotor actuator with the mean of the direction-dependent levels,
plus a constant torque (see ``friction_offset_Nm``) that restores the asymmetry: moving + the
joint feels Tc+, moving - Tc-, and its breakaway levels are Ts+ and Ts-.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from forcer.errors import ConfigError
from forcer.hardware.sim.geometry import NOZZLE_HEAD_LENGTH_M, NOZZLE_HEAD_RADIUS_M, quat_of
from forcer.model.friction import FrictionModel
from forcer.model.parameters import Puma560Parameters
from forcer.model.payload import Payload
from forcer.spatial import dh_fixed_part

__all__ = [
    "FRICTION_MODES",
    "TOOL_FACE_HALF_WIDTH_RANGE_M",
    "TOOL_FACE_THICKNESS_M",
    "FrictionPlantSettings",
    "arm_bodies_xml",
    "check_tool_face",
    "friction_offset_Nm",
    "mjcf_head",
    "payload_xml",
    "physical_inertia",
]

FRICTION_MODES = ("none", "coulomb-viscous", "stiction")
SHAFT_RADIUS_M = 0.0127  # 1 in shaft
UNSENSED_INERTIA = 1e-7  # the unsensed transducer part as (nearly) a point mass
TOOL_FACE_THICKNESS_M = 0.004  # the square pad that gives the tool a flat face (option)
TOOL_FACE_HALF_WIDTH_RANGE_M = (0.005, 0.1)


def check_tool_face(half_width_m: float) -> float:
    """The tool-face half width (m) if allowed: 0 (no pad: the nozzle's own end) or in
    TOOL_FACE_HALF_WIDTH_RANGE_M; else ConfigError naming the key and the range."""
    low, high = TOOL_FACE_HALF_WIDTH_RANGE_M
    ok = (
        isinstance(half_width_m, (int, float))
        and not isinstance(half_width_m, bool)
        and (half_width_m == 0 or low <= half_width_m <= high)
    )
    if not ok:
        raise ConfigError(
            f"plant.tool_face_half_width_m = {half_width_m!r} is not allowed; "
            f"allowed: 0 (no tool face) or a number in [{low:g}, {high:g}] m"
        )
    return float(half_width_m)


@dataclass(frozen=True)
class FrictionPlantSettings:
    """How the LuGre bristles are tuned (per joint, from its rotor inertia).

    The bristle stiffness is J (2 pi f)^2 with f = ``bristle_frequency_Hz``, its damping
    ``bristle_damping_ratio`` of critical: stiff enough that presliding motion stays at tenths
    of a milliradian, soft enough for a 1 ms step.
    """

    bristle_frequency_Hz: float = 30.0
    bristle_damping_ratio: float = 0.3


def _fmt(values) -> str:
    return " ".join(f"{v:.12g}" for v in np.ravel(values))


def mjcf_head(model_name: str, timestep_us: int, gravity_m_s2: float) -> str:
    """The opening of a Forcer MJCF document: compiler, options (the contact settings of
    mujoco-notes.md: implicitfast, elliptic cones, impratio 10) and the geom classes. The tool
    class has a low friction so that MuJoCo, which takes the larger of two geoms' values,
    uses the scene's."""
    return f"""<mujoco model="{model_name}">
<compiler angle="degree" autolimits="true"/>
<option timestep="{timestep_us * 1e-6:.9g}" integrator="implicitfast" cone="elliptic"
        impratio="10" gravity="0 0 {-gravity_m_s2:.9g}"/>
<visual><global offwidth="960" offheight="720"/></visual>
<default>
  <default class="visual"><geom contype="0" conaffinity="0" group="1"
      rgba="0.85 0.85 0.8 1"/></default>
  <default class="tool"><geom contype="1" conaffinity="1" group="2" friction="0.01 0.005 0.0001"
      solref="0.004 1" solimp="0 0.95 0.0005" condim="3"/></default>
</default>"""


def physical_inertia(inertia: np.ndarray) -> np.ndarray:
    """The inertia with its two smaller principal moments raised, equally, until they sum to
    1 % more than the largest, as MuJoCo requires (corke-1994's links 1 and 3 break the
    triangle inequality). Unchanged if it is already physical. The largest moment, the one a
    link's own joint usually sees, never changes."""
    values, vectors = np.linalg.eigh(inertia)
    a, b, c = values  # ascending
    if a + b >= 1.01 * c and a > 0:
        return inertia
    delta = max(0.5 * (1.01 * c - a - b), 1e-9)
    values = np.array([a + delta, b + delta, c])
    return vectors @ np.diag(values) @ vectors.T


def _inertial_xml(
    X_body_link: np.ndarray, mass: float, com: np.ndarray, inertia: np.ndarray
) -> str:
    R = X_body_link[:3, :3]
    pos = R @ com + X_body_link[:3, 3]
    I = physical_inertia(R @ inertia @ R.T)
    full = [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]
    return f'<inertial pos="{_fmt(pos)}" mass="{max(mass, 1e-4):.12g}" fullinertia="{_fmt(full)}"/>'


def friction_offset_Nm(friction: FrictionModel) -> np.ndarray:
    """The constant torque per joint that, added to the symmetric LuGre friction of the mean
    levels, makes the plant's friction direction-dependent (it is applied on the joint as its
    negative): the mean of the Coulomb levels, (Tc+ + Tc-) / 2.

    The LuGre element has kinetic level (Tc+ - Tc-) / 2 and static level (Ts+ - Ts-) / 2, so
    moving + the joint feels Tc+, moving - Tc-, and it breaks away at Ts+ and Ts- exactly when
    the breakaway peak is the same both ways (as the parameter sets define it; see
    ``DriveParameters.static_joint_Nm``).
    """
    return 0.5 * (friction.coulomb_positive_Nm + friction.coulomb_negative_Nm)


def payload_xml(payload: Payload, tool_face_half_width_m: float = 0.0) -> str:
    """Unsensed transducer part on the flange; the sensed part and tool below the F/T site.

    ``tool_face_half_width_m`` > 0 screws a flat square pad on the nozzle's end (side twice
    that, TOOL_FACE_THICKNESS_M thick, its outer face centred on the tool tip; the nozzle
    head is shortened by the pad's thickness so the pad alone touches what the tip touches).
    MuJoCo's box-box collision gives the pad a contact at each corner, so it bears a moment
    with a contact pattern that does not move (the nozzle's flat end, a cylinder, gets four
    rim points that turn with the tilt). The pad is geometry only: no mass (the sensed body's
    inertial is explicit), so the payload's mass properties, the kinematics and the tool tip,
    and with them the controller's model, are unchanged.
    """
    face = check_tool_face(tool_face_half_width_m)
    m_unsensed = payload.transducer_mass_kg - payload.sensed_transducer_mass_kg
    m_sensed = payload.sensed_mass_kg
    z_sensor = payload.sensor_from_flange_m
    z_cg_sensed = payload.tool_length_m - payload.sensed_cg_from_tip_m  # from the flange
    z_cg_all = payload.cg_from_flange_m
    z_cg_unsensed = (payload.mass_kg * z_cg_all - m_sensed * z_cg_sensed) / max(m_unsensed, 1e-12)
    # Inertia of the sensed part about its own centre of gravity: the payload's, less what the
    # two parts' offsets from the common centre of gravity already contribute.
    transverse = (
        m_unsensed * (z_cg_unsensed - z_cg_all) ** 2 + m_sensed * (z_cg_sensed - z_cg_all) ** 2
    )
    I = np.diag(payload.inertia_about_cg_kg_m2).copy()
    I_sensed = I - np.array([transverse, transverse, 0.0]) - UNSENSED_INERTIA
    if np.any(I_sensed <= 0):
        raise ConfigError(
            f"payload {payload.name!r}: inertia_about_cg_kg_m2 {list(I)} is "
            "smaller than its masses' offsets alone imply; raise it"
        )
    tip_from_sensor = payload.sensor_to_tip_m
    head_radius, head_length = NOZZLE_HEAD_RADIUS_M, NOZZLE_HEAD_LENGTH_M
    shaft_from = z_sensor  # the transducer face: the transducer is 2 z_sensor thick
    shaft_to = tip_from_sensor - head_length
    head_end = tip_from_sensor - (TOOL_FACE_THICKNESS_M if face > 0 else 0.0)
    head_half = (head_end - shaft_to) / 2
    lines = [
        '<body name="transducer" pos="0 0 0">',
        f'  <inertial pos="0 0 {z_cg_unsensed:.12g}" mass="{m_unsensed:.12g}" '
        f'diaginertia="{_fmt([UNSENSED_INERTIA] * 3)}"/>',
        f'  <geom class="visual" type="cylinder" size="0.0508 {z_sensor:.6g}" '
        f'pos="0 0 {z_sensor:.6g}" rgba="0.2 0.2 0.2 1"/>',
        f'  <body name="sensed" pos="0 0 {z_sensor:.12g}">',
        '    <site name="ft" pos="0 0 0" size="0.005"/>',
        f'    <site name="tool_tip" pos="0 0 {tip_from_sensor:.12g}" size="0.004"/>',
        f'    <inertial pos="0 0 {z_cg_sensed - z_sensor:.12g}" mass="{m_sensed:.12g}" '
        f'diaginertia="{_fmt(I_sensed)}"/>',
        f'    <geom name="shaft" class="tool" type="capsule" size="{SHAFT_RADIUS_M}" '
        f'fromto="0 0 {shaft_from:.6g} 0 0 {shaft_to:.6g}" rgba="0.7 0.7 0.75 1"/>',
        f'    <geom name="nozzle" class="tool" type="cylinder" size="{head_radius:.6g} '
        f'{head_half:.6g}" pos="0 0 {shaft_to + head_half:.12g}" rgba="0.85 0.6 0.2 1"/>',
    ]
    if face > 0:
        t = TOOL_FACE_THICKNESS_M
        lines.append(
            f'    <geom name="tool_face" class="tool" type="box" size="{face:.6g} '
            f'{face:.6g} {t / 2:.6g}" pos="0 0 {tip_from_sensor - t / 2:.12g}" '
            'rgba="0.3 0.5 0.8 1"/>'
        )
    lines += ["  </body>", "</body>"]
    return "\n".join(lines)


def arm_bodies_xml(
    params: Puma560Parameters,
    payload: Payload | None,
    friction: str,
    extended_range_deg: float = 5.0,
    tool_face_half_width_m: float = 0.0,
) -> tuple[str, str]:
    """(worldbody XML of the arm, actuator XML). Joint ranges are the set's limits widened by
    ``extended_range_deg`` (the mechanical stops lie beyond the software limits); the tool
    face as :func:`payload_xml`."""
    if friction not in FRICTION_MODES:
        raise ConfigError(f"plant friction {friction!r} is not one of {', '.join(FRICTION_MODES)}")
    lines = []
    X_parent = np.eye(4)
    depth = 0
    for i in range(6):
        link = params.links[i]
        X_link = dh_fixed_part(params.d_m[i], params.a_m[i], params.alpha_rad[i])
        lower, upper = np.rad2deg(params.joint_limits_rad[i]) + [
            -extended_range_deg,
            extended_range_deg,
        ]
        drive = params.drives[i]
        damping = drive.viscous_joint_Nm_s_per_rad if friction != "none" else 0.0
        indent = "  " * depth
        lines.append(
            f'{indent}<body name="link{i + 1}" pos="{_fmt(X_parent[:3, 3])}" '
            f'quat="{_fmt(quat_of(X_parent[:3, :3]))}">'
        )
        lines.append(
            f'{indent}  <joint name="j{i + 1}" type="hinge" axis="0 0 1" '
            f'range="{lower:.6g} {upper:.6g}" armature="{drive.armature_kg_m2:.12g}" '
            f'damping="{damping:.12g}"/>'
        )
        inertial = _inertial_xml(X_link, link.mass_kg, link.com_m, link.inertia_kg_m2)
        lines.append(f"{indent}  {inertial}")
        p = X_link[:3, 3]
        if np.linalg.norm(p) > 1e-6:
            lines.append(
                f'{indent}  <geom class="visual" type="capsule" size="0.04" '
                f'fromto="0 0 0 {_fmt(p)}"/>'
            )
        else:
            lines.append(f'{indent}  <geom class="visual" type="sphere" size="0.05"/>')
        X_parent = X_link
        depth += 1
    indent = "  " * depth
    lines.append(
        f'{indent}<body name="flange" pos="{_fmt(X_parent[:3, 3])}" '
        f'quat="{_fmt(quat_of(X_parent[:3, :3]))}">'
    )
    lines.append(f'{indent}  <site name="flange" size="0.004"/>')
    if payload is not None:
        lines.extend(
            f"{indent}  {line}"
            for line in payload_xml(payload, tool_face_half_width_m).splitlines()
        )
    lines.append(f"{indent}</body>")
    for d in range(depth - 1, -1, -1):
        lines.append("  " * d + "</body>")
    actuators = [f'<motor name="m{i + 1}" joint="j{i + 1}" gear="1"/>' for i in range(6)]
    if friction != "none":
        model = FrictionModel.from_parameters(params)
        settings = FrictionPlantSettings()
        for i, drive in enumerate(params.drives):
            coulomb = 0.5 * (model.coulomb_positive_Nm[i] - model.coulomb_negative_Nm[i])
            static = coulomb
            if friction == "stiction":
                static = 0.5 * (model.static_positive_Nm[i] - model.static_negative_Nm[i])
            J = max(drive.armature_kg_m2, 0.05)
            stiffness = J * (2 * math.pi * settings.bristle_frequency_Hz) ** 2
            damping = settings.bristle_damping_ratio * 2 * math.sqrt(stiffness * J)
            actuators.append(
                f'<dcmotor name="friction{i + 1}" joint="j{i + 1}" input="none" resistance="1" '
                f'motorconst="0" lugre="{stiffness:.6g} {damping:.6g} {coulomb:.6g} '
                f'{static:.6g} {model.stribeck_velocity_rad_s[i]:.6g}"/>'
            )
    return "\n".join(lines), "\n".join(actuators)
