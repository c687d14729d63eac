"""The simulated arm behind :class:`~forcer.hardware.interface.ArmInterface`: the MuJoCo plant,
the JR3 model fed by the F/T site, encoders and motor amplifiers.

The devices are compiled (cpp/hardware/sim/arm.cpp and cpp/sensing/jr3.cpp, ``forcer._core``):
this class binds them, and a compiled servo loop given them by :meth:`SimulatedArm.
compiled_arm` drives the same objects, so both servo backends run one implementation of the
encoders, the amplifiers, the interrupt clock, the JR3's latch, conversion and packet, and
the plant's stepping. The devices' state is theirs (``device.state``, ``sensor.state``)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from forcer.errors import ConfigError, SafetyStop
from forcer.hardware.interface import ArmInterface, CompiledArm
from forcer.hardware.sim.plant import MujocoPlant
from forcer.hardware.sim.scenes import Scene
from forcer.model.friction import MotorModel
from forcer.sensing.jr3 import JR3Defects, JR3Sensor, JR3Spec, device_module, non_finite_wrench

__all__ = ["SimulatedArm", "default_encoder_resolution_rad"]

_bound = False


def _bind_mujoco(core) -> None:
    """Point the compiled devices at mj_step of the MuJoCo library the mujoco module has
    loaded."""
    global _bound
    if not _bound:
        import mujoco

        folder = Path(mujoco.__file__).parent
        library = sorted(folder.glob("libmujoco.so*")) or sorted(
            folder.parent.glob("mujoco*/libmujoco.so*")
        )
        if not library:
            raise ConfigError(f"no libmujoco.so beside {mujoco.__file__}")
        core.bind_mujoco(str(library[0]))
        _bound = True


def default_encoder_resolution_rad(motors: MotorModel) -> np.ndarray:
    """Joint-angle step of an encoder with 1000 counts per motor revolution (a 250-line
    encoder read in quadrature; an assumption, the thesis gives no figure): 2 pi / (1000 |G|)."""
    return 2 * np.pi / (1000.0 * np.abs(motors.gear_ratio))


class SimulatedArm(ArmInterface):
    """A PUMA 560 in MuJoCo, as a coordinator sees a real one.

    Args:
        plant: the MuJoCo plant (its parameter set is the *plant's*, not the controller's).
        sensor: the JR3 model fed by the plant's F/T site (None for a bare arm).
        interrupt_period_us: the arm interface's interrupt (7 ms on the thesis's PUMA); a
            multiple of the plant step.
        encoder_offsets_rad: calibration error of each encoder (reading minus truth).
        encoder_resolution_rad: encoder step per joint (default: see
            :func:`default_encoder_resolution_rad`).
    """

    def __init__(
        self,
        plant: MujocoPlant,
        sensor: JR3Sensor | None,
        interrupt_period_us: int = 7000,
        encoder_offsets_rad=None,
        encoder_resolution_rad=None,
    ) -> None:
        if interrupt_period_us % plant.timestep_us or interrupt_period_us <= 0:
            raise ConfigError(
                f"interrupt period {interrupt_period_us} us is not a positive "
                f"multiple of the plant step {plant.timestep_us} us"
            )
        core = device_module()
        _bind_mujoco(core)
        self.plant = plant
        self.sensor = sensor
        self.motors = MotorModel.from_parameters(plant.params)
        self._interrupt_us = interrupt_period_us
        self.encoder_offsets_rad = (
            np.zeros(6) if encoder_offsets_rad is None else np.asarray(encoder_offsets_rad, float)
        )
        self.encoder_resolution_rad = (
            default_encoder_resolution_rad(self.motors)
            if encoder_resolution_rad is None
            else np.asarray(encoder_resolution_rad, float)
        )
        c = core.ArmConstants()
        c.interrupt_steps = interrupt_period_us // plant.timestep_us
        c.timestep_us = plant.timestep_us
        c.encoder_offsets_rad = self.encoder_offsets_rad
        c.encoder_resolution_rad = self.encoder_resolution_rad
        c.counts_per_rad = 1.0 / self.encoder_resolution_rad
        c.current_limit_A = self.motors.current_limit_A
        c.torque_per_A = self.motors.gear_ratio * self.motors.torque_constant_Nm_per_A
        c.joint_limits_rad = plant.params.joint_limits_rad
        if sensor is not None:
            c.ft_address = plant.ft_sensordata_indices()
            # the JR3's low-pass runs at every plant step (0: no filter)
            if sensor.spec.lowpass_Hz:
                c.lowpass_weight = sensor.spec.lowpass_weight(plant.timestep_us)
        c.model, c.data = plant.addresses()
        self.device = core.SimArm(c, None if sensor is None else sensor.device)
        self._stopped: str | None = None
        if not self.device.start():
            raise self._bad_wrench()

    @classmethod
    def build(
        cls,
        plant_set: str = "corke-1994",
        payload: str | None = "thesis",
        scene: Scene | str = "free-space",
        friction: str = "stiction",
        q0=None,
        timestep_us: int = 1000,
        sensor_spec: JR3Spec | None = None,
        sensor_defects: JR3Defects | None = None,
        seed: int = 0,
        tool_face_half_width_m: float = 0.0,
        with_sensor: bool = True,
        **options,
    ) -> SimulatedArm:
        """Everything from names: the plant's parameter set and payload presets, a scene, the
        friction mode, the start pose q0 (rad; default the ready pose), the sensor's
        description (default: the JR3 of Table 4.1, 10 ms cycle), defects and noise seed,
        and the optional flat pad on the tool's end (``tool_face_half_width_m``, 0: none).
        ``with_sensor`` False: the payload without its JR3 (a driver that reads the encoders
        only; the plant moves the same)."""
        plant = MujocoPlant.from_names(
            plant_set, payload, scene, friction, timestep_us, tool_face_half_width_m
        )
        plant.reset(np.deg2rad([0, -90, 90, 0, 0, 0]) if q0 is None else np.asarray(q0, float))
        sensor = None
        if plant.payload is not None and with_sensor:
            sensor = JR3Sensor(sensor_spec or JR3Spec(), sensor_defects, seed=seed)
        return cls(plant, sensor, **options)

    # -- ArmInterface -----------------------------------------------------------------------
    @property
    def interrupt_period_us(self) -> int:
        return self._interrupt_us

    @property
    def time_us(self) -> int:
        return self.device.time_us()

    @property
    def stopped(self) -> str | None:
        return self._stopped

    @property
    def interrupts(self) -> int:
        """Interrupts so far."""
        return self.device.state.interrupts

    @property
    def current_A(self) -> np.ndarray:
        """The held motor currents (A), within the limits."""
        return self.device.state.current_A.copy()

    @property
    def joint_limits_rad(self) -> np.ndarray:
        """The plant's joint ranges (rad, 6 x 2: lower, upper), checked every interrupt."""
        return self.device.constants.joint_limits_rad.copy()

    @joint_limits_rad.setter
    def joint_limits_rad(self, limits) -> None:
        constants = self.device.constants
        constants.joint_limits_rad = np.asarray(limits, dtype=float)
        self.device.constants = constants

    def compiled_arm(self) -> CompiledArm:
        """The compiled devices, for a compiled servo loop to drive directly."""
        return CompiledArm(self.device, self.raise_interrupt_end)

    def wait_for_interrupt(self) -> int:
        """Run the plant to the next interrupt, latching the JR3 at each of its cycle
        boundaries on the way (at the first plant step at or after the boundary; with the
        JR3's low-pass, its output then, fed every step); stop the arm if a joint leaves its
        range."""
        self.raise_interrupt_end(self.device.wait_for_interrupt())
        return self.interrupts

    def raise_interrupt_end(self, end: int) -> None:
        """Raise what an interrupt that ended in ``end`` (the compiled arm's InterruptEnd)
        means: the plant unstable or a joint out of its range stops the arm (SafetyStop), a
        non-finite load on the sensor is a SensorFault; nothing for a finished one."""
        name = device_module().INTERRUPT_ENDS[end]
        if name == "done":
            return
        if name == "plant unstable":  # MuJoCo warned and reset the state
            stop = MujocoPlant.unstable()
            self.stop_arm(str(stop))
            raise stop
        if name == "bad wrench":
            raise self._bad_wrench()
        q, limits = self.plant.arm_qpos, self.joint_limits_rad
        j = next(j for j in range(6) if not limits[j, 0] <= q[j] <= limits[j, 1])
        self.stop_arm(
            f"joint {j + 1} at {np.degrees(q[j]):.2f} deg left its range "
            f"{np.degrees(limits[j, 0]):.0f}..{np.degrees(limits[j, 1]):.0f} deg"
        )
        raise SafetyStop(self._stopped)

    def _bad_wrench(self):
        filtered = self.sensor.lowpassed_So_S
        return non_finite_wrench(self.plant.ft_wrench_So_S() if filtered is None else filtered)

    def read_encoders(self) -> np.ndarray:
        return self.device.read_encoders()

    def write_currents(self, current_A) -> None:
        current = np.asarray(current_A, dtype=float)
        # a finite sum means every current is finite; an infinite one is checked per element
        if current.shape != (6,) or not (
            math.isfinite(sum(current.tolist())) or np.isfinite(current).all()
        ):
            self.stop_arm(f"non-finite or malformed current command {current}")
            raise SafetyStop(self._stopped)
        self.device.write_currents(current)

    def read_force_packet(self) -> np.ndarray:
        if self.sensor is None:
            raise ConfigError("this arm has no force sensor (payload=None)")
        if not self.device.force_sample_ready():
            raise self.sensor.timeout(self.time_us)
        return self.device.take_force_packet()

    def stop_arm(self, reason: str) -> None:
        if self._stopped is None:
            self._stopped = reason
        self.device.stop()
        self.plant.lock_brakes()

    def power_off(self) -> None:
        self.stop_arm("arm power off")
