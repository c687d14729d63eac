"""PUMA 560 parameter sets: kinematics, link inertias and drives, read from TOML data files.

The presets live in ``forcer/data/puma560/<name>.toml``, each with its sources written beside
the numbers. A user's own file uses the same format (see ``docs/parameters.md``). All sets use
the thesis's Fu-Gonzalez-Lee standard-DH convention, ``A_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``,
with the world frame equal to DH frame 0 (z up along the waist axis, origin at shoulder height).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from forcer.config import TomlTable, load_toml
from forcer.errors import ConfigError

__all__ = [
    "DriveParameters",
    "LinkInertia",
    "Puma560Parameters",
    "available_presets",
    "load_parameters",
    "parameters_path",
    "parameters_toml",
    "preset_path",
]

N_JOINTS = 6


def _frozen(array: np.ndarray) -> np.ndarray:
    array = np.array(array, dtype=float)
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class LinkInertia:
    """Mass properties of one link, in its own DH frame.

    Attributes:
        mass_kg: link mass.
        com_m: centre of mass in the link's DH frame (3,).
        inertia_kg_m2: 3x3 rotational inertia about the centre of mass, link-frame axes.
    """

    mass_kg: float
    com_m: np.ndarray
    inertia_kg_m2: np.ndarray


@dataclass(frozen=True)
class DriveParameters:
    """One joint's motor and gear train, motor-referenced as in Corke & Armstrong-Helouvry.

    Joint-side equivalents (what the model uses) are ``armature_kg_m2``, ``viscous_joint``
    and ``coulomb_joint``. A negative gear ratio means the motor turns the other way.
    """

    motor_inertia_kg_m2: float
    gear_ratio: float
    viscous_Nm_s_per_rad: float
    coulomb_Nm: np.ndarray  # [Tc+, Tc-], Tc- <= 0, motor side
    static_over_coulomb: float
    stribeck_velocity_rad_s: float
    torque_constant_Nm_per_A: float
    current_limit_A: float
    static_Nm: np.ndarray | None = None  # [Ts+, Ts-] motor side; None: static_over_coulomb x Tc
    gravity_error_Nm: float = 0.0  # joint side: how far this set's gravity torque on the joint
    #   was measured to be from the arm's (0: not measured); see ``friction_compensation``

    @property
    def static_joint_Nm(self) -> np.ndarray:
        """Joint-side breakaway levels [Ts+, Ts-]: |G| static_Nm if given, else each
        direction's Coulomb level plus (static_over_coulomb - 1) x the mean Coulomb level
        (Tc+ - Tc-) / 2: the breakaway peak is the same size both ways, which a symmetric
        stiction element and one constant torque realise exactly (the plant does so)."""
        if self.static_Nm is not None:
            return abs(self.gear_ratio) * self.static_Nm
        tc = self.coulomb_joint_Nm
        peak = (self.static_over_coulomb - 1.0) * 0.5 * (tc[0] - tc[1])
        return tc + np.array([peak, -peak])

    @property
    def armature_kg_m2(self) -> float:
        """Reflected rotor inertia Jm G^2 seen at the joint."""
        return self.motor_inertia_kg_m2 * self.gear_ratio**2

    @property
    def viscous_joint_Nm_s_per_rad(self) -> float:
        """Joint-side viscous coefficient B G^2."""
        return self.viscous_Nm_s_per_rad * self.gear_ratio**2

    @property
    def coulomb_joint_Nm(self) -> np.ndarray:
        """Joint-side Coulomb levels |G| [Tc+, Tc-]."""
        return abs(self.gear_ratio) * self.coulomb_Nm


@dataclass(frozen=True)
class Puma560Parameters:
    """A complete, validated PUMA 560 parameter set (frozen).

    Attributes:
        name, description: from the file.
        source: the file it was read from.
        gravity_m_s2: magnitude of gravity, acting along -z of the world frame.
        alpha_rad, a_m, d_m: standard-DH twist, length and offset per joint (6,).
        joint_limits_rad: (6, 2) lower and upper joint angle.
        links: six LinkInertia, in DH frames 1..6.
        drives: six DriveParameters.
    """

    name: str
    description: str
    source: str
    gravity_m_s2: float
    alpha_rad: np.ndarray
    a_m: np.ndarray
    d_m: np.ndarray
    joint_limits_rad: np.ndarray
    links: tuple[LinkInertia, ...]
    drives: tuple[DriveParameters, ...]


def available_presets() -> list[str]:
    """Names of the parameter sets shipped with Forcer."""
    folder = resources.files("forcer.data") / "puma560"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def preset_path(name: str) -> Path:
    """The data file of a named preset (ConfigError listing the presets if unknown)."""
    if name not in available_presets():
        raise ConfigError(
            f"unknown PUMA 560 parameter set {name!r}; available: {', '.join(available_presets())}"
        )
    return Path(str(resources.files("forcer.data") / "puma560" / f"{name}.toml"))


def parameters_path(name_or_path: str | Path) -> Path:
    """A preset's data file, or a parameter file's path (ConfigError naming both if neither)."""
    if str(name_or_path) in available_presets():
        return preset_path(str(name_or_path))
    path = Path(name_or_path)
    if path.suffix != ".toml" or not path.is_file():
        raise ConfigError(
            f"parameter set {str(name_or_path)!r} is neither a preset "
            f"({', '.join(available_presets())}) nor a .toml file"
        )
    return path


def load_parameters(path: str | Path) -> Puma560Parameters:
    """Read and validate a parameter file; every error names the file, key and allowed range."""
    root = load_toml(path)
    name = root.string("name")
    description = root.string("description", default="")
    gravity = root.number("gravity_m_s2", low=0.0, high=20.0, low_open=True)

    kin = root.table("kinematics")
    alpha_deg = kin.vector("alpha_deg", N_JOINTS, low=-180.0, high=180.0)
    a_m = kin.vector("a_m", N_JOINTS, low=-2.0, high=2.0)
    d_m = kin.vector("d_m", N_JOINTS, low=-2.0, high=2.0)
    limits_deg = kin.matrix("joint_limits_deg", N_JOINTS, 2, low=-360.0, high=360.0)
    for j, (lower, upper) in enumerate(limits_deg):
        if lower >= upper:
            raise kin.error(
                f"joint_limits_deg[{j}]",
                f"lower limit {lower:g} must be below upper limit {upper:g}",
            )
    kin.finish()

    links = tuple(_read_link(t) for t in root.tables("link", N_JOINTS))
    drives = tuple(_read_drive(t) for t in root.tables("drive", N_JOINTS))
    root.finish()
    return Puma560Parameters(
        name=name,
        description=description,
        source=str(path),
        gravity_m_s2=gravity,
        alpha_rad=_frozen(np.deg2rad(alpha_deg)),
        a_m=_frozen(a_m),
        d_m=_frozen(d_m),
        joint_limits_rad=_frozen(np.deg2rad(limits_deg)),
        links=links,
        drives=drives,
    )


def _read_link(t: TomlTable) -> LinkInertia:
    mass = t.number("mass_kg", low=0.0, high=100.0)
    com = t.vector("com_m", 3, low=-2.0, high=2.0)
    ixx, iyy, izz, ixy, ixz, iyz = t.vector("inertia_kg_m2", 6, low=-10.0, high=10.0)
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    principal = np.linalg.eigvalsh(inertia)
    tol = 1e-12
    if principal[0] < -tol:
        raise t.error(
            "inertia_kg_m2",
            "is not positive semi-definite (a principal moment "
            f"is {principal[0]:.3g}); allowed: a physical inertia tensor",
        )
    t.finish()
    return LinkInertia(mass, _frozen(com), _frozen(inertia))


def _read_drive(t: TomlTable) -> DriveParameters:
    motor_inertia = t.number("motor_inertia_kg_m2", low=0.0, high=1.0)
    gear = t.number("gear_ratio", low=-1000.0, high=1000.0)
    if abs(gear) < 1.0:
        raise t.error("gear_ratio", f"{gear:g} is out of range; allowed |G| from 1 to 1000")
    viscous = t.number("viscous_Nm_s_per_rad", low=0.0, high=10.0)
    coulomb = t.vector("coulomb_Nm", 2, low=-100.0, high=100.0)
    if coulomb[0] < 0.0 or coulomb[1] > 0.0:
        raise t.error("coulomb_Nm", f"{list(coulomb)} must be [Tc+ >= 0, Tc- <= 0]")
    static = None
    if t.has("static_Nm"):
        static = t.vector("static_Nm", 2, low=-100.0, high=100.0)
        if static[0] < coulomb[0] or static[1] > coulomb[1]:
            raise t.error(
                "static_Nm",
                f"{list(static)} must be [Ts+ >= Tc+, Ts- <= Tc-] (coulomb_Nm {list(coulomb)})",
            )
        static = _frozen(static)
        if t.has("static_over_coulomb"):
            raise t.error("static_Nm", "give either static_Nm or static_over_coulomb, not both")
    drive = DriveParameters(
        motor_inertia_kg_m2=motor_inertia,
        gear_ratio=gear,
        viscous_Nm_s_per_rad=viscous,
        coulomb_Nm=_frozen(coulomb),
        static_over_coulomb=1.0
        if static is not None
        else t.number("static_over_coulomb", low=1.0, high=5.0),
        stribeck_velocity_rad_s=t.number(
            "stribeck_velocity_rad_s", low=0.0, high=10.0, low_open=True
        ),
        torque_constant_Nm_per_A=t.number(
            "torque_constant_Nm_per_A", low=0.0, high=10.0, low_open=True
        ),
        current_limit_A=t.number("current_limit_A", low=0.0, high=100.0, low_open=True),
        static_Nm=static,
        gravity_error_Nm=t.number("gravity_error_Nm", low=0.0, high=1000.0, default=0.0),
    )
    t.finish()
    return drive


def _toml_list(values) -> str:
    return "[" + ", ".join(f"{float(v):.10g}" for v in np.ravel(values)) + "]"


def parameters_toml(params: Puma560Parameters, header: str = "") -> str:
    """A parameter set as the TOML text ``load_parameters`` reads (``header``: comment lines
    put first)."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    lines += [
        f"name = {json.dumps(params.name)}",
        f"description = {json.dumps(params.description)}",
        f"gravity_m_s2 = {params.gravity_m_s2:.10g}",
        "",
        "[kinematics]",
        f"alpha_deg = {_toml_list(np.rad2deg(params.alpha_rad))}",
        f"a_m = {_toml_list(params.a_m)}",
        f"d_m = {_toml_list(params.d_m)}",
        "joint_limits_deg = ["
        + ", ".join(_toml_list(row) for row in np.rad2deg(params.joint_limits_rad))
        + "]",
    ]
    for i, link in enumerate(params.links):
        I = link.inertia_kg_m2
        lines += [
            "",
            f"[[link]]  # {i + 1}",
            f"mass_kg = {link.mass_kg:.10g}",
            f"com_m = {_toml_list(link.com_m)}",
            "inertia_kg_m2 = " + _toml_list([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]),
        ]
    for i, d in enumerate(params.drives):
        lines += [
            "",
            f"[[drive]]  # {i + 1}",
            f"motor_inertia_kg_m2 = {d.motor_inertia_kg_m2:.10g}",
            f"gear_ratio = {d.gear_ratio:.10g}",
            f"viscous_Nm_s_per_rad = {d.viscous_Nm_s_per_rad:.10g}",
            f"coulomb_Nm = {_toml_list(d.coulomb_Nm)}",
        ]
        lines.append(
            f"static_Nm = {_toml_list(d.static_Nm)}"
            if d.static_Nm is not None
            else f"static_over_coulomb = {d.static_over_coulomb:.10g}"
        )
        lines += [
            f"stribeck_velocity_rad_s = {d.stribeck_velocity_rad_s:.10g}",
            f"torque_constant_Nm_per_A = {d.torque_constant_Nm_per_A:.10g}",
            f"current_limit_A = {d.current_limit_A:.10g}",
        ]
        if d.gravity_error_Nm:
            lines.append(f"gravity_error_Nm = {d.gravity_error_Nm:.10g}")
    return "\n".join(lines) + "\n"
