"""The test scenes of thesis section 4.3 and Appendix B, each selectable by name.

World coordinates are the thesis's base frame (z up, origin at shoulder height). Every scene's
parameters are a frozen dataclass with documented defaults; ``SCENES`` maps names to them.

Contact settings follow ../shared/reference/mujoco-notes.md: implicitfast, elliptic cones,
impratio 10, 1 ms steps, and for the stiff aluminium ``solimp`` with d0 = 0 and a 0.5 mm width,
which stops the tool hopping on a stiff plate while sliding.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from forcer.errors import ConfigError
from forcer.hardware.sim.geometry import INCH, PORT_RADIUS_M, quat_of

__all__ = [
    "SCENES",
    "Scene",
    "face_frame",
    "latch_engaged",
    "port_clearance_range_m",
    "port_geometry",
    "scene_xml",
]

STIFF = 'solref="0.004 1" solimp="0 0.95 0.0005"'


@dataclass(frozen=True)
class FreeSpace:
    """No environment: the tool touches nothing."""


@dataclass(frozen=True)
class AluminiumPlatform:
    """The 0.25 in sand-blasted aluminium platform: stiff, friction about 0.5 (section 5.4).

    Attributes:
        height_m: z of the top surface (default -0.30 m: the lower part of the chapter-5
            circle, which reaches z = -0.331 m, lies below it).
        centre_x_m: x of the platform's centre.
        friction: sliding friction coefficient.
        size_m: side of the square platform.
    """

    height_m: float = -0.30
    centre_x_m: float = -0.90
    friction: float = 0.5
    size_m: float = 0.6


@dataclass(frozen=True)
class FoamPlatform:
    """The 2 in high-density foam platform, modelled as a rigid top on a sprung vertical slide
    so its stiffness is exact (a documented value, not measured in the thesis).

    Attributes:
        height_m: z of the unloaded top surface.
        stiffness_N_per_m: vertical stiffness of the foam.
        damping_N_s_per_m: its damping.
        friction: friction coefficient of the foam's surface.
    """

    height_m: float = -0.30
    centre_x_m: float = -0.90
    stiffness_N_per_m: float = 5000.0
    damping_N_s_per_m: float = 50.0
    friction: float = 0.8
    size_m: float = 0.6


@dataclass(frozen=True)
class HardwoodCutouts:
    """The 2 in hardwood laminate with rectangular cut-outs, for peg-in-hole.

    Attributes:
        height_m: z of the top surface.
        hole_half_widths_m: half side of each square hole, left to right along x.
        friction: wood on aluminium.
    """

    height_m: float = -0.30
    centre_x_m: float = -0.90
    thickness_m: float = 2 * INCH
    hole_half_widths_m: tuple = (0.0350, 0.0400, 0.0500)
    friction: float = 0.4
    size_m: float = 0.6


@dataclass(frozen=True)
class UarrsiMockup:
    """The half-scale UARRSI mock-up on the aluminium platform (Appendix B).

    A slipway 11.5 x 6.5 in (half of 23 x 13 in) runs along -x; its floor ramps down at 15 deg
    to a squared-off receiver port (no conical lead-in) whose axis points 30 deg below the
    platform surface. The round port is built from ``port_segments`` convex staves. At the
    bottom of the bore a spring-loaded poppet valve opens at ``poppet_opening_force_N`` and has
    ``poppet_stroke_m`` of travel; the latch reports engagement when it is pushed through its
    stroke.

    Attributes:
        height_m: z of the platform surface.
        port_x_m: x of the centre of the port mouth.
        port_segments: convex staves round the bore; their flat inner faces touch the nominal
            circle, so the clearance is nominal at the faces and largest at the seams:
            40 staves keep it within 10 % (36 would give +10.1 % at the seams).
        poppet_opening_force_N: spring preload (full scale 60-100 lbf; scaled down so the
            PUMA can push it, see mujoco-notes.md).
        poppet_stiffness_N_per_m: spring rate beyond the preload.
        poppet_stroke_m: travel to the latch.
        latch_margin_m: the latch engages within this distance of full stroke.
        friction: sand-blasted aluminium.
        port_y_m: y of the centre of the port mouth (0.15: in the plane of the arm's links
            2-3 at joint 1 = 0).
        azimuth_deg: the whole mock-up turned by this about the vertical through the port
            mouth (0: the slipway runs along -x, the port axis in the plane y = port_y_m).
    """

    height_m: float = -0.30
    port_x_m: float = -1.00
    port_y_m: float = 0.15
    azimuth_deg: float = 0.0
    port_segments: int = 40
    port_depth_m: float = 0.5 * 6.245 * INCH
    poppet_opening_force_N: float = 40.0
    poppet_stiffness_N_per_m: float = 1500.0
    poppet_stroke_m: float = 0.009
    latch_margin_m: float = 0.0005
    friction: float = 0.3
    slipway_length_m: float = 11.5 * INCH
    slipway_width_m: float = 6.5 * INCH
    ramp_deg: float = 15.0
    port_axis_deg: float = 30.0


@dataclass(frozen=True)
class FlatFace:
    """A flat, stiff face of any orientation: a square plate whose face is centred on
    (centre_x_m, centre_y_m, centre_z_m), with its outward normal at ``normal_azimuth_deg``
    about world z from +x and ``normal_elevation_deg`` above the horizontal: elevation 0 is a
    vertical wall (azimuth 180: facing -x, the arm's side of a wall ahead of it; -90: facing
    -y), 90 a horizontal plate facing up, 86-88 a plate tilted 2-4 deg. Not in the thesis (the
    six-DOF presses along X and Y; a tilted face for the misalignment test).

    Attributes:
        centre_x_m, centre_y_m, centre_z_m: the face's centre (world).
        normal_azimuth_deg, normal_elevation_deg: the outward normal's direction.
        size_m: side of the square face. A wall's top edge is size_m / 2 above its centre:
            keep it just above the tool tip, so the nozzle touches it near the tip.
        thickness_m: the plate behind the face.
        friction: sliding friction coefficient (0: frictionless).
    """

    centre_x_m: float = 0.70
    centre_y_m: float = 0.15
    centre_z_m: float = -0.80
    normal_azimuth_deg: float = 180.0
    normal_elevation_deg: float = 0.0
    size_m: float = 0.1
    thickness_m: float = 0.25 * INCH
    friction: float = 0.0


def face_frame(p: FlatFace) -> np.ndarray:
    """R_WF of a flat face: columns u (horizontal, in the face), v = n x u, and the outward
    normal n (a horizontal face: u = world x)."""
    az, el = math.radians(p.normal_azimuth_deg), math.radians(p.normal_elevation_deg)
    n = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    u = np.cross([0.0, 0.0, 1.0], n)
    u = np.array([1.0, 0.0, 0.0]) if np.linalg.norm(u) < 1e-9 else u / np.linalg.norm(u)
    return np.column_stack([u, np.cross(n, u), n])


def latch_engaged(params: UarrsiMockup, poppet_position_m: float) -> bool:
    """True when the poppet has been pushed through its stroke and the latch hooks engage."""
    return poppet_position_m >= params.poppet_stroke_m - params.latch_margin_m


def port_clearance_range_m(params: UarrsiMockup, nozzle_radius_m: float) -> tuple[float, float]:
    """Smallest and largest radial clearance round a nozzle in the faceted bore: at the flat
    faces and at the seams between staves."""
    seam_radius = PORT_RADIUS_M / math.cos(math.pi / params.port_segments)
    return PORT_RADIUS_M - nozzle_radius_m, seam_radius - nozzle_radius_m


SCENES = {
    "free-space": FreeSpace,
    "aluminium-platform": AluminiumPlatform,
    "foam-platform": FoamPlatform,
    "hardwood-cutouts": HardwoodCutouts,
    "uarrsi-mockup": UarrsiMockup,
    "flat-face": FlatFace,
}


# Allowed range of every scene parameter, by name (the same name means the same thing in every
# scene): (low, high), both included. Integers must be whole numbers, tuples hold numbers.
PARAMETER_RANGES = {
    "height_m": (-2.0, 2.0),
    "centre_x_m": (-2.0, 2.0),
    "port_x_m": (-2.0, 2.0),
    "friction": (0.0, 5.0),
    "size_m": (0.01, 5.0),
    "thickness_m": (0.001, 0.5),
    "stiffness_N_per_m": (1.0, 1e7),
    "damping_N_s_per_m": (0.0, 1e5),
    "hole_half_widths_m": (0.001, 0.5),
    "port_segments": (8, 400),
    "port_depth_m": (0.01, 0.5),
    "poppet_opening_force_N": (0.1, 500.0),
    "poppet_stiffness_N_per_m": (1.0, 1e6),
    "poppet_stroke_m": (0.001, 0.1),
    "latch_margin_m": (0.0, 0.05),
    "slipway_length_m": (0.05, 2.0),
    "slipway_width_m": (0.05, 2.0),
    "ramp_deg": (0.0, 60.0),
    "port_axis_deg": (0.0, 90.0),
    "centre_y_m": (-2.0, 2.0),
    "centre_z_m": (-2.0, 2.0),
    "normal_azimuth_deg": (-180.0, 180.0),
    "normal_elevation_deg": (-90.0, 90.0),
    "port_y_m": (-2.0, 2.0),
    "azimuth_deg": (-45.0, 45.0),
}


def _checked(scene: str, name: str, value, default):
    """``value`` for the parameter ``name`` (typed like its default, finite, in range), or a
    ConfigError naming the scene, the parameter, the value and what is allowed."""
    low, high = PARAMETER_RANGES[name]
    whole = isinstance(default, int)
    kind = "a whole number" if whole else "a number"

    def one(v):
        # the range first: it refuses nan, inf and integers too large for a float as well
        if (
            isinstance(v, bool)
            or not isinstance(v, (int, float))
            or not low <= v <= high
            or (whole and v != int(v))
        ):
            allowed = f"{kind} in [{low:g}, {high:g}]"
            if isinstance(default, tuple):
                allowed = f"a list of 1 to 10 numbers, each in [{low:g}, {high:g}]"
            raise ConfigError(
                f"scene {scene!r}: {name} = {value!r} is not allowed; allowed: {allowed}"
            )
        return int(v) if whole else float(v)

    if isinstance(default, tuple):
        if not isinstance(value, (list, tuple)) or not 1 <= len(value) <= 10:
            one(None)
        return tuple(one(v) for v in value)
    return one(value)


@dataclass(frozen=True)
class Scene:
    """A named scene and its parameters."""

    name: str
    params: object

    @classmethod
    def make(cls, name: str, **params) -> Scene:
        """A scene by name with parameters overriding the defaults (ConfigError if unknown)."""
        if name not in SCENES:
            raise ConfigError(f"unknown scene {name!r}; available: {', '.join(SCENES)}")
        kind = SCENES[name]
        allowed = {f.name for f in fields(kind)}
        unknown = sorted(set(params) - allowed)
        if unknown:
            raise ConfigError(
                f"scene {name!r}: unknown parameter {unknown[0]!r}; allowed: "
                f"{', '.join(sorted(allowed)) or 'none'}"
            )
        defaults = kind()
        checked = {
            key: _checked(name, key, value, getattr(defaults, key)) for key, value in params.items()
        }
        return cls(name, kind(**checked))


def _box(
    name, pos, half, quat=(1, 0, 0, 0), friction=0.5, rgba="0.75 0.75 0.78 1", extra=STIFF
) -> str:
    return (
        f'<geom name="{name}" type="box" pos="{_f(pos)}" size="{_f(half)}" '
        f'quat="{_f(quat)}" friction="{friction:g} 0.005 0.0001" rgba="{rgba}" {extra}/>'
    )


def _f(values) -> str:
    return " ".join(f"{v:.9g}" for v in np.ravel(values))


def _quat_y(angle_rad: float) -> tuple:
    """Quaternion of a rotation about world y."""
    return (math.cos(angle_rad / 2), 0.0, math.sin(angle_rad / 2), 0.0)


def scene_xml(scene: Scene) -> str:
    """Worldbody XML of the scene's environment (geoms and bodies)."""
    p = scene.params
    floor = (
        '<geom name="floor" type="plane" pos="0 0 -0.75" size="2 2 0.1" '
        'rgba="0.3 0.33 0.36 1" contype="0" conaffinity="0"/>'
    )
    if isinstance(p, FreeSpace):
        return floor
    if isinstance(p, AluminiumPlatform):
        t = 0.25 * INCH / 2
        return "\n".join(
            [
                floor,
                _box(
                    "platform",
                    (p.centre_x_m, 0.15, p.height_m - t),
                    (p.size_m / 2, p.size_m / 2, t),
                    friction=p.friction,
                ),
            ]
        )
    if isinstance(p, FoamPlatform):
        t = INCH
        return "\n".join(
            [
                floor,
                f'<body name="foam" pos="{_f((p.centre_x_m, 0.15, p.height_m - t))}">',
                '  <joint name="foam_slide" type="slide" axis="0 0 1" '
                f'stiffness="{p.stiffness_N_per_m:g}" '
                f'damping="{p.damping_N_s_per_m:g}" range="-0.05 0.0" limited="true"/>',
                '  <inertial pos="0 0 0" mass="0.5" diaginertia="0.01 0.01 0.01"/>',
                "  "
                + _box(
                    "foam_top",
                    (0, 0, 0),
                    (p.size_m / 2, p.size_m / 2, t),
                    friction=p.friction,
                    rgba="0.9 0.85 0.4 1",
                ),
                "</body>",
            ]
        )
    if isinstance(p, HardwoodCutouts):
        return "\n".join([floor] + _board_with_holes(p))
    if isinstance(p, UarrsiMockup):
        return "\n".join([floor] + _uarrsi(p))
    if isinstance(p, FlatFace):
        R = face_frame(p)
        centre = np.array([p.centre_x_m, p.centre_y_m, p.centre_z_m]) - R[:, 2] * p.thickness_m / 2
        return "\n".join(
            [
                floor,
                _box(
                    "face",
                    centre,
                    (p.size_m / 2, p.size_m / 2, p.thickness_m / 2),
                    quat=quat_of(R),
                    friction=p.friction,
                ),
            ]
        )
    raise ConfigError(f"scene {scene.name!r} has no builder")


def _board_with_holes(p: HardwoodCutouts) -> list[str]:
    """Boxes that tile a board of side size_m with square holes along x at y = 0.15."""
    half_t = p.thickness_m / 2
    z = p.height_m - half_t
    y0 = 0.15
    n = len(p.hole_half_widths_m)
    x_lo, x_hi = p.centre_x_m - p.size_m / 2, p.centre_x_m + p.size_m / 2
    pitch = p.size_m / n
    geoms = []
    x_edge = x_lo
    for k, hw in enumerate(p.hole_half_widths_m):
        cx = x_lo + pitch * (k + 0.5)
        # strip before the hole, full width in y
        geoms.append(
            _box(
                f"wood_x{k}",
                ((x_edge + cx - hw) / 2, y0, z),
                ((cx - hw - x_edge) / 2, p.size_m / 2, half_t),
                friction=p.friction,
                rgba="0.55 0.35 0.2 1",
            )
        )
        # the two strips beside the hole
        for side, sign in (("a", 1), ("b", -1)):
            y_mid = y0 + sign * (hw + (p.size_m / 2 - hw) / 2)
            geoms.append(
                _box(
                    f"wood_y{k}{side}",
                    (cx, y_mid, z),
                    (hw, (p.size_m / 2 - hw) / 2, half_t),
                    friction=p.friction,
                    rgba="0.55 0.35 0.2 1",
                )
            )
        x_edge = cx + hw
    geoms.append(
        _box(
            "wood_end",
            ((x_edge + x_hi) / 2, y0, z),
            ((x_hi - x_edge) / 2, p.size_m / 2, half_t),
            friction=p.friction,
            rgba="0.55 0.35 0.2 1",
        )
    )
    return geoms


def _yaw(angle_deg: float) -> np.ndarray:
    """Rotation about world z."""
    a = math.radians(angle_deg)
    return np.array(
        [[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0], [0.0, 0.0, 1.0]]
    )


def _unturned_port_geometry(p: UarrsiMockup) -> dict:
    """:func:`port_geometry` before the azimuth turn (the slipway along -x)."""
    alpha = math.radians(p.port_axis_deg)
    ramp = math.radians(p.ramp_deg)
    u = np.array([-math.cos(alpha), 0.0, -math.sin(alpha)])
    down = np.array([math.sin(alpha), 0.0, -math.cos(alpha)])  # across the bore, downward
    up_ramp = np.array([math.cos(ramp), 0.0, math.sin(ramp)])
    lip_z = p.height_m - p.slipway_length_m * math.sin(ramp)
    mouth = np.array([p.port_x_m, p.port_y_m, lip_z - PORT_RADIUS_M * down[2]])
    lip = mouth + PORT_RADIUS_M * down
    return {
        "u": u,
        "down": down,
        "up_ramp": up_ramp,
        "side": np.array([0.0, 1.0, 0.0]),
        "mouth": mouth,
        "lip": lip,
        "ramp_top": lip + p.slipway_length_m * up_ramp,
        "poppet": mouth + p.port_depth_m * u,
    }


def port_geometry(p: UarrsiMockup) -> dict:
    """Where the mock-up's parts are (world): the bore axis u (pointing into the port), the
    direction across the bore towards the lower lip (down), the horizontal direction across
    the slipway (side), the mouth centre, the lower lip (where the ramp meets the mouth), the
    ramp's direction (up the slipway), the ramp's top and the poppet face. The azimuth turns
    them all about the vertical through the mouth."""
    geo = _unturned_port_geometry(p)
    R, pivot = _yaw(p.azimuth_deg), geo["mouth"]
    points = ("mouth", "lip", "ramp_top", "poppet")
    return {k: (pivot + R @ (v - pivot)) if k in points else R @ v for k, v in geo.items()}


def _uarrsi(p: UarrsiMockup) -> list[str]:
    """Platform round a slipway along -x; the ramp descends to the lower lip of the port. The
    parts are built unturned, in a fixed body at the mouth turned by the azimuth."""
    geo = _unturned_port_geometry(p)
    pivot = geo["mouth"]
    geo = {
        k: v - pivot if k in ("mouth", "lip", "ramp_top", "poppet") else v for k, v in geo.items()
    }
    y0, height = 0.0, p.height_m - pivot[2]
    t = 0.25 * INCH / 2
    half_w = p.slipway_width_m / 2
    ramp = math.radians(p.ramp_deg)
    lines = []
    top = geo["ramp_top"]
    # platform: either side of the slipway, and on beyond the ramp's top
    x_mid = (top[0] + geo["mouth"][0]) / 2
    x_half = (top[0] - geo["mouth"][0]) / 2 + 0.05
    for side, sign in (("a", 1), ("b", -1)):
        lines.append(
            _box(
                f"platform_{side}",
                (x_mid, y0 + sign * (half_w + 0.1), height - t),
                (x_half, 0.1, t),
                friction=p.friction,
            )
        )
    lines.append(
        _box(
            "platform_beyond", (top[0] + 0.1, y0, height - t), (0.1, half_w, t), friction=p.friction
        )
    )
    # the ramp plate, its top face on the line lip -> ramp_top
    normal = np.array([-math.sin(ramp), 0.0, math.cos(ramp)])
    centre = (geo["lip"] + top) / 2 - normal * t
    lines.append(
        _box(
            "ramp",
            centre,
            (p.slipway_length_m / 2, half_w, t),
            quat=_quat_y(-ramp),
            friction=p.friction,
        )
    )
    for side, sign in (("a", 1), ("b", -1)):
        wall_centre = centre + np.array([0, sign * (half_w + t), 0]) + normal * 0.03
        lines.append(
            _box(
                f"slipway_wall_{side}",
                wall_centre,
                (p.slipway_length_m / 2, t, 0.03),
                quat=_quat_y(-ramp),
                friction=p.friction,
            )
        )
    # the bore: staves round u, inner faces on a circle of PORT_RADIUS_M
    u, mouth, depth = geo["u"], geo["mouth"], p.port_depth_m
    n = p.port_segments
    stave_half_width = PORT_RADIUS_M * math.tan(math.pi / n)
    stave_thickness = 0.006
    e2 = np.array([0.0, 1.0, 0.0])
    e3 = np.cross(e2, u)
    for k in range(n):
        phi = 2 * math.pi * k / n
        radial = math.cos(phi) * e3 + math.sin(phi) * e2
        tangent = np.cross(u, radial)
        centre = mouth + u * depth / 2 + radial * (PORT_RADIUS_M + stave_thickness / 2)
        R = np.column_stack([radial, tangent, u])
        half_sizes = (
            stave_thickness / 2,
            stave_half_width * (1 + stave_thickness / PORT_RADIUS_M),
            depth / 2,
        )
        lines.append(
            _box(
                f"port_{k}",
                centre,
                half_sizes,
                quat=quat_of(R),
                friction=p.friction,
                rgba="0.6 0.6 0.65 1",
            )
        )
    # the poppet: a disc at the bottom of the bore on a sprung slide along u, preloaded
    preload_travel = p.poppet_opening_force_N / p.poppet_stiffness_N_per_m
    R_bore = np.column_stack([e3, e2, u])
    lines += [
        f'<body name="poppet" pos="{_f(geo["poppet"])}" quat="{_f(quat_of(R_bore))}">',
        '  <joint name="poppet_slide" type="slide" axis="0 0 1" '
        f'stiffness="{p.poppet_stiffness_N_per_m:g}" '
        f'springref="{-preload_travel:.9g}" range="0 {p.poppet_stroke_m:.9g}" damping="5" '
        'solreflimit="0.002 1"/>',
        '  <inertial pos="0 0 0.002" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>',
        f'  <geom name="poppet_face" type="cylinder" size="{PORT_RADIUS_M * 0.95:.9g} 0.002" '
        f'pos="0 0 0.002" rgba="0.8 0.2 0.2 1" friction="{p.friction:g} 0.005 0.0001" {STIFF}/>',
        "</body>",
    ]
    turn = quat_of(_yaw(p.azimuth_deg))
    return (
        [f'<body name="mockup" pos="{_f(pivot)}" quat="{_f(turn)}">']
        + ["  " + line for line in lines]
        + ["</body>"]
    )
