"""Fault injection for the simulated hardware: a scenario's ``[[faults]]`` entries turned into
faults of the sensor, the encoders, the amplifiers, the Parallel processor and the plant,
each switched on at a simulated time for a while (or to the end).

A fault sits between the coordinator and the healthy device: :class:`FaultyArm` wraps an arm
(sensor packets, encoder readings, currents, plant state) and :class:`FaultyParallel` wraps the
coefficient processor. The coordinator cannot tell them from real faults; docs/reliability.md
lists, for every kind, how it is detected and what the coordinator does.

Each entry::

    [[faults]]
    kind = "encoder-jump"     # one of FAULT_KINDS
    start_s = 0.5             # simulated time it begins (the whole run's clock)
    duration_s = 0.0          # how long it lasts; 0: to the end of the run
    size = 20.0               # what the kind says (its unit in FAULT_KINDS); default per kind
    channel = 2               # joint (1-6) or sensor axis (1-6: Fx..Mz), for kinds with one
"""

from __future__ import annotations

import math
import os
import signal
from collections import deque
from contextlib import suppress
from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from forcer.errors import ConfigError, SensorFault, SensorTimeout
from forcer.hardware.interface import ArmWrapper
from forcer.sensing.jr3 import COUNT_MAX, COUNT_MIN, decode_packet, encode_packet

if TYPE_CHECKING:
    from forcer.control.impedance import ImpedanceCoefficients
    from forcer.hardware.sim.arm import SimulatedArm

__all__ = ["FAULT_KINDS", "Fault", "FaultKind", "FaultyArm", "FaultyParallel", "parse_faults"]


@dataclass(frozen=True)
class FaultKind:
    """What a fault kind does, what its ``size`` means and whether it takes a ``channel``."""

    name: str
    device: str  # sensor | encoder | amplifier | parallel | plant
    description: str
    size_unit: str = ""  # "" : the kind takes no size
    size_range: tuple = (0.0, 0.0)
    default_size: float = 0.0
    channel: str | None = None  # "joint", "axis" or None


FAULT_KINDS = {
    k.name: k
    for k in (
        FaultKind(
            "packet-drop",
            "sensor",
            "force-sensor reads lost (a timeout); size 1 loses "
            "every read, 0.5 every other one, 0.75 three of four",
            "share of reads",
            (0.0, 1.0),
            1.0,
        ),
        FaultKind(
            "packet-delay",
            "sensor",
            "each read returns the packet from `size` reads "
            "earlier (a DMA buffer that fell behind)",
            "reads",
            (1, 50),
            2,
        ),
        FaultKind("corrupt-header", "sensor", "the packet's header word is wrong"),
        FaultKind("corrupt-trailer", "sensor", "the packet's trailer word is wrong"),
        FaultKind("corrupt-checksum", "sensor", "the packet's checksum word is wrong"),
        FaultKind(
            "swap-words",
            "sensor",
            "the count words of axis `channel` and the next axis arrive swapped",
            channel="axis",
        ),
        FaultKind(
            "sensor-stuck", "sensor", "the same packet again and again, sequence number included"
        ),
        FaultKind(
            "sensor-spike",
            "sensor",
            "`size` added to axis `channel` (N or N m)",
            "N or N m",
            (-1e4, 1e4),
            60.0,
            "axis",
        ),
        FaultKind(
            "sensor-saturate",
            "sensor",
            "axis `channel` at its 12-bit rail with the "
            "saturation flag (the sign of `size` picks the rail)",
            "sign",
            (-1, 1),
            1,
            "axis",
        ),
        FaultKind(
            "sensor-rail",
            "sensor",
            "axis `channel` at -2047 counts without the saturation flag",
            channel="axis",
        ),
        FaultKind(
            "bias-step",
            "sensor",
            "a bias of `size` appears on axis `channel` (N or N m)",
            "N or N m",
            (-1e3, 1e3),
            3.0,
            "axis",
        ),
        FaultKind(
            "encoder-jump",
            "encoder",
            "joint `channel`'s reading jumps by `size` and stays off by it (a miscount)",
            "deg",
            (-360.0, 360.0),
            20.0,
            "joint",
        ),
        FaultKind("encoder-stuck", "encoder", "joint `channel`'s reading freezes", channel="joint"),
        FaultKind(
            "encoder-noise",
            "encoder",
            "Gaussian noise of standard deviation `size` on joint `channel`'s reading",
            "deg",
            (0.0, 10.0),
            0.05,
            "joint",
        ),
        FaultKind(
            "current-limit",
            "amplifier",
            "joint `channel`'s amplifier gives at most `size`",
            "A",
            (0.0, 20.0),
            0.5,
            "joint",
        ),
        FaultKind(
            "parallel-late",
            "parallel",
            "the coefficients in use are `size` Parallel periods older than they should be",
            "Parallel periods",
            (1, 1000),
            1,
        ),
        FaultKind(
            "parallel-stop",
            "parallel",
            "the Parallel processor's OS process is stopped "
            "(SIGSTOP; SIGCONT at the end); needs parallel_mode = 'process'",
        ),
        FaultKind(
            "parallel-kill",
            "parallel",
            "the Parallel processor's OS process is killed "
            "(SIGKILL); needs parallel_mode = 'process'",
        ),
        FaultKind(
            "plant-nan",
            "plant",
            "the plant's joint `channel` angle becomes NaN (MuJoCo warns and resets)",
            channel="joint",
        ),
        FaultKind(
            "plant-reset",
            "plant",
            "the plant's state is reset to all joints at zero without a warning",
        ),
    )
}


@dataclass(frozen=True)
class Fault:
    """One injected fault: its kind, when it begins and ends (integer microseconds of
    simulated time; ``end_us`` None: to the end), its size and its channel (0-based)."""

    kind: str
    start_us: int
    end_us: int | None
    size: float
    channel: int | None

    def active(self, time_us: int) -> bool:
        return self.start_us <= time_us and (self.end_us is None or time_us < self.end_us)

    def as_dict(self) -> dict:
        """As config records and fault reports hold it (seconds, 1-based channel)."""
        kind = FAULT_KINDS[self.kind]
        return {
            "kind": self.kind,
            "start_s": self.start_us / 1e6,
            "duration_s": 0.0 if self.end_us is None else (self.end_us - self.start_us) / 1e6,
            "size": self.size if kind.size_unit else None,
            "unit": kind.size_unit or None,
            "channel": None if self.channel is None else self.channel + 1,
        }


def parse_faults(tables) -> tuple[Fault, ...]:
    """Validate a scenario's ``[[faults]]`` entries (:class:`~forcer.config.TomlTable` s)
    into Faults; ConfigError names the entry, the key and what is allowed."""
    faults = []
    for t in tables:
        name = t.string("kind")
        if name not in FAULT_KINDS:
            raise t.error(
                "kind", f"{name!r} is not a fault kind; allowed: {', '.join(FAULT_KINDS)}"
            )
        kind = FAULT_KINDS[name]
        start = t.number("start_s", low=0.0, high=3600.0)
        duration = t.number("duration_s", low=0.0, high=3600.0, default=0.0)
        if kind.size_unit:
            low, high = kind.size_range
            size = t.number(
                "size", low=low, high=high, default=kind.default_size, low_open=(low == 0.0)
            )
            if isinstance(low, int) and size != round(size):
                raise t.error("size", f"{size:g} must be a whole number of {kind.size_unit}")
        elif t.has("size"):
            raise t.error("size", f"{name} takes no size")
        else:
            size = 0.0
        channel = None
        if kind.channel is not None:
            channel = t.integer("channel", low=1, high=6) - 1
        elif t.has("channel"):
            raise t.error("channel", f"{name} takes no channel")
        t.finish()
        if 0 < duration < 1e-6:
            raise t.error(
                "duration_s",
                f"{duration:g} s is shorter than a microsecond; allowed: "
                "0 (to the end of the run) or at least 1e-06 s",
            )
        start_us = round(start * 1e6)
        faults.append(
            Fault(
                name,
                start_us,
                None if duration == 0 else start_us + round(duration * 1e6),
                float(size),
                channel,
            )
        )
    return tuple(faults)


def _of(faults, device: str) -> list[Fault]:
    return [f for f in faults if FAULT_KINDS[f.kind].device == device]


class FaultyArm(ArmWrapper):
    """An arm with faults injected between it and the coordinator.

    Args:
        arm: the healthy simulated arm (its plant is reached for plant faults).
        faults: the faults (see :func:`parse_faults`).
        seed: for the encoder noise.

    Every other attribute is the wrapped arm's (``plant``, ``sensor``, ``current_A``, ...).
    """

    arm: SimulatedArm

    def __init__(self, arm: SimulatedArm, faults, seed: int = 0) -> None:
        super().__init__(arm)
        self.faults = tuple(faults)
        self._sensor = _of(self.faults, "sensor")
        self._encoder = _of(self.faults, "encoder")
        self._amplifier = _of(self.faults, "amplifier")
        self._plant = _of(self.faults, "plant")
        self._rng = np.random.default_rng(seed)
        self._reads: dict[Fault, int] = {}  # reads since the fault began
        self._stuck_packets: dict[Fault, np.ndarray] = {}
        self._stuck_angles: dict[Fault, float] = {}
        self._happened: set[Fault] = set()  # plant faults (each happens once)
        self._recent: deque[np.ndarray] = deque(maxlen=51)  # the last packets read (delays)

    def __getattr__(self, name):  # plant, sensor, current_A, ...
        return getattr(self.arm, name)

    # -- ArmInterface -----------------------------------------------------------------------
    def wait_for_interrupt(self) -> int:
        for fault in self._plant:
            if fault not in self._happened and fault.active(self.arm.time_us):
                self._happened.add(fault)
                plant = self.arm.plant
                if fault.kind == "plant-nan":
                    plant.data.qpos[fault.channel] = math.nan
                else:  # plant-reset
                    mujoco.mj_resetData(plant.model, plant.data)
                    mujoco.mj_forward(plant.model, plant.data)
        return self.arm.wait_for_interrupt()

    def read_encoders(self) -> np.ndarray:
        q = self.arm.read_encoders()
        now = self.arm.time_us
        for fault in self._encoder:
            if not fault.active(now):
                continue
            j = fault.channel
            assert j is not None  # encoder faults take a joint (parse_faults)
            if fault.kind == "encoder-jump":
                q[j] += math.radians(fault.size)
            elif fault.kind == "encoder-stuck":
                q[j] = self._stuck_angles.setdefault(fault, q[j])
            else:  # encoder-noise
                q[j] += math.radians(fault.size) * self._rng.standard_normal()
        return q

    def write_currents(self, current_A) -> None:
        now = self.arm.time_us
        for fault in self._amplifier:
            if fault.active(now):
                current_A = np.array(current_A, dtype=float)
                j = fault.channel
                current_A[j] = min(max(current_A[j], -fault.size), fault.size)
        self.arm.write_currents(current_A)

    def read_force_packet(self) -> np.ndarray:
        now = self.arm.time_us
        active = [f for f in self._sensor if f.active(now)]
        for fault in active:  # losses first: no packet at all
            if fault.kind == "packet-drop":
                i = self._reads[fault] = self._reads.get(fault, -1) + 1
                if math.floor((i + 1) * fault.size) > math.floor(i * fault.size):
                    raise SensorTimeout(
                        f"injected fault: packet-drop (read {i + 1} since "
                        f"t = {fault.start_us * 1e-6:g} s)"
                    )
        packet = self.arm.read_force_packet()
        self._recent.append(packet)
        for fault in active:
            packet = self._corrupt(fault, packet)
        return packet

    # -- internals ----------------------------------------------------------------------------
    def _corrupt(self, fault: Fault, packet: np.ndarray) -> np.ndarray:
        kind = fault.kind
        if kind == "packet-drop":
            return packet
        if kind == "sensor-stuck":
            return self._stuck_packets.setdefault(fault, packet).copy()
        if kind == "packet-delay":
            k = int(fault.size)
            return self._recent[-1 - k].copy() if len(self._recent) > k else self._recent[0]
        words = packet.copy()
        if kind == "corrupt-header":
            words[0] ^= 0x00FF
            return words
        if kind == "corrupt-trailer":
            words[9] ^= 0x00FF
            return words
        if kind == "corrupt-checksum":
            words[8] ^= 0x0001
            return words
        assert fault.channel is not None  # the kinds below take one (parse_faults)
        if kind == "swap-words":
            a = 2 + fault.channel
            b = 2 + (fault.channel + 1) % 6
            words[a], words[b] = packet[b], packet[a]
            return words
        try:
            reading = decode_packet(packet)
        except SensorFault:  # already corrupted by an earlier fault: leave it so
            return packet
        counts, saturated = reading.counts.copy(), reading.saturated.copy()
        axis = fault.channel
        if kind in ("sensor-spike", "bias-step"):
            sensor = self.arm.sensor
            assert sensor is not None  # the packet is the sensor's
            value = counts[axis] + round(fault.size / sensor.spec.count_size[axis])
            if not COUNT_MIN <= value <= COUNT_MAX:
                saturated[axis] = True
            counts[axis] = min(max(value, COUNT_MIN), COUNT_MAX)
        elif kind == "sensor-saturate":
            counts[axis] = COUNT_MAX if fault.size >= 0 else COUNT_MIN
            saturated[axis] = True
        else:  # sensor-rail
            counts[axis] = -COUNT_MAX
        return encode_packet(counts, saturated, reading.sequence)


class FaultyParallel:
    """The coefficient processor with faults: late answers (older coefficients in use),
    its OS process stopped or killed. ``time_us``: the arm's clock (a callable)."""

    def __init__(self, parallel, faults, time_us, parallel_servo_periods: int) -> None:
        self.parallel = parallel
        self.faults = tuple(_of(faults, "parallel"))
        self._time_us = time_us
        self._period = parallel_servo_periods
        self._answers: deque[tuple[int, ImpedanceCoefficients]] = deque(
            maxlen=1 + 1000 * parallel_servo_periods
        )
        self._signalled: set[Fault] = set()
        self._continued: set[Fault] = set()
        for fault in self.faults:
            if fault.kind != "parallel-late" and not hasattr(parallel, "process"):
                raise ConfigError(
                    f"fault {fault.kind} needs controller.parallel_mode = "
                    "'process' (an OS process to stop or kill)"
                )

    def __getattr__(self, name):  # planar, gains, process, ...
        return getattr(self.parallel, name)

    def _signal(self) -> None:
        """Stop or kill the process when its fault begins; continue a stopped one when its
        fault ends."""
        now = self._time_us()
        for fault in self.faults:
            if fault.kind == "parallel-late":
                continue
            if fault not in self._signalled and fault.active(now):
                self._signalled.add(fault)
                _kill(
                    self.parallel.process.pid,
                    signal.SIGSTOP if fault.kind == "parallel-stop" else signal.SIGKILL,
                )
            elif (
                fault.kind == "parallel-stop"
                and fault in self._signalled
                and fault not in self._continued
                and not fault.active(now)
            ):
                self._continued.add(fault)
                _kill(self.parallel.process.pid, signal.SIGCONT)

    def prime(self, servo_index: int, q23) -> None:
        self.parallel.prime(servo_index, q23)

    def post(self, servo_index: int, q23) -> None:
        self._signal()
        self.parallel.post(servo_index, q23)

    def coefficients(self, servo_index: int):
        self._signal()
        coefficients, age = self.parallel.coefficients(servo_index)
        self._answers.append((servo_index - age, coefficients))
        now = self._time_us()
        for fault in self.faults:
            if fault.kind == "parallel-late" and fault.active(now):
                back = int(fault.size) * self._period
                computed_at, coefficients = self._answers[max(0, len(self._answers) - 1 - back)]
                return coefficients, servo_index - computed_at
        return coefficients, age

    def close(self) -> None:
        for fault in self._signalled - self._continued:
            if fault.kind == "parallel-stop":
                _kill(self.parallel.process.pid, signal.SIGCONT)
        self.parallel.close()


def _kill(pid: int, signum: int) -> None:
    with suppress(ProcessLookupError):  # already gone
        os.kill(pid, signum)
