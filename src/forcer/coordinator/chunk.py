"""The closed loop in C++: ``forcer._core.run_chunk`` (cpp/chunk.cpp) runs whole servo cycles
on the plain simulated arm, stepping the MuJoCo plant's own mjModel/mjData through MuJoCo's C
API, with the arm's per-interrupt devices (encoders, amplifiers, the JR3's conversion and
packet on its cycle), the compiled 2-DOF cycle, the in-process Parallel processor (exact
model) and the frozen-encoder check, writing each cycle's row into the streaming history's
preallocated chunk.

:class:`ChunkLoop` carries the state of the Python objects (the arm, its sensor, the Parallel
processor, the servo's frozen-encoder counts) into the chunk and back, flushes the history,
reports progress and checks the stop request between chunks (at every history flush and
progress tick). A cycle the C++ loop cannot close, a stop or a sensor timeout, is handed back
untouched (``yield``) and runs on the per-cycle path, which raises the stop in its own words;
a stop inside an interrupt (joint range, an unstable plant, a non-finite wrench) is raised by
repeating the Python call that raises it.

Used by :meth:`ServoProcessor._run_compiled <forcer.coordinator.servo.ServoProcessor>` when
the hardware is a :class:`~forcer.hardware.sim.arm.SimulatedArm` itself (not wrapped: a
fault injector or a recorder sees every call; none of its, its plant's or its sensor's
methods replaced on the instance) and the Parallel processor is an
:class:`~forcer.coordinator.parallel.InProcessParallel` on the exact model (or none is used,
under the full law); the friction observer keeps the per-cycle path.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from forcer.control.impedance import FORCE_TERMS, ImpedanceCoefficients
from forcer.coordinator.parallel import InProcessParallel
from forcer.errors import SafetyStop
from forcer.hardware.sim.arm import SimulatedArm
from forcer.hardware.sim.plant import MUJOCO_WARNINGS, MujocoPlant
from forcer.sensing.jr3 import JR3Sensor

__all__ = ["ChunkLoop"]

_RING = 64                       # force reads kept per chunk (the fault report keeps 50)
_NO_NORMALS = np.zeros((0, 6))
_bound = False


def _bind(core_module) -> None:
    """Point the core at mj_step of the MuJoCo library the mujoco module has loaded."""
    global _bound
    if not _bound:
        import mujoco        # after forcer.hardware.sim, which picks MuJoCo's GL backend

        folder = Path(mujoco.__file__).parent
        library = sorted(folder.glob("libmujoco.so*")) or sorted(
            folder.parent.glob("mujoco*/libmujoco.so*"))
        if not library:
            raise SafetyStop(f"no libmujoco.so beside {mujoco.__file__}")
        core_module.bind_mujoco(str(library[0]))
        _bound = True


# what the C++ loop does in place of these objects' methods: one replaced on an instance
# (a test's fault, a probe) keeps the per-cycle path, which calls it
_ARM_CALLS = ("read_encoders", "write_currents", "read_force_packet", "wait_for_interrupt",
              "stop_arm", "_check_range", "_latch_after")
_PLANT_CALLS = ("step", "set_joint_torques", "ft_wrench_So_S")
_SENSOR_CALLS = ("update", "read_packet", "_convert", "_promote")
_PARALLEL_CALLS = ("coefficients", "post", "compute")


def _plain(thing, kind, calls) -> bool:
    """``thing`` is a ``kind`` itself (no subclass) with none of ``calls`` replaced."""
    return type(thing) is kind and not any(name in vars(thing) for name in calls)


def _planar_numbers(planar) -> tuple:
    return tuple(getattr(planar, name) for name in (
        "a2", "a3", "d64", "g", "m2", "x2c", "y2c", "I2_axis", "armature2", "m3", "x3c", "z3c",
        "I3_axis", "armature3"))


class ChunkLoop:
    """The chunked closed loop of one servo on its simulated arm (see the module)."""

    @classmethod
    def for_servo(cls, servo, core):
        """A ChunkLoop for ``servo`` (a ServoProcessor on the compiled backend), or None if its
        arm or Parallel processor needs the per-cycle path. Made once and kept on the servo
        while its arm, Parallel processor, history and core stay the same (a task drives
        the servo in short chunks)."""
        from forcer.backend import compiled_core

        hw, parallel = servo.hw, servo.parallel
        if not (_plain(hw, SimulatedArm, _ARM_CALLS) and _plain(hw.plant, MujocoPlant, _PLANT_CALLS)
                and (hw.sensor is None or (_plain(hw.sensor, JR3Sensor, _SENSOR_CALLS)
                                           # the arm latches on its spec's cycle
                                           and hw.sensor.spec.cycle_us == hw.sensor._cycle_us))
                and hw.stopped is None):
            return None
        if servo.config.law == "simplified" and not (
                _plain(parallel, InProcessParallel, _PARALLEL_CALLS) and parallel.model == "exact"
                and _planar_numbers(parallel.planar) == _planar_numbers(servo.planar)):
            return None
        kept = getattr(servo, "_chunk_loop", None)
        if kept is not None and kept.parts == (hw, parallel, servo.history, core):
            return kept
        servo._chunk_loop = cls(compiled_core(), core, servo)
        return servo._chunk_loop

    def __init__(self, core_module, core, servo) -> None:
        _bind(core_module)
        self.module, self.core = core_module, core
        self.parts = (servo.hw, servo.parallel, servo.history, core)
        hw, clock, history = servo.hw, servo._clock, servo.history
        ch = core_module.Chunk()
        ch.servo_us = clock.servo_us
        ch.interrupts_per_servo = clock.interrupts_per_servo
        ch.parallel_every = clock.parallel_servo_periods
        ch.force_every = clock.force_servo_periods
        ch.progress_every = servo._progress_every
        ch.model, ch.data = hw.plant.model._address, hw.plant.data._address
        d = ch.devices
        d.interrupt_steps, d.timestep_us = hw._interrupt_steps, hw.plant.timestep_us
        d.encoder_offsets_rad = hw.encoder_offsets_rad
        d.counts_per_rad = hw._counts_per_rad
        d.encoder_resolution_rad = hw.encoder_resolution_rad
        d.current_limit_A, d.torque_per_A = hw._current_limit, hw._torque_per_A
        d.plant_limits_rad = np.column_stack([hw._lower, hw._upper])
        sensor = hw.sensor
        d.has_sensor = sensor is not None
        if sensor is not None:
            d.ft_address = np.arange(hw.plant.model.nsensordata)[hw.plant._ft_slice].astype(
                np.int32)
            d.cycle_us = sensor._cycle_us
            d.counts_per_unit = np.array(sensor._counts_per_unit)
            d.lowpass_weight = hw._lowpass_weight or 0.0
        if servo.config.law == "simplified":
            p, parallel = ch.parallel, servo.parallel
            p.M_kg, p.B_N_s_per_m = parallel.gains.M, parallel.gains.B
            p.force_term = FORCE_TERMS.index(parallel.force_term)
            p.singularity_margin_rad = parallel.planar.singularity_margin_rad
        f = ch.frozen
        f.every, f.window_s = servo._frozen_every, servo._frozen_window_s
        f.torque_limit_Nm = np.asarray(servo._frozen_torque, dtype=float)
        c, slices = ch.columns, history._slices
        for name, field in (("t", "t"), ("phase", "phase"), ("q", "q"), ("qd", "qd"),
                            ("x_2dof", "x_2dof"), ("x0", "x0"), ("F_int", "F_int"),
                            ("tau", "tau"), ("current", "current"),
                            ("coefficient_age", "age"), ("set_point", "set_point"),
                            ("sensor_missed", "missed"), ("pose_error_W", "pose_error")):
            setattr(c, field, slices[name].start)
        c.width = history.width
        # the tool tip, derived from q, filled here as the history's flush would fill it
        derived = [name for name, channel in history.channels.items() if channel.derived_from]
        self.derives = derived == ["tip"] and \
            history.derive_function("tip") == servo.model.tool_tip_positions
        if self.derives:
            c.tip = slices["tip"].start
            p = servo.model.parameters
            ch.dh.a_m, ch.dh.d_m, ch.dh.alpha_rad = p.a_m, p.d_m, p.alpha_rad
            ch.dh.tool_length_m = servo.model.tool_length_m
        self.chunk = ch
        self.ring_ticks = np.zeros(_RING, dtype=np.int64)
        self.ring_words = np.zeros((_RING, 11), dtype=np.uint16)
        self.allocations = 0           # heap allocations made inside run_chunk so far
        self.cycles = 0                # servo cycles it has run
        self.yields = 0                # cycles it handed to the per-cycle path

    # -- the Python objects' state, into the chunk and back -----------------------------
    def _load(self, servo, q_hold) -> None:
        ch, hw = self.chunk, servo.hw
        ch.tick, ch.q_hold_rad = servo.tick, q_hold
        d = ch.devices
        d.steps, d.latch_step, d.interrupts = hw._steps, hw._latch_step, hw._interrupts
        d.current_A = hw.current_A
        sensor = hw.sensor
        if sensor is not None:
            defects = sensor.defects
            d.gain, d.bias, d.noise_std = defects.gain, defects.bias, defects.noise_std
            d.noisy, d.ideal = sensor._noisy, bool(sensor._ideal)
            d.converting = sensor._converting is not None
            if d.converting:
                d.converting_words = np.array(sensor._converting, dtype=np.uint16)
            d.finished = sensor._finished is not None
            if d.finished:
                d.finished_words = np.array(sensor._finished, dtype=np.uint16)
            d.converting_index, d.finished_index = (sensor._converting_index,
                                                    sensor._finished_index)
            d.read_index = sensor._read_index
            if d.lowpass_weight:
                d.lowpassed = sensor.lowpassed_So_S
        if servo.config.law == "simplified":
            p, parallel = ch.parallel, servo.parallel
            p.ready = parallel._ready is not None
            if p.ready:
                p.ready_tick, given = parallel._ready
                p.ready_c, p.ready_q23 = given.as_vector(), given.q23
            p.pending = parallel._pending is not None
            if p.pending:
                p.pending_tick, given = parallel._pending
                p.pending_c, p.pending_q23 = given.as_vector(), given.q23
        f = ch.frozen
        f.q, f.count = np.array(servo._frozen_q), np.array(servo._frozen_count, dtype=np.int32)

    def _store(self, servo) -> None:
        ch, hw = self.chunk, servo.hw
        servo.tick = ch.tick
        d = ch.devices
        hw._steps, hw._latch_step, hw._interrupts = d.steps, d.latch_step, d.interrupts
        hw.current_A = d.current_A.copy()
        sensor = hw.sensor
        if sensor is not None:
            sensor._converting = d.converting_words.tolist() if d.converting else None
            sensor._finished = d.finished_words.tolist() if d.finished else None
            sensor._converting_index, sensor._finished_index = (d.converting_index,
                                                                d.finished_index)
            sensor._read_index = d.read_index
            if d.lowpass_weight:
                sensor.lowpassed_So_S = d.lowpassed.copy()
        if servo.config.law == "simplified":
            p, parallel = ch.parallel, servo.parallel
            parallel._ready = (p.ready_tick, _coefficients(p.ready_c, p.ready_q23)) \
                if p.ready else None
            parallel._pending = (p.pending_tick, _coefficients(p.pending_c, p.pending_q23)) \
                if p.pending else None
        f = ch.frozen
        servo._frozen_q, servo._frozen_count = f.q.tolist(), f.count.tolist()
        state = self.core.state
        servo.F_int, servo.missed = state.F_int.copy(), state.missed
        servo._tau_sent = self.core.out.tau_Nm.copy()

    # -- the loop -----------------------------------------------------------------------
    def run(self, servo, n_cycles: int, q_hold) -> int:
        """Up to ``n_cycles`` servo cycles in C++; returns how many ran (fewer: the next one
        is for the per-cycle path)."""
        ch, history = self.chunk, servo.history
        sensor = servo.hw.sensor
        noisy = sensor is not None and sensor._noisy
        latches_per_cycle = (ch.interrupts_per_servo * ch.devices.interrupt_steps
                             * ch.devices.timestep_us / ch.devices.cycle_us) if noisy else 0
        self._load(servo, q_hold)
        self._warnings = MUJOCO_WARNINGS.count
        done, end = 0, "done"
        try:
            while done < n_cycles:
                rows, fill = history.rows_buffer()
                normals, rng_state = _NO_NORMALS, None
                if noisy:       # the JR3's noise, drawn ahead and given back unused
                    cycles = min(n_cycles - done, len(rows) - fill)
                    rng_state = sensor.rng.bit_generator.state
                    normals = sensor.rng.standard_normal(
                        (int(cycles * latches_per_cycle) + 2, 6))
                cycles, written, code, used, reads, allocations = self.module.run_chunk(
                    self.core, ch, n_cycles - done, rows, fill, normals, self.ring_ticks,
                    self.ring_words)
                self.allocations += allocations
                self.cycles += cycles
                if rng_state is not None:
                    sensor.rng.bit_generator.state = rng_state
                    sensor.rng.standard_normal((used, 6))
                done += cycles
                servo.tick = ch.tick
                self._note_reads(servo, reads)
                history.wrote(written, self.derives)
                end = self.module.CHUNK_ENDS[code]      # cpp/servo_core.hpp's ChunkEnd
                if end in ("range", "unstable", "bad wrench"):
                    break
                if end == "yield":
                    self.yields += 1
                    break
                servo.stop_request.check()
                if servo.progress is not None and ch.tick % ch.progress_every == 0:
                    servo.progress(servo._clock.time_s(ch.tick))
        finally:
            self._store(servo)
        if end in ("range", "unstable", "bad wrench"):
            self._raise_plant_stop(servo, end)
        return done

    def _note_reads(self, servo, reads: int) -> None:
        """The chunk's last force reads into the servo's fault-report ring (all fresh)."""
        first = max(0, reads - min(_RING, servo.packets.maxlen))
        if first == reads:
            return
        ticks, words = self.ring_ticks.tolist(), self.ring_words.copy()
        for i in range(first, reads):
            k = i % _RING
            servo.packets.append((ticks[k], words[k], None))

    def _raise_plant_stop(self, servo, end: str) -> None:
        """Raise what the Python arm raises where the chunk stopped inside an interrupt:
        repeat the call that raises it (the range check, the sensor update), or report
        MuJoCo's warning as the plant's step does."""
        hw = servo.hw
        if end == "range":
            hw._check_range()
        elif end == "bad wrench":
            hw.sensor.update(hw.time_us, hw.plant.ft_wrench_So_S())
        elif MUJOCO_WARNINGS.count != self._warnings:
            stop = MujocoPlant.unstable()
            hw.stop_arm(str(stop))
            raise stop
        raise SafetyStop(f"the compiled loop stopped on '{end}' where the simulated arm does "
                         "not: the backends disagree")


def _coefficients(vector, q23) -> ImpedanceCoefficients:
    v = np.array(vector, dtype=float)
    return ImpedanceCoefficients(np.array(q23, dtype=float), v[0:4].reshape(2, 2),
                                 v[4:8].reshape(2, 2), v[8:12].reshape(2, 2), v[12:14].copy())
