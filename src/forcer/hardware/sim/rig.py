"""A kinematic tool rig: the thesis payload (transducer and nozzle, the same bodies and geoms
as on the arm) on a carriage that slides in world x and z and pitches about y, driven by
scripted forces instead of the PUMA. It tests scenes and contact before a coordinator exists.

The carriage's weight and the tool's are compensated by the drive, so the forces asked for
are the forces the tool applies to the scene; the F/T site still reads the tool's weight, as a
real sensor does.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from forcer.hardware.sim.mjcf import mjcf_head, payload_xml
from forcer.hardware.sim.scenes import Scene, scene_xml
from forcer.model.payload import Payload, load_payload

__all__ = ["ToolRig"]

Y_LINE = 0.15  # the rig runs in the plane y = 0.15 m, over the scenes' centre line


class ToolRig:
    """The tool on an x-z-pitch carriage over a scene.

    The tool axis a (flange to tip) is (sin p, 0, cos p) for pitch p: p = pi points it
    straight down. :meth:`drive` applies a world force on the flange and a pitch servo;
    helpers give the tip position, contacts and the F/T wrench (JR3 convention).
    """

    def __init__(
        self,
        scene: Scene,
        payload: Payload | None = None,
        timestep_us: int = 1000,
        gravity_m_s2: float = 9.81,
    ) -> None:
        self.payload = payload if payload is not None else load_payload("thesis")
        self.scene = scene
        tool = payload_xml(self.payload)
        xml = f"""{mjcf_head("tool-rig", timestep_us, gravity_m_s2)}
<worldbody>
<light pos="-0.5 -1.5 2.0" dir="0.2 0.6 -1"/>
<body name="rig_x" pos="0 {Y_LINE} 0">
  <joint name="rig_x" type="slide" axis="1 0 0" damping="20"/>
  <inertial pos="0 0 0" mass="0.5" diaginertia="1e-3 1e-3 1e-3"/>
  <body name="rig_z">
    <joint name="rig_z" type="slide" axis="0 0 1" damping="20"/>
    <inertial pos="0 0 0" mass="0.5" diaginertia="1e-3 1e-3 1e-3"/>
    <body name="rig_pitch">
      <joint name="rig_pitch" type="hinge" axis="0 1 0" damping="2"/>
      <inertial pos="0 0 0" mass="0.2" diaginertia="1e-3 1e-3 1e-3"/>
      <body name="flange">
{tool}
      </body>
    </body>
  </body>
</body>
{scene_xml(scene)}
</worldbody>
<actuator>
  <motor name="fx" joint="rig_x"/><motor name="fz" joint="rig_z"/>
  <motor name="tp" joint="rig_pitch"/>
</actuator>
<sensor><force name="ft_force" site="ft"/><torque name="ft_torque" site="ft"/></sensor>
</mujoco>"""
        self.xml = xml
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        self._q = [self.model.joint(n).qposadr[0] for n in ("rig_x", "rig_z", "rig_pitch")]
        self._v = [self.model.joint(n).dofadr[0] for n in ("rig_x", "rig_z", "rig_pitch")]
        self._tip = self.model.site("tool_tip").id
        self._ft = self.model.site("ft").id
        self._tool_geoms = {self.model.geom("shaft").id, self.model.geom("nozzle").id}
        # the z slide carries everything below it
        self.lifted_mass_kg = float(self.model.body_subtreemass[self.model.body("rig_z").id])
        self.gravity_m_s2 = gravity_m_s2
        self.timestep_s = timestep_us * 1e-6

    # -- placing and driving ------------------------------------------------------------------
    def place(self, tip_xz, pitch_rad: float) -> None:
        """Put the tool at rest with its tip at (x, z) and the given pitch."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self._q[2]] = pitch_rad
        mujoco.mj_forward(self.model, self.data)
        tip = self.data.site_xpos[self._tip]
        self.data.qpos[self._q[0]] += tip_xz[0] - tip[0]
        self.data.qpos[self._q[1]] += tip_xz[1] - tip[2]
        mujoco.mj_forward(self.model, self.data)
        self.pitch_target_rad = pitch_rad

    def drive(self, force_xz, pitch_stiffness: float = 2000.0, steps: int = 1) -> None:
        """Apply the world force (Fx, Fz) on the carriage (its and the tool's weight are added
        on top), hold the pitch at ``pitch_target_rad`` with a stiff servo, and step."""
        for _ in range(steps):
            pitch = self.data.qpos[self._q[2]]
            rate = self.data.qvel[self._v[2]]
            self.data.ctrl[0] = force_xz[0]
            self.data.ctrl[1] = force_xz[1] + self.lifted_mass_kg * self.gravity_m_s2
            self.data.ctrl[2] = (
                pitch_stiffness * (self.pitch_target_rad - pitch)
                - 2 * math.sqrt(pitch_stiffness * 0.05) * rate
            )
            mujoco.mj_step(self.model, self.data)

    # -- what it measures -----------------------------------------------------------------------
    @property
    def tip(self) -> np.ndarray:
        """Tool-tip position in world."""
        return self.data.site_xpos[self._tip].copy()

    @property
    def tip_velocity(self) -> np.ndarray:
        """Tool-tip linear velocity in world (m/s)."""
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_SITE, self._tip, vel, 0)
        return vel[3:]

    @property
    def R_WS(self) -> np.ndarray:
        """Sensor-frame orientation in world."""
        return self.data.site_xmat[self._ft].reshape(3, 3).copy()

    def ft_wrench_So_S(self) -> np.ndarray:
        """JR3-convention wrench at the F/T site (the negative of MuJoCo's reading)."""
        return -self.data.sensordata[:6].copy()

    def tool_contact_force_W(self, geom_name: str | None = None) -> tuple[np.ndarray, int]:
        """Sum of contact forces the scene exerts on the tool (world), and how many contacts,
        optionally only those with the named scene geom."""
        total = np.zeros(3)
        count = 0
        wrench = np.zeros(6)
        for i in range(self.data.ncon):
            c = self.data.contact[i]
            pair = {c.geom1, c.geom2}
            tool = pair & self._tool_geoms
            if not tool:
                continue
            other = (pair - tool).pop() if len(pair - tool) else None
            if geom_name is not None and other != self.model.geom(geom_name).id:
                continue
            mujoco.mj_contactForce(self.model, self.data, i, wrench)
            frame = c.frame.reshape(3, 3)  # rows: normal, tangent1, tangent2
            force_W = frame.T @ wrench[:3]  # force on geom2 from geom1 ...
            sign = 1.0 if c.geom2 in self._tool_geoms else -1.0
            total += sign * force_W
            count += 1
        return total, count

    def joint_position(self, name: str) -> float:
        """Position of a scene joint (for example the poppet's slide)."""
        return float(self.data.qpos[self.model.joint(name).qposadr[0]])
