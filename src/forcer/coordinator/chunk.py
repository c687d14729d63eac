"""The closed loop in C++: ``forcer._core.run_chunk`` (cpp/coordinator/chunk.cpp) runs whole
servo cycles on an arm whose devices are compiled (``ArmInterface.compiled_arm``: the
simulated arm's encoders, amplifiers, JR3 and plant stepping, the same code the Python arm
calls), with the compiled cycle, the in-process Parallel processor (exact model) and the
frozen-encoder check, writing each cycle's row into the streaming history's preallocated
chunk.

:class:`ChunkLoop` flushes the history, reports progress and checks the stop request between
chunks (at every history flush and progress tick). A cycle the C++ loop cannot close, a stop
or a sensor timeout, is handed back untouched (``yield``) and runs on the per-cycle path,
which raises the stop in its own words; a stop inside an interrupt (joint range, an unstable
plant, a non-finite wrench) is raised by the arm (``CompiledArm.raise_end``).
"""

from __future__ import annotations

import numpy as np

from forcer.control.impedance import FORCE_TERMS, ImpedanceCoefficients
from forcer.coordinator.parallel import InProcessParallel
from forcer.errors import SafetyStop

__all__ = ["ChunkLoop"]

_RING = 64                       # force reads kept per chunk (the fault report keeps 50)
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
        arm = hw.compiled_arm()
        if arm is None or hw.stopped is not None:
            return None
        if servo.config.law == "simplified" and not (
                _plain(parallel, InProcessParallel, _PARALLEL_CALLS) and parallel.model == "exact"
                and _planar_numbers(parallel.planar) == _planar_numbers(servo.planar)):
            return None
        kept = getattr(servo, "_chunk_loop", None)
        if kept is not None and kept.parts == (hw, parallel, servo.history, core):
            return kept
        servo._chunk_loop = cls(compiled_core(), core, servo, arm)
        return servo._chunk_loop

    def __init__(self, core_module, core, servo, arm) -> None:
        self.module, self.core, self.arm = core_module, core, arm
        self.parts = (servo.hw, servo.parallel, servo.history, core)
        clock, history = servo._clock, servo.history
        ch = core_module.Chunk()
        ch.servo_us = clock.servo_us
        ch.interrupts_per_servo = clock.interrupts_per_servo
        ch.parallel_every = clock.parallel_servo_periods
        ch.force_every = clock.force_servo_periods
        ch.progress_every = servo._progress_every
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
        ch = self.chunk
        ch.tick, ch.q_hold_rad = servo.tick, q_hold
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
        ch = self.chunk
        servo.tick = ch.tick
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
        self._load(servo, q_hold)
        done, end, interrupt_end = 0, "done", 0
        try:
            while done < n_cycles:
                rows, fill = history.rows_buffer()
                cycles, written, code, interrupt_end, reads, allocations = self.module.run_chunk(
                    self.core, ch, self.arm.device, n_cycles - done, rows, fill,
                    self.ring_ticks, self.ring_words)
                self.allocations += allocations
                self.cycles += cycles
                done += cycles
                servo.tick = ch.tick
                self._note_reads(servo, reads)
                history.wrote(written, self.derives)
                end = self.module.CHUNK_ENDS[code]      # cpp/coordinator/servo_core.hpp
                if end == "interrupted":
                    break
                if end == "yield":
                    self.yields += 1
                    break
                servo.stop_request.check()
                if servo.progress is not None and ch.tick % ch.progress_every == 0:
                    servo.progress(servo._clock.time_s(ch.tick))
        finally:
            self._store(servo)
        if end == "interrupted":          # the arm raises it, in its words
            self.arm.raise_end(interrupt_end)
            raise SafetyStop(f"the compiled loop stopped inside an interrupt ({interrupt_end}) "
                             "where the arm does not: the backends disagree")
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


def _coefficients(vector, q23) -> ImpedanceCoefficients:
    v = np.array(vector, dtype=float)
    return ImpedanceCoefficients(np.array(q23, dtype=float), v[0:4].reshape(2, 2),
                                 v[4:8].reshape(2, 2), v[8:12].reshape(2, 2), v[12:14].copy())
