"""The MuJoCo plant: the arm built from a parameter set, its payload with the F/T site, a
scene, and plant friction. No coordinator logic here: torques in, state and wrench out."""

from __future__ import annotations

import mujoco
import numpy as np

from forcer.errors import ConfigError, SafetyStop
from forcer.hardware.sim.mjcf import FRICTION_MODES, arm_bodies_xml, friction_offset_Nm, mjcf_head
from forcer.hardware.sim.scenes import Scene, scene_xml
from forcer.model.friction import FrictionModel
from forcer.model.parameters import Puma560Parameters, load_parameters, preset_path
from forcer.model.payload import Payload, load_payload

__all__ = ["MUJOCO_WARNINGS", "MujocoPlant", "plant_xml"]


class _MujocoWarnings:
    """MuJoCo's warnings, caught (instead of MuJoCo's default: a line in MUJOCO_LOG.TXT in the
    working directory): how many so far and the last message. MuJoCo reports an unstable
    simulation (non-finite or huge state) this way and then resets the state."""

    def __init__(self) -> None:
        self.count = 0
        self.last = ""

    def __call__(self, message: str) -> None:
        self.count += 1
        self.last = message


MUJOCO_WARNINGS = _MujocoWarnings()
mujoco.set_mju_user_warning(MUJOCO_WARNINGS)


def plant_xml(
    params: Puma560Parameters,
    payload: Payload | None,
    scene: Scene,
    friction: str,
    timestep_us: int,
    tool_face_half_width_m: float = 0.0,
) -> str:
    """The whole MJCF document: options, arm, scene, actuators, brakes and the F/T sensor
    (``tool_face_half_width_m``: the optional flat pad on the tool, see ``payload_xml``)."""
    arm, actuators = arm_bodies_xml(
        params, payload, friction, tool_face_half_width_m=tool_face_half_width_m
    )
    sensors = (
        '<force name="ft_force" site="ft"/>\n<torque name="ft_torque" site="ft"/>'
        if payload is not None
        else ""
    )
    brakes = "\n".join(
        f'<joint name="brake{i + 1}" joint1="j{i + 1}" polycoef="0 1 0 0 0" '
        'active="false" solref="0.002 1"/>'
        for i in range(3)
    )
    return f"""{mjcf_head(f"puma560-{params.name}", timestep_us, params.gravity_m_s2)}
<worldbody>
<light pos="-0.5 -1.5 2.0" dir="0.2 0.6 -1"/>
<geom name="pedestal" class="visual" type="cylinder" size="0.1 0.33" pos="0 0 -0.42"
      rgba="0.4 0.4 0.45 1"/>
{arm}
{scene_xml(scene)}
</worldbody>
<actuator>
{actuators}
</actuator>
<equality>
{brakes}
</equality>
<sensor>
{sensors}
</sensor>
</mujoco>"""


class MujocoPlant:
    """The simulated PUMA 560 with payload and scene.

    Args:
        params: the plant's parameter set (chosen independently of the controller's).
        payload: the payload, or None for the bare arm.
        scene: the environment.
        friction: "none", "coulomb-viscous" or "stiction".
        timestep_us: the physics step, integer microseconds (default 1 ms).
        tool_face_half_width_m: 0 (the nozzle's own end) or the half width of a flat square
            pad on the tool's end (``mjcf.payload_xml``).
    """

    def __init__(
        self,
        params: Puma560Parameters,
        payload: Payload | None,
        scene: Scene | None = None,
        friction: str = "stiction",
        timestep_us: int = 1000,
        tool_face_half_width_m: float = 0.0,
    ) -> None:
        if friction not in FRICTION_MODES:
            raise ConfigError(f"plant friction {friction!r}: allowed {', '.join(FRICTION_MODES)}")
        if not (isinstance(timestep_us, int) and 100 <= timestep_us <= 5000):
            raise ConfigError(f"plant timestep_us {timestep_us!r}: allowed integers 100..5000")
        self.params = params
        self.payload = payload
        self.scene = scene if scene is not None else Scene.make("free-space")
        self.friction = friction
        self.timestep_us = timestep_us
        self.xml = plant_xml(
            params, payload, self.scene, friction, timestep_us, tool_face_half_width_m
        )
        try:
            self.model = mujoco.MjModel.from_xml_string(self.xml)
        except ValueError as exc:
            raise ConfigError(f"the generated plant model does not compile: {exc}") from None
        self.data = mujoco.MjData(self.model)
        self._qpos = np.array(
            [self.model.jnt_qposadr[self.model.joint(f"j{i + 1}").id] for i in range(6)]
        )
        self._dof = np.array(
            [self.model.jnt_dofadr[self.model.joint(f"j{i + 1}").id] for i in range(6)]
        )
        self._motor = np.array([self.model.actuator(f"m{i + 1}").id for i in range(6)])
        # the arm comes first in the model: its joints, dofs and motors are the first six
        for name, index in (("qpos", self._qpos), ("dof", self._dof), ("motor", self._motor)):
            if not np.array_equal(index, np.arange(6)):
                raise ConfigError(
                    f"plant model: the arm's {name} indices are {index}, expected 0..5"
                )
        # live views into MjData (it is never reallocated); arm_qpos is the read-only one
        self.arm_qpos = self.data.qpos[:6]
        self.arm_qpos.setflags(write=False)
        self._ctrl = self.data.ctrl[:6]
        self._brakes = np.array([self.model.equality(f"brake{i + 1}").id for i in range(3)])
        self._offset_Nm = (
            friction_offset_Nm(FrictionModel.from_parameters(params))
            if friction != "none"
            else np.zeros(6)
        )
        if payload is not None:
            force, torque = (self.model.sensor(n).adr[0] for n in ("ft_force", "ft_torque"))
            self._ft_slice = (
                slice(force, force + 6)
                if torque == force + 3
                else np.r_[force : force + 3, torque : torque + 3]
            )
        self.reset(np.zeros(6))

    @classmethod
    def from_names(
        cls,
        plant_set: str = "corke-1994",
        payload: str | None = "thesis",
        scene: Scene | str = "free-space",
        friction: str = "stiction",
        timestep_us: int = 1000,
        tool_face_half_width_m: float = 0.0,
    ) -> MujocoPlant:
        """The plant from names: a parameter-set preset, a payload preset (None: no tool),
        a scene (or its name), the friction mode, the physics step and the tool face."""
        return cls(
            load_parameters(preset_path(plant_set)),
            load_payload(payload) if payload is not None else None,
            scene if isinstance(scene, Scene) else Scene.make(scene),
            friction,
            timestep_us,
            tool_face_half_width_m,
        )

    def reset(self, q: np.ndarray) -> None:
        """Put the arm at rest at joint angles q (rad), brakes off."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self._qpos] = q
        self.data.qfrc_applied[self._dof] = -self._offset_Nm
        self.data.eq_active[self._brakes] = 0
        mujoco.mj_forward(self.model, self.data)

    # -- state ----------------------------------------------------------------------------
    @property
    def q(self) -> np.ndarray:
        """True joint angles (rad)."""
        return self.data.qpos[:6].copy()

    @property
    def qd(self) -> np.ndarray:
        """True joint velocities (rad/s)."""
        return self.data.qvel[:6].copy()

    def ft_wrench_So_S(self) -> np.ndarray:
        """The external load on the tool side of the transducer, JR3 convention (eq. 3.71):
        sensor frame, about the sensor centre. MuJoCo's force/torque sensors give the wrench
        the parent applies to the child; the JR3 reports the load on the child, its negative."""
        return -self.data.sensordata[self._ft_slice]

    def ft_sensordata_indices(self) -> np.ndarray:
        """Where the F/T site's six values (force, then torque) are in ``data.sensordata``."""
        return np.arange(self.model.nsensordata)[self._ft_slice].astype(np.int32)

    def addresses(self) -> tuple[int, int]:
        """The addresses of the mjModel and mjData the bindings wrap (MuJoCo's interop
        attribute ``_address``), for compiled code that steps this plant through MuJoCo's C
        API."""
        return self.model._address, self.data._address

    def penetrations(self) -> list[tuple[str, str, float]]:
        """Bodies overlapping now: (geom, geom, depth in m) for every contact deeper than
        zero, deepest first (after a forward pass, so it holds before the first step)."""
        mujoco.mj_forward(self.model, self.data)
        found: dict[tuple[str, ...], float] = {}
        for contact in self.data.contact[: self.data.ncon]:
            if contact.dist < 0:
                names = tuple(
                    mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom {g}"
                    for g in (contact.geom1, contact.geom2)
                )
                found[names] = max(found.get(names, 0.0), -float(contact.dist))
        return sorted(((a, b, depth) for (a, b), depth in found.items()), key=lambda item: -item[2])

    # -- inputs ---------------------------------------------------------------------------
    def set_joint_torques(self, tau_Nm: np.ndarray) -> None:
        """Motor torques at the joints (N m), held until changed."""
        self._ctrl[:] = tau_Nm

    def lock_brakes(self) -> None:
        """Engage the brakes of joints 1-3 where they are now."""
        for k, eq in enumerate(self._brakes):
            self.model.eq_data[eq, 0] = self.data.qpos[self._qpos[k]]
            self.data.eq_active[eq] = 1

    def step(self, n: int = 1) -> None:
        """Advance n physics steps. SafetyStop if MuJoCo warned meanwhile (the simulation went
        unstable; MuJoCo has reset the state, so nothing after it is physics)."""
        before = MUJOCO_WARNINGS.count
        mujoco.mj_step(self.model, self.data, n)
        if MUJOCO_WARNINGS.count != before:
            raise self.unstable()

    @staticmethod
    def unstable() -> SafetyStop:
        """The stop of a plant MuJoCo warned about, with its last warning."""
        return SafetyStop(f"the simulated plant went unstable: MuJoCo: {MUJOCO_WARNINGS.last}")
