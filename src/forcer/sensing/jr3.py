"""The JR3 Universal Force Sensor as the thesis's controller saw it (sections 3.2.1, 4.2).

The device turns the true wrench on the transducer (sensor frame S, about the sensor centre So,
the external load on the tool side in the JR3's sign convention, eq. 3.71) into signed 12-bit
counts per axis: count = round(F / (full scale / 2048)), clipped to [-2048, 2047] and flagged at
saturation, after a constant bias (the "bolting" error), an optional gain error and seeded
Gaussian noise, and optionally through a first-order low-pass ahead of the conversion (the
strain-gauge signals' anti-alias filter; off by default, so a sample is the load at the cycle
boundary). One conversion takes a cycle (about 10 ms); the counts travel in an 11-word DMA
packet. A read with no new sample since the last read fails with SensorTimeout, as GFORCE did.

Time is an integer number of microseconds (``time_us``), never accumulated in floating point.

Packet layout (1-based words as in the thesis; words 3-8 and the doubled trailer are the
thesis's, the rest is Forcer's definition because the thesis does not describe them):

====  ===========================================================================
word  content
====  ===========================================================================
1     header, 0x4A52 ("JR")
2     status: bits 0-5 saturation flags of Fx, Fy, Fz, Mx, My, Mz;
      bits 8-15 sample sequence number mod 256
3-8   Fx, Fy, Fz, Mx, My, Mz counts, 16-bit two's complement, in [-2048, 2047]
9     checksum: sum of (2k - 1) times word k, k = 1..8, mod 65536 (odd weights: any one
      wrong word, and two words swapped, change it)
10    trailer, 0x5AA5
11    trailer again (the JR3 sends it twice; its manual says 10 words)
====  ===========================================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from forcer.errors import ConfigError, ModelInputError, SensorFault, SensorTimeout

__all__ = [
    "AXES",
    "HEADER_WORD",
    "PACKET_WORDS",
    "TRAILER_WORD",
    "JR3Defects",
    "JR3Reading",
    "JR3Sensor",
    "JR3Spec",
    "decode_packet",
    "device_module",
    "encode_packet",
    "non_finite_wrench",
]

AXES = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")
PACKET_WORDS = 11
HEADER_WORD = 0x4A52
TRAILER_WORD = 0x5AA5
COUNT_MIN, COUNT_MAX = -2048, 2047


def _frozen(values, shape=(6,)) -> np.ndarray:
    array = np.array(values, dtype=float)
    if array.shape != shape:
        raise ModelInputError(f"expected shape {shape}, got {array.shape}")
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class JR3Spec:
    """What the sensor is: full scales (Table 4.1) and conversion cycle (section 4.2).

    Attributes:
        full_scale: per axis, N for Fx Fy Fz and N m for Mx My Mz; 2048 counts each.
        cycle_us: time from one sample to the next (10 ms); a sample latched at k cycles is
            readable from k + 1 cycles on.
        lowpass_Hz: cutoff of the first-order low-pass the load passes before it is sampled
            (the analog filter ahead of the A/D; the thesis's section 4.2 names the JR3's
            filters but gives no figure); 0: none, a sample is the load at the cycle boundary.
    """

    full_scale: np.ndarray = field(
        default_factory=lambda: _frozen([111.2, 111.2, 222.4, 8.473, 8.473, 8.473])
    )
    cycle_us: int = 10_000
    lowpass_Hz: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "full_scale", _frozen(self.full_scale))
        if not np.all(self.full_scale > 0):
            raise ModelInputError(f"full_scale must be positive, got {self.full_scale}")
        if not (isinstance(self.cycle_us, int) and self.cycle_us > 0):
            raise ModelInputError(f"cycle_us must be a positive integer, got {self.cycle_us!r}")
        if not (math.isfinite(self.lowpass_Hz) and self.lowpass_Hz >= 0):
            raise ModelInputError(
                f"lowpass_Hz must be finite and >= 0 (0: no filter), got {self.lowpass_Hz!r}"
            )

    def lowpass_weight(self, step_us: int) -> float:
        """The low-pass's update weight for a load held over ``step_us``: the exact step of
        dy/dt = (F - y) / tau with tau = 1 / (2 pi lowpass_Hz), y <- y + (1 - exp(-step /
        tau)) (F - y); 1 (the load itself) without the filter."""
        if self.lowpass_Hz == 0:
            return 1.0
        return -math.expm1(-2 * math.pi * self.lowpass_Hz * step_us * 1e-6)

    @property
    def count_size(self) -> np.ndarray:
        """One count per axis, full scale / 2048 (CFORCE's scale factor; 0.0543 N for Fx)."""
        return self.full_scale / 2048.0

    def mean_reading_std(self, noise_std, n_samples: int) -> np.ndarray:
        """Standard deviation (N, N m) of the mean of ``n_samples`` readings with Gaussian noise
        ``noise_std`` per axis. Noise of half a count or more dithers the rounding, which then
        averages out like noise (variance count^2 / 12 per sample); weaker noise leaves the
        rounding error in place, up to half a count."""
        noise_std = np.asarray(noise_std, dtype=float)
        rounding_var = self.count_size**2 / 12.0
        dithered = noise_std >= 0.5 * self.count_size
        return np.sqrt(
            noise_std**2 / n_samples + np.where(dithered, rounding_var / n_samples, rounding_var)
        )

    @property
    def resolution(self) -> np.ndarray:
        """Table 5.1's "resolution", full scale / 4096: half a count, the largest rounding
        error (0.0271 N for Fx, 0.0543 N for Fz, 0.0021 N m for the moments)."""
        return self.full_scale / 4096.0


@dataclass(frozen=True)
class JR3Defects:
    """What is wrong with the sensor, in sensor units (N, N m) per axis.

    Attributes:
        bias: constant offset added to every reading (the "bolting" error).
        gain: multiplicative gain per axis (1 = perfect; 1.01 = 1 % gain drift).
        noise_std: standard deviation of the Gaussian noise added before rounding.
        drift_per_min: the bias's thermal drift, a ramp from time 0 (N/min for Fx Fy Fz,
            N m/min for Mx My Mz): a sample latched at t carries bias + drift_per_min t.
    """

    bias: np.ndarray = field(default_factory=lambda: _frozen(np.zeros(6)))
    gain: np.ndarray = field(default_factory=lambda: _frozen(np.ones(6)))
    noise_std: np.ndarray = field(default_factory=lambda: _frozen(np.zeros(6)))
    drift_per_min: np.ndarray = field(default_factory=lambda: _frozen(np.zeros(6)))

    def __post_init__(self) -> None:
        for name in ("bias", "gain", "noise_std", "drift_per_min"):
            value = _frozen(getattr(self, name))
            if not np.all(np.isfinite(value)):
                raise ModelInputError(f"JR3Defects.{name} must be finite, got {value}")
            object.__setattr__(self, name, value)
        if np.any(self.noise_std < 0) or np.any(self.gain <= 0):
            raise ModelInputError("JR3Defects: noise_std must be >= 0 and gain > 0")


@dataclass(frozen=True)
class JR3Reading:
    """One decoded sample: counts (int, 6), saturation flags (bool, 6), sequence mod 256."""

    counts: np.ndarray
    saturated: np.ndarray
    sequence: int


def encode_packet(counts: np.ndarray, saturated: np.ndarray, sequence: int) -> np.ndarray:
    """The 11-word DMA packet (uint16) for one sample."""
    counts = np.asarray(counts)
    values = counts.tolist() if counts.shape == (6,) else None
    if values is None or min(values) < COUNT_MIN or max(values) > COUNT_MAX:
        raise ModelInputError(
            f"counts must be 6 integers in [{COUNT_MIN}, {COUNT_MAX}], got {counts}"
        )
    flags = 0
    for i, s in enumerate(np.asarray(saturated, dtype=np.int64).tolist()):
        flags += s << i
    # the device's own encoder (cpp/sensing/jr3.cpp): one implementation of the layout
    return device_module().encode_packet(
        np.array(values, dtype=np.int32), flags, int(sequence) % 256
    )


def _checksum(words: list) -> int:
    """Word 9: words 1-8 weighted 1, 3, 5, ..., 15, summed mod 65536. An odd weight is
    invertible mod 2^16, so one wrong word always shows; two swapped words show unless they
    differ by a multiple of 2^15 / |i - j|."""
    a, b, c, d, e, f, g, h = words[:8]
    return (a + 3 * b + 5 * c + 7 * d + 9 * e + 11 * f + 13 * g + 15 * h) & 0xFFFF


def decode_packet(words) -> JR3Reading:
    """Check and unpack an 11-word packet; SensorFault names what is malformed."""
    try:
        array = np.asarray(words)
    except (ValueError, TypeError) as exc:  # ragged or otherwise not an array
        raise SensorFault(
            f"JR3 packet must be {PACKET_WORDS} 16-bit words, got {words!r} ({exc})"
        ) from None
    if array.shape != (PACKET_WORDS,):
        raise SensorFault(f"JR3 packet must have {PACKET_WORDS} words, got shape {array.shape}")
    w = array.tolist()
    if array.dtype.kind not in "iu":  # not an integer array
        if (
            array.dtype.kind not in "fb"
            or not np.isfinite(array).all()
            or (array != np.round(array)).any()
        ):
            raise SensorFault(f"JR3 packet words must be integers, got {array}")
        w = [int(v) for v in w]
    if array.dtype != np.uint16 and (min(w) < 0 or max(w) > 0xFFFF):
        raise SensorFault(f"JR3 packet words must be 16-bit (0..65535), got {array}")
    if w[0] != HEADER_WORD:
        raise SensorFault(f"JR3 packet header is 0x{w[0]:04X}, expected 0x{HEADER_WORD:04X}")
    if w[9] != TRAILER_WORD or w[10] != TRAILER_WORD:
        raise SensorFault(
            f"JR3 packet trailer words are 0x{w[9]:04X}, 0x{w[10]:04X}; "
            f"expected 0x{TRAILER_WORD:04X} twice"
        )
    checksum = _checksum(w)
    if w[8] != checksum:
        raise SensorFault(f"JR3 packet checksum is 0x{w[8]:04X}, the words give 0x{checksum:04X}")
    if w[1] & 0x00C0:
        raise SensorFault(f"JR3 packet status word 0x{w[1]:04X} has reserved bits 6-7 set")
    counts = [v - 0x10000 if v >= 0x8000 else v for v in w[2:8]]
    if min(counts) < COUNT_MIN or max(counts) > COUNT_MAX:
        bad = [f"{AXES[i]}={c}" for i, c in enumerate(counts) if not COUNT_MIN <= c <= COUNT_MAX]
        raise SensorFault(f"JR3 packet counts out of the 12-bit range: {', '.join(bad)}")
    return JR3Reading(np.array(counts, dtype=np.int64), _SATURATION[w[1] & 0x3F].copy(), w[1] >> 8)


_SATURATION = [np.array([(bits >> i) & 1 for i in range(6)], dtype=bool) for bits in range(64)]


def device_module():
    """forcer._core, which holds the device (ConfigError if it is not built)."""
    from forcer.backend import compiled_core

    core = compiled_core()
    if core is None:
        raise ConfigError(
            "the JR3 device model is compiled (cpp/sensing/jr3.cpp, in "
            "forcer._core), which is not built: install the package with "
            "`python3 -m pip install -e .`"
        )
    return core


def non_finite_wrench(wrench_So_S) -> SensorFault:
    """The SensorFault of a true wrench that is not 6 finite numbers."""
    return SensorFault(
        f"true wrench on the transducer must be 6 finite numbers, got "
        f"{np.asarray(wrench_So_S, dtype=float)}"
    )


class JR3Sensor:
    """The device: converts true wrenches to counts and serves packets on its cycle.

    Args:
        spec: full scales and cycle.
        defects: bias, drift, gain, noise.
        seed: the noise generator's seed (the noise of the n-th noisy conversion is a
            function of the seed and n alone: the generator's state is ``state.draws``).

    The device is compiled (cpp/sensing/jr3.cpp, ``forcer._core.Jr3``): this class binds
    it, and the simulated arm's compiled devices feed the same object, so either servo
    backend runs the one implementation. Its state (``state``: the latched and finished
    samples, the low-pass, the noise generator's counter) is the device's own.

    Use :meth:`convert` for one conversion with no timing. For the timed device, call
    :meth:`update` with the current time and the true wrench as often as the plant steps (it
    latches the wrench at each cycle boundary), and :meth:`read_packet` when the controller
    reads. With the spec's low-pass, pass every plant step's load through :meth:`low_pass`
    and give :meth:`update` what it returns.
    """

    def __init__(
        self, spec: JR3Spec | None = None, defects: JR3Defects | None = None, seed: int = 0
    ) -> None:
        self.device = device_module().Jr3()
        self.spec = spec or JR3Spec()
        self.defects = defects or JR3Defects()
        self.seed = seed

    def _set_constants(self, **values) -> None:
        constants = self.device.constants
        for name, value in values.items():
            setattr(constants, name, value)
        self.device.constants = constants

    @property
    def spec(self) -> JR3Spec:
        """What the sensor is (replace it to change the full scales or the cycle)."""
        return self._spec

    @spec.setter
    def spec(self, value: JR3Spec) -> None:
        self._spec = value
        self._set_constants(cycle_us=value.cycle_us, counts_per_unit=1.0 / value.count_size)

    @property
    def defects(self) -> JR3Defects:
        """The sensor's defects (replace them to model a change)."""
        return self._defects

    @defects.setter
    def defects(self, value: JR3Defects) -> None:
        self._defects = value
        self._set_constants(
            gain=value.gain,
            bias_So_S=value.bias,
            drift_per_min=value.drift_per_min,
            noise_std=value.noise_std,
        )

    @property
    def seed(self) -> int:
        return self.device.constants.seed

    @seed.setter
    def seed(self, value: int) -> None:
        self._set_constants(seed=int(value) % 2**64)

    @property
    def state(self):
        """The device's state (``forcer._core.Jr3State``, live)."""
        return self.device.state

    def reset(self, seed: int | None = None) -> None:
        """Forget all samples, the noise generator back at its start (optionally with a new
        seed)."""
        if seed is not None:
            self.seed = seed
        self.device.state = type(self.device.state)()

    def low_pass(self, wrench_So_S, weight: float) -> np.ndarray:
        """The low-pass's output after one plant step with the true load ``wrench_So_S``
        (weight: :meth:`JR3Spec.lowpass_weight` of the step); the first load starts it."""
        return np.array(self.device.low_pass(self._wrench(wrench_So_S), weight))

    @property
    def lowpassed_So_S(self) -> np.ndarray | None:
        """The low-pass's output (N, N m), None before its first load."""
        state = self.device.state
        return state.lowpassed_So_S if state.filtering else None

    def standard_normals(self, draw: int) -> np.ndarray:
        """The six standard normals of the ``draw``-th noisy conversion (axis by axis)."""
        core = device_module()
        return np.array([core.standard_normal(self.seed, 6 * draw + i) for i in range(6)])

    def convert(self, wrench_So_S, time_us: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Counts (int, 6) and saturation flags (bool, 6) for the true wrench F_So_S at
        ``time_us`` (the bias drifts with it): round((gain F + bias + drift t + noise) /
        count size), clipped to 12 bits."""
        converted = self.device.convert(self._wrench(wrench_So_S), time_us)
        if converted is None:
            raise non_finite_wrench(wrench_So_S)
        counts, flags = converted
        return counts.astype(np.int64), _SATURATION[flags].copy()

    def update(self, time_us: int, wrench_So_S) -> None:
        """Advance the device to ``time_us``; latch ``wrench_So_S`` if a cycle began since the
        last latch (the wrench is taken as the one at the cycle boundary). A latched sample
        is finished, and readable, one cycle later."""
        if not self.device.update(time_us, self._wrench(wrench_So_S)):
            raise non_finite_wrench(wrench_So_S)

    def read_packet(self, time_us: int) -> np.ndarray:
        """The packet of the newest finished sample not read yet; SensorTimeout if there is
        none (a read less than a cycle after the previous one)."""
        if not self.device.sample_ready(time_us):
            raise self.timeout(time_us)
        return self.device.take()

    def timeout(self, time_us: int) -> SensorTimeout:
        """The SensorTimeout of a read at ``time_us`` with no new sample."""
        return SensorTimeout(
            f"JR3 read at t = {time_us} us: no new sample since the last "
            f"read (one conversion takes {self.spec.cycle_us} us)"
        )

    @staticmethod
    def _wrench(wrench_So_S) -> np.ndarray:
        wrench = np.asarray(wrench_So_S, dtype=float)
        if wrench.shape != (6,):
            raise non_finite_wrench(wrench)
        return wrench
