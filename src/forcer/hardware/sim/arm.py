"""The simulated arm behind :class:`~forcer.hardware.interface.ArmInterface`: the MuJoCo plant,
the JR3 model fed by the F/T site, encoders and motor amplifiers."""

from __future__ import annotations

import math

import numpy as np

from forcer.errors import ConfigError, SafetyStop
from forcer.hardware.interface import ArmInterface
from forcer.hardware.sim.plant import MujocoPlant
from forcer.hardware.sim.scenes import Scene
from forcer.model.friction import MotorModel
from forcer.sensing.jr3 import JR3Defects, JR3Sensor, JR3Spec

__all__ = ["SimulatedArm", "default_encoder_resolution_rad"]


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

    def __init__(self, plant: MujocoPlant, sensor: JR3Sensor | None,
                 interrupt_period_us: int = 7000, encoder_offsets_rad=None,
                 encoder_resolution_rad=None) -> None:
        if interrupt_period_us % plant.timestep_us or interrupt_period_us <= 0:
            raise ConfigError(f"interrupt period {interrupt_period_us} us is not a positive "
                              f"multiple of the plant step {plant.timestep_us} us")
        self.plant = plant
        self.sensor = sensor
        self.motors = MotorModel.from_parameters(plant.params)
        self._interrupt_us = interrupt_period_us
        self.encoder_offsets_rad = (np.zeros(6) if encoder_offsets_rad is None
                                    else np.asarray(encoder_offsets_rad, float))
        self.encoder_resolution_rad = (default_encoder_resolution_rad(self.motors)
                                       if encoder_resolution_rad is None
                                       else np.asarray(encoder_resolution_rad, float))
        self.joint_limits_rad = plant.params.joint_limits_rad
        self._counts_per_rad = 1.0 / self.encoder_resolution_rad
        self._lower = np.ascontiguousarray(self.joint_limits_rad[:, 0])
        self._upper = np.ascontiguousarray(self.joint_limits_rad[:, 1])
        self._limits = list(zip(self._lower.tolist(), self._upper.tolist()))
        self._current_limit = self.motors.current_limit_A
        self._minus_current_limit = -self._current_limit
        self._torque_per_A = self.motors.gear_ratio * self.motors.torque_constant_Nm_per_A
        self._encoder_buffer = np.empty(6)
        self._interrupt_steps = interrupt_period_us // plant.timestep_us
        self._steps = 0
        self._latch_step = self._latch_after(0) if sensor is not None else -1
        self._interrupts = 0
        self._stopped: str | None = None
        self.current_A = np.zeros(6)
        # the JR3's low-pass runs at every plant step (None: no filter)
        self._lowpass_weight = (sensor.spec.lowpass_weight(plant.timestep_us)
                                if sensor is not None and sensor.spec.lowpass_Hz else None)
        if sensor is not None:
            load = plant.ft_wrench_So_S()
            if self._lowpass_weight is not None:
                sensor.lowpassed_So_S = None
                load = sensor.low_pass(load, self._lowpass_weight)
            sensor.update(0, load)

    @classmethod
    def build(cls, plant_set: str = "corke-1994", payload: str | None = "thesis",
              scene: Scene | str = "free-space", friction: str = "stiction",
              q0=None, timestep_us: int = 1000, sensor_spec: JR3Spec | None = None,
              sensor_defects: JR3Defects | None = None, seed: int = 0,
              tool_face_half_width_m: float = 0.0, with_sensor: bool = True,
              **options) -> "SimulatedArm":
        """Everything from names: the plant's parameter set and payload presets, a scene, the
        friction mode, the start pose q0 (rad; default the ready pose), the sensor's
        description (default: the JR3 of Table 4.1, 10 ms cycle) and defects, and the
        optional flat pad on the tool's end (``tool_face_half_width_m``, 0: none).
        ``with_sensor`` False: the payload without its JR3 (a driver that reads the encoders
        only; the plant moves the same)."""
        plant = MujocoPlant.from_names(plant_set, payload, scene, friction, timestep_us,
                                       tool_face_half_width_m)
        plant.reset(np.deg2rad([0, -90, 90, 0, 0, 0]) if q0 is None else np.asarray(q0, float))
        sensor = None
        if plant.payload is not None and with_sensor:
            sensor = JR3Sensor(sensor_spec or JR3Spec(), sensor_defects,
                               rng=np.random.default_rng(seed))
        return cls(plant, sensor, **options)

    # -- ArmInterface -----------------------------------------------------------------------
    @property
    def interrupt_period_us(self) -> int:
        return self._interrupt_us

    @property
    def time_us(self) -> int:
        return self._steps * self.plant.timestep_us

    @property
    def stopped(self) -> str | None:
        return self._stopped

    def wait_for_interrupt(self) -> int:
        """Run the plant to the next interrupt, latching the JR3 at each of its cycle
        boundaries on the way (at the first plant step at or after the boundary; with the
        JR3's low-pass, its output then, fed every step); stop the arm if a joint leaves its
        range."""
        plant, sensor = self.plant, self.sensor
        end = self._steps + self._interrupt_steps
        try:
            if sensor is None:
                plant.step(self._interrupt_steps)
                self._steps = end
            elif self._lowpass_weight is not None:     # the low-pass sees every step's load
                weight, dt_us = self._lowpass_weight, plant.timestep_us
                while self._steps < end:
                    plant.step(1)
                    self._steps += 1
                    load = sensor.low_pass(plant.ft_wrench_So_S(), weight)
                    if self._steps == self._latch_step:
                        sensor.update(self._steps * dt_us, load)
                        self._latch_step = self._latch_after(self._steps)
            else:
                steps, latch = self._steps, self._latch_step
                while steps < end:
                    stop = end if end < latch else latch
                    plant.step(stop - steps)
                    self._steps = steps = stop
                    if stop == latch:
                        sensor.update(stop * plant.timestep_us, plant.ft_wrench_So_S())
                        self._latch_step = latch = self._latch_after(stop)
        except SafetyStop as exc:             # the plant went unstable: stop, say why
            self.stop_arm(str(exc))
            raise
        self._interrupts += 1
        if self._stopped is None:
            self._check_range()
        return self._interrupts

    def read_encoders(self) -> np.ndarray:
        buffer = self._encoder_buffer
        np.add(self.plant.arm_qpos, self.encoder_offsets_rad, out=buffer)
        np.multiply(buffer, self._counts_per_rad, out=buffer)
        np.rint(buffer, out=buffer)                  # = np.round, half to even
        return buffer * self.encoder_resolution_rad

    def write_currents(self, current_A) -> None:
        current = np.asarray(current_A, dtype=float)
        # a finite sum means every current is finite; an infinite one is checked per element
        if current.shape != (6,) or not (math.isfinite(sum(current.tolist()))
                                         or np.isfinite(current).all()):
            self.stop_arm(f"non-finite or malformed current command {current}")
            raise SafetyStop(self._stopped)
        if self._stopped is not None:
            return
        self.current_A = np.minimum(np.maximum(current, self._minus_current_limit),
                                    self._current_limit)
        self.plant.set_joint_torques(self.current_A * self._torque_per_A)

    def read_force_packet(self) -> np.ndarray:
        if self.sensor is None:
            raise ConfigError("this arm has no force sensor (payload=None)")
        return self.sensor.read_packet(self.time_us)

    def stop_arm(self, reason: str) -> None:
        if self._stopped is None:
            self._stopped = reason
        self.current_A = np.zeros(6)
        self.plant.set_joint_torques(np.zeros(6))
        self.plant.lock_brakes()

    def power_off(self) -> None:
        self.stop_arm("arm power off")

    # -- internals ----------------------------------------------------------------------------
    def _latch_after(self, step: int) -> int:
        """The first plant step at or after the JR3's next cycle boundary after ``step`` (a
        sample is latched there); a cycle shorter than the plant step latches at every step."""
        dt, cycle = self.plant.timestep_us, self.sensor.spec.cycle_us
        return -(-((step * dt // cycle + 1) * cycle) // dt)

    def _check_range(self) -> None:
        q = self.plant.arm_qpos
        for j, (x, (lower, upper)) in enumerate(zip(q.tolist(), self._limits)):
            if x < lower or x > upper:
                self.stop_arm(f"joint {j + 1} at {np.degrees(q[j]):.2f} deg left its range "
                              f"{np.degrees(self._lower[j]):.0f}.."
                              f"{np.degrees(self._upper[j]):.0f} deg")
                raise SafetyStop(self._stopped)
