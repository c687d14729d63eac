"""The Parallel processor (CIMPG2VAX): impedance coefficients from the joint angles, with the
thesis's one-period lag: coefficients computed from q(k) are used from servo tick k + 1 on.

Two modes: :class:`InProcessParallel` (deterministic; the default for simulation) and
:class:`ProcessParallel`, a separate OS process exchanging 2 numbers in and 14 out through
shared memory, as the thesis's MicroVax did.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from contextlib import suppress

import numpy as np

from forcer.control.impedance import ImpedanceCoefficients, ImpedanceGains, impedance_coefficients
from forcer.coordinator.state import ParallelState
from forcer.errors import SafetyStop

__all__ = ["InProcessParallel", "ParallelProcessor", "ProcessParallel", "RecordingParallel"]


class ParallelProcessor(ABC):
    """What the Servo processor asks of a coefficient processor (CIMPG2VAX): 2 numbers in
    (q2, q3 at tick k), 14 out (IJM, IJMBJ, the force term, S), usable from tick k + 1."""

    @abstractmethod
    def prime(self, servo_index: int, q23) -> None:
        """Coefficients before GO (from the start pose), usable from ``servo_index`` on."""

    @abstractmethod
    def post(self, servo_index: int, q23) -> None:
        """The servo hands over q(k); the answer is usable from k + 1."""

    @abstractmethod
    def coefficients(self, servo_index: int) -> tuple[ImpedanceCoefficients, int]:
        """The newest coefficients usable at this tick, and their age in servo periods."""

    @abstractmethod
    def close(self) -> None:
        """Release what the processor holds (a process, shared memory)."""


def _coefficients(state: ParallelState, ready: bool) -> ImpedanceCoefficients:
    v = state.ready_coefficients if ready else state.pending_coefficients
    q23 = state.ready_q23 if ready else state.pending_q23
    return ImpedanceCoefficients(
        np.array(q23),
        v[0:4].reshape(2, 2),
        v[4:8].reshape(2, 2),
        v[8:12].reshape(2, 2),
        v[12:14].copy(),
    )


class InProcessParallel(ParallelProcessor):
    """Computes coefficients when posted q(k) and serves them from tick k + 1.

    Args:
        planar: the controller model's links 2-3 closed forms.
        gains: the target impedance.
        force_term: "hogan", "thesis", "positive" or "passive".
        model: "exact" or "thesis" inertia and gravity.

    Attributes:
        state: the coefficients usable now and those posted (a
            :class:`~forcer.coordinator.state.ParallelState`; the compiled servo loop carries
            it on with the exact model, computing the 14 numbers as :meth:`compute` does).
    """

    def __init__(
        self, planar, gains: ImpedanceGains, force_term: str = "hogan", model: str = "exact"
    ) -> None:
        self.planar, self.gains, self.force_term, self.model = planar, gains, force_term, model
        self.state = ParallelState()
        self._served: tuple = (None, None)  # (ready tick, the coefficients served for it)

    def compute(self, q23) -> ImpedanceCoefficients:
        return impedance_coefficients(self.planar, q23, self.gains, self.force_term, self.model)

    def prime(self, servo_index: int, q23) -> None:
        given = self.compute(q23)
        self.state = ParallelState(True, servo_index - 1, given.as_vector(), given.q23)
        self._served = (servo_index - 1, given)

    def post(self, servo_index: int, q23) -> None:
        given, s = self.compute(q23), self.state
        s.has_pending, s.pending_tick = True, servo_index
        s.pending_coefficients, s.pending_q23 = given.as_vector(), given.q23

    def coefficients(self, servo_index: int) -> tuple[ImpedanceCoefficients, int]:
        s = self.state
        if s.has_pending and s.pending_tick < servo_index:
            s.has_ready, s.ready_tick = True, s.pending_tick
            s.ready_coefficients, s.ready_q23 = s.pending_coefficients, s.pending_q23
            s.has_pending = False
        if not s.has_ready:
            raise SafetyStop("the Parallel processor has no coefficients: prime() was not called")
        if self._served[0] != s.ready_tick or self._served[1] is None:
            self._served = (s.ready_tick, _coefficients(s, ready=True))
        return self._served[1], servo_index - s.ready_tick

    def close(self) -> None:
        """Nothing to release in-process."""

    def loop_state(self) -> ParallelState | None:
        """The state as a compiled servo loop may carry it on, computing the coefficients as
        this processor does (on the exact model), or None (the printed model: only this
        processor computes it). Every other processor (a process, a fault injector, a
        recorder) answers through the interface only."""
        return self.state if self.model == "exact" else None

    def load_loop_state(self, state: ParallelState) -> None:
        """Take back the state a compiled loop carried on (after :meth:`loop_state`)."""
        self.state, self._served = state, (None, None)


def _worker(shm_name: str, spec: dict, parent_pid: int) -> None:
    """The coefficient process: wait for q, compute the 14 numbers, hand them back.

    The handshake is lock-free, through the shared buffer only (no locks a killed process
    could leave held): slot 0 is the request tick, written after q; slot 3 the answer's tick,
    written after the coefficients; slot 19 asks the process to quit. If the servo's process
    dies without asking (SIGKILL), the worker notices within ``_PARENT_CHECK_S``, removes the
    shared memory the parent can no longer remove, and exits.
    """
    import os
    import time
    from multiprocessing import shared_memory

    from forcer.model.puma560 import Puma560

    arm = Puma560.from_file(spec["parameters"], payload=spec["payload"])
    planar = arm.planar(spec["margin_deg"])
    gains = ImpedanceGains(K=spec["K"], B=spec["B"], M=spec["M"])
    shm = shared_memory.SharedMemory(name=shm_name)
    buffer = np.ndarray((_SLOTS,), dtype=np.float64, buffer=shm.buf)
    last = np.nan  # answer whatever is waiting, even a request made before we started
    orphaned = False
    next_check = time.monotonic() + _PARENT_CHECK_S
    try:
        while buffer[19] == 0.0:
            tick = buffer[0]
            if tick == last or np.isnan(tick):
                time.sleep(20e-6)
                if time.monotonic() > next_check:
                    next_check = time.monotonic() + _PARENT_CHECK_S
                    if os.getppid() != parent_pid:  # re-parented: the servo is gone
                        orphaned = True
                        break
                continue
            last = tick
            q23 = buffer[1:3].copy()
            try:
                c = impedance_coefficients(planar, q23, gains, spec["force_term"], spec["model"])
                buffer[4:18] = c.as_vector()
                buffer[18] = 0.0
            except Exception:  # near a singularity: report, the servo decides
                buffer[18] = 1.0
            buffer[3] = tick
    finally:
        del buffer
        shm.close()
        if orphaned:
            with suppress(FileNotFoundError):
                shm.unlink()


_SLOTS = 20  # tick in, q2, q3, tick out, 14 coefficients, error flag, quit flag
_PARENT_CHECK_S = 0.2


class ProcessParallel(ParallelProcessor):
    """The Parallel processor as a separate OS process, as the MicroVax was: 2 numbers in,
    14 out, through shared memory.

    In simulated time it runs lock-step: the servo posts q(k); before tick k + 1 uses
    coefficients it waits (up to ``timeout_s`` of wall time) for the answer. A late or dead
    process leaves the old coefficients in place, so their age grows and the servo's
    stale-coefficient check stops the arm; after one answer that did not come in time the
    servo only looks for the next ones without waiting, so a stopped process costs one
    ``timeout_s``. Results are bit-identical to
    :class:`InProcessParallel`.
    """

    def __init__(
        self,
        arm,
        gains: ImpedanceGains,
        force_term: str = "hogan",
        model: str = "exact",
        singularity_margin_deg: float = 2.0,
        timeout_s: float = 0.5,
        lockstep: bool = True,
    ) -> None:
        import multiprocessing as mp
        import os
        from multiprocessing import shared_memory

        self.planar = arm.planar(singularity_margin_deg)
        self.gains, self.force_term, self.model = gains, force_term, model
        self.timeout_s = timeout_s
        self.lockstep = lockstep
        self._shm = shared_memory.SharedMemory(create=True, size=_SLOTS * 8)
        self._buffer = np.ndarray((_SLOTS,), dtype=np.float64, buffer=self._shm.buf)
        self._buffer[:] = np.nan
        self._buffer[19] = 0.0
        spec = {
            "parameters": arm.parameters.source,
            "payload": arm.payload,
            "margin_deg": singularity_margin_deg,
            "K": gains.K.tolist(),
            "B": gains.B.tolist(),
            "M": gains.M.tolist(),
            "force_term": force_term,
            "model": model,
        }
        self.process = mp.get_context("spawn").Process(
            target=_worker,
            args=(self._shm.name, spec, os.getpid()),
            daemon=True,
            name="forcer-parallel",
        )
        self.process.start()
        self._ready: tuple[int, ImpedanceCoefficients] | None = None
        self._pending: int | None = None
        self._late = False  # the last answer did not come in time

    def _send(self, servo_index: int, q23) -> None:
        self._buffer[1:3] = q23
        self._buffer[0] = servo_index  # last: the tick is the flag

    def _collect(self, servo_index: int, timeout_s: float) -> bool:
        import time

        deadline = time.perf_counter() + timeout_s
        while self._buffer[3] != servo_index:
            if not self.process.is_alive() or time.perf_counter() > deadline:
                return False
            time.sleep(20e-6)
        if self._buffer[18] != 0.0:
            return False
        v = self._buffer[4:18].copy()
        q23 = self._buffer[1:3].copy()
        self._ready = (
            servo_index,
            ImpedanceCoefficients(
                q23, v[0:4].reshape(2, 2), v[4:8].reshape(2, 2), v[8:12].reshape(2, 2), v[12:14]
            ),
        )
        return True

    def prime(self, servo_index: int, q23) -> None:
        """Coefficients before GO, usable from ``servo_index`` on (waits for the process to
        start, up to 60 s)."""
        self._send(servo_index - 1, q23)
        if not self._collect(servo_index - 1, 60.0):
            raise SafetyStop("the Parallel processor did not answer before GO")
        self._pending = None

    def post(self, servo_index: int, q23) -> None:
        """The servo hands over q(k); the answer is collected before tick k + 1 (lock-step),
        or whenever it has arrived (free-running; a post while one is outstanding is skipped,
        as a busy processor would)."""
        if not self.lockstep and self._pending is not None:
            return
        self._send(servo_index, q23)
        self._pending = servo_index

    def coefficients(self, servo_index: int) -> tuple[ImpedanceCoefficients, int]:
        """Lock-step: wait for the answer to the last post. Free-running (``lockstep=False``,
        what a wall-clock runner uses): take it only if it has already arrived, else keep the
        older coefficients; the returned age says how old they are."""
        if self._pending is not None and self._pending < servo_index:
            if self.lockstep:  # after one answer that did not come, only look
                self._late = not self._collect(self._pending, 0.0 if self._late else self.timeout_s)
                self._pending = None
            elif self._buffer[3] == self._pending:
                self._collect(self._pending, 0.0)
                self._pending = None
        assert self._ready is not None, "prime() comes first"
        computed_at, coefficients = self._ready
        return coefficients, servo_index - computed_at

    def close(self) -> None:
        """Stop the process (a process that does not quit within 0.5 s, stopped or hung, is
        killed) and free the shared memory."""
        self._buffer[19] = 1.0
        self.process.join(timeout=0.5)
        if self.process.is_alive():
            self.process.kill()
            self.process.join(timeout=2.0)
        del self._buffer
        self._shm.close()
        with suppress(FileNotFoundError):  # the worker removed it (it thought us gone)
            self._shm.unlink()


class RecordingParallel(ParallelProcessor):
    """``parallel`` with every answer kept: ``answers`` holds (servo tick, the 14
    coefficients in CIMPG2VAX order, their age) for each ``coefficients`` call."""

    def __init__(self, parallel: ParallelProcessor) -> None:
        self.parallel = parallel
        self.answers: list = []

    def prime(self, servo_index: int, q23) -> None:
        self.parallel.prime(servo_index, q23)

    def post(self, servo_index: int, q23) -> None:
        self.parallel.post(servo_index, q23)

    def coefficients(self, servo_index: int):
        coefficients, age = self.parallel.coefficients(servo_index)
        self.answers.append((servo_index, coefficients.as_vector(), age))
        return coefficients, age

    def close(self) -> None:
        self.parallel.close()
