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

from forcer.errors import ModelInputError, SensorFault, SensorTimeout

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
    "encode_packet",
]

AXES = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")
PACKET_WORDS = 11
HEADER_WORD = 0x4A52
TRAILER_WORD = 0x5AA5
COUNT_MIN, COUNT_MAX = -2048, 2047
_SIX = range(6)
_NO_NOISE = (0.0,) * 6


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
        default_factory=lambda: _frozen([111.2, 111.2, 222.4, 8.473, 8.473, 8.473]))
    cycle_us: int = 10_000
    lowpass_Hz: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "full_scale", _frozen(self.full_scale))
        if not np.all(self.full_scale > 0):
            raise ModelInputError(f"full_scale must be positive, got {self.full_scale}")
        if not (isinstance(self.cycle_us, int) and self.cycle_us > 0):
            raise ModelInputError(f"cycle_us must be a positive integer, got {self.cycle_us!r}")
        if not (math.isfinite(self.lowpass_Hz) and self.lowpass_Hz >= 0):
            raise ModelInputError(f"lowpass_Hz must be finite and >= 0 (0: no filter), got "
                                  f"{self.lowpass_Hz!r}")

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
        return np.sqrt(noise_std**2 / n_samples
                       + np.where(dithered, rounding_var / n_samples, rounding_var))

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
    """

    bias: np.ndarray = field(default_factory=lambda: _frozen(np.zeros(6)))
    gain: np.ndarray = field(default_factory=lambda: _frozen(np.ones(6)))
    noise_std: np.ndarray = field(default_factory=lambda: _frozen(np.zeros(6)))

    def __post_init__(self) -> None:
        for name in ("bias", "gain", "noise_std"):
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
        raise ModelInputError(f"counts must be 6 integers in [{COUNT_MIN}, {COUNT_MAX}], "
                              f"got {counts}")
    flags = 0
    for i, s in enumerate(np.asarray(saturated, dtype=np.int64).tolist()):
        flags += s << i
    return np.array(_packet_words([int(c) for c in values], flags, sequence), dtype=np.uint16)


def _packet_words(counts: list, flags: int, sequence: int) -> list:
    """The packet's words as Python ints (0..65535) from 6 int counts and the flag bits."""
    status = flags | ((sequence % 256) << 8)
    a, b, c, d, e, f = counts
    words = [HEADER_WORD, status & 0xFFFF, a & 0xFFFF, b & 0xFFFF, c & 0xFFFF, d & 0xFFFF,
             e & 0xFFFF, f & 0xFFFF, 0, TRAILER_WORD, TRAILER_WORD]
    words[8] = _checksum(words)
    return words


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
    except (ValueError, TypeError) as exc:          # ragged or otherwise not an array
        raise SensorFault(f"JR3 packet must be {PACKET_WORDS} 16-bit words, got {words!r} "
                          f"({exc})") from None
    if array.shape != (PACKET_WORDS,):
        raise SensorFault(f"JR3 packet must have {PACKET_WORDS} words, got shape {array.shape}")
    w = array.tolist()
    if array.dtype.kind not in "iu":            # not an integer array
        if array.dtype.kind not in "fb" or not np.isfinite(array).all() \
                or (array != np.round(array)).any():
            raise SensorFault(f"JR3 packet words must be integers, got {array}")
        w = [int(v) for v in w]
    if array.dtype != np.uint16 and (min(w) < 0 or max(w) > 0xFFFF):
        raise SensorFault(f"JR3 packet words must be 16-bit (0..65535), got {array}")
    if w[0] != HEADER_WORD:
        raise SensorFault(f"JR3 packet header is 0x{w[0]:04X}, expected 0x{HEADER_WORD:04X}")
    if w[9] != TRAILER_WORD or w[10] != TRAILER_WORD:
        raise SensorFault(f"JR3 packet trailer words are 0x{w[9]:04X}, 0x{w[10]:04X}; "
                          f"expected 0x{TRAILER_WORD:04X} twice")
    checksum = _checksum(w)
    if w[8] != checksum:
        raise SensorFault(f"JR3 packet checksum is 0x{w[8]:04X}, the words give "
                          f"0x{checksum:04X}")
    if w[1] & 0x00C0:
        raise SensorFault(f"JR3 packet status word 0x{w[1]:04X} has reserved bits 6-7 set")
    counts = [v - 0x10000 if v >= 0x8000 else v for v in w[2:8]]
    if min(counts) < COUNT_MIN or max(counts) > COUNT_MAX:
        bad = [f"{AXES[i]}={c}" for i, c in enumerate(counts) if not COUNT_MIN <= c <= COUNT_MAX]
        raise SensorFault(f"JR3 packet counts out of the 12-bit range: {', '.join(bad)}")
    return JR3Reading(np.array(counts, dtype=np.int64), _SATURATION[w[1] & 0x3F].copy(),
                      w[1] >> 8)


_SATURATION = [np.array([(bits >> i) & 1 for i in range(6)], dtype=bool) for bits in range(64)]


class JR3Sensor:
    """The device: converts true wrenches to counts and serves packets on its cycle.

    Args:
        spec: full scales and cycle.
        defects: bias, gain, noise.
        rng: the random generator for the noise (passed in, never global).

    Use :meth:`convert` for one conversion with no timing. For the timed device, call
    :meth:`update` with the current time and the true wrench as often as the plant steps (it
    latches the wrench at each cycle boundary), and :meth:`read_packet` when the controller
    reads. With the spec's low-pass, pass every plant step's load through :meth:`low_pass`
    and give :meth:`update` what it returns.
    """

    def __init__(self, spec: JR3Spec | None = None, defects: JR3Defects | None = None,
                 rng: np.random.Generator | None = None) -> None:
        self.spec = spec or JR3Spec()
        self._counts_per_unit = (1.0 / self.spec.count_size).tolist()
        self._cycle_us = self.spec.cycle_us
        self.defects = defects or JR3Defects()
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.reset()

    def reset(self, rng: np.random.Generator | None = None) -> None:
        """Forget all samples (and optionally take a new random generator)."""
        if rng is not None:
            self.rng = rng
        self._converting: list | None = None   # packet words latched, conversion under way
        self._converting_index = -1
        self._finished: list | None = None     # packet words of the newest finished sample
        self._finished_index = -1
        self._read_index = -1                  # cycle index of the newest sample read
        self.lowpassed_So_S: np.ndarray | None = None   # the low-pass's output (N, N m)

    def low_pass(self, wrench_So_S, weight: float) -> np.ndarray:
        """The low-pass's output after one plant step with the true load ``wrench_So_S``
        (weight: :meth:`JR3Spec.lowpass_weight` of the step); the first load starts it."""
        y = self.lowpassed_So_S
        if y is None:
            self.lowpassed_So_S = y = np.array(wrench_So_S, dtype=float)
        else:
            y += weight * (wrench_So_S - y)
        return y

    def convert(self, wrench_So_S) -> tuple[np.ndarray, np.ndarray]:
        """Counts (int, 6) and saturation flags (bool, 6) for the true wrench F_So_S:
        round((gain F + bias + noise) / count size), clipped to 12 bits."""
        counts, flags = self._convert(wrench_So_S)
        return np.array(counts, dtype=np.int64), _SATURATION[flags].copy()

    def _convert(self, wrench_So_S) -> tuple[list, int]:
        """:meth:`convert` on plain Python floats, the saturation flags as status-word bits:
        the numbers are the same, a 6-vector is cheaper this way than through numpy."""
        wrench = np.asarray(wrench_So_S, dtype=float)
        values = wrench.tolist() if wrench.shape == (6,) else None
        if values is None or not (math.isfinite(sum(values))
                                  or all(map(math.isfinite, values))):
            raise SensorFault(f"true wrench on the transducer must be 6 finite numbers, got "
                              f"{wrench}")
        gain, bias, per_count = self._gain, self._bias, self._counts_per_unit
        if self._noisy:
            noise = [n * s for n, s in zip(self.rng.standard_normal(6).tolist(),
                                           self._noise_std)]
        else:
            noise = _NO_NOISE                    # + 0.0 changes no count
        try:       # round() is half to even, as np.round
            if self._ideal:                      # gain 1, bias 0, no noise: 1 F + 0 = F
                raw = [round(f * c) for f, c in zip(values, per_count)]
            else:
                raw = [round((gain[i] * values[i] + bias[i] + noise[i]) * per_count[i])
                       for i in _SIX]
        except OverflowError:                    # so large it scaled to +-inf: saturated
            scaled = [(gain[i] * values[i] + bias[i] + noise[i]) * per_count[i] for i in _SIX]
            raw = [round(v) if math.isfinite(v) else COUNT_MAX + 1 if v > 0 else COUNT_MIN - 1
                   for v in scaled]
        if min(raw) >= COUNT_MIN and max(raw) <= COUNT_MAX:
            return raw, 0
        flags = sum(1 << i for i, r in enumerate(raw) if not COUNT_MIN <= r <= COUNT_MAX)
        return [min(max(r, COUNT_MIN), COUNT_MAX) for r in raw], flags

    @property
    def defects(self) -> JR3Defects:
        """The sensor's defects (replace them to model a drift)."""
        return self._defects

    @defects.setter
    def defects(self, value: JR3Defects) -> None:
        self._defects = value
        self._gain, self._bias = value.gain.tolist(), value.bias.tolist()
        self._noise_std = value.noise_std.tolist()
        self._noisy = bool(np.any(value.noise_std > 0))
        self._ideal = not self._noisy and not np.any(value.bias) and np.all(value.gain == 1.0)

    def update(self, time_us: int, wrench_So_S) -> None:
        """Advance the device to ``time_us``; latch ``wrench_So_S`` if a cycle began since the
        last latch (the wrench is taken as the one at the cycle boundary). A latched sample
        is finished, and readable, one cycle later."""
        index = time_us // self._cycle_us
        self._promote(index)
        if index > self._converting_index:
            counts, flags = self._convert(wrench_So_S)
            self._converting = _packet_words(counts, flags, index)
            self._converting_index = index

    def _promote(self, index_now: int) -> None:
        if self._converting is not None and self._converting_index < index_now:
            self._finished, self._finished_index = self._converting, self._converting_index
            self._converting = None

    def read_packet(self, time_us: int) -> np.ndarray:
        """The packet of the newest finished sample not read yet; SensorTimeout if there is
        none (a read less than a cycle after the previous one)."""
        self._promote(time_us // self._cycle_us)
        if self._finished is None or self._finished_index <= self._read_index:
            raise SensorTimeout(
                f"JR3 read at t = {time_us} us: no new sample since the last read "
                f"(one conversion takes {self._cycle_us} us)")
        self._read_index = self._finished_index
        return np.array(self._finished, dtype=np.uint16)
