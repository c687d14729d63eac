"""The JR3 device model: counts, full scales, saturation, defects, packets and the cycle."""

from contextlib import suppress

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from forcer import SensorFault
from forcer.errors import SensorTimeout
from forcer.sensing import JR3Defects, JR3Sensor, JR3Spec, decode_packet, encode_packet


def test_table_5_1_resolution_is_half_a_count():
    spec = JR3Spec()
    np.testing.assert_allclose(spec.full_scale, [111.2, 111.2, 222.4, 8.473, 8.473, 8.473])
    assert np.round(spec.resolution, 4).tolist() == [0.0271, 0.0271, 0.0543, 0.0021, 0.0021, 0.0021]
    assert np.round(spec.count_size, 4).tolist()[:3] == [0.0543, 0.0543, 0.1086]
    np.testing.assert_allclose(spec.resolution, spec.count_size / 2)


def test_conversion_rounds_to_counts_and_flags_saturation():
    sensor = JR3Sensor()
    counts, sat = sensor.convert([1.0, -1.0, 10.0, 0.5, 0.0, -8.473])
    assert counts.tolist() == [18, -18, 92, 121, 0, -2048]   # 1/0.0543 = 18.4, 10/0.1086 = 92.1
    assert not sat.any()
    counts, sat = sensor.convert([200.0, 0, -300.0, 9.0, 0, 0])
    assert counts.tolist() == [2047, 0, -2048, 2047, 0, 0]
    assert sat.tolist() == [True, False, True, True, False, False]


def test_bias_gain_and_noise():
    spec = JR3Spec()
    biased = JR3Sensor(defects=JR3Defects(bias=[0.543, 0, 0, 0, 0, 0], gain=[1, 2, 1, 1, 1, 1]))
    counts, _ = biased.convert([0.0, 0.543, 0, 0, 0, 0])
    assert counts.tolist() == [10, 20, 0, 0, 0, 0]
    noisy = JR3Sensor(defects=JR3Defects(noise_std=spec.count_size * 3),
                      seed=7)
    samples = np.array([noisy.convert(np.zeros(6))[0] for _ in range(4000)])
    np.testing.assert_allclose(samples.std(axis=0), 3 * np.sqrt(1 + 1 / 108), rtol=0.06)
    again = JR3Sensor(defects=JR3Defects(noise_std=spec.count_size * 3),
                      seed=7)
    assert np.array_equal(samples[0], again.convert(np.zeros(6))[0])   # seeded: repeatable


def test_the_noise_generator_state_is_the_draw_counter():
    """The noise of the n-th noisy conversion is a function of the seed and n alone: the
    generator's whole state is the device state's counter, so a sensor given another's state
    draws what that one would have drawn next; a reset starts the stream again; the draws are
    standard normals, independent across axes and seeds."""
    spec = JR3Spec()
    defects = JR3Defects(noise_std=spec.count_size * 5)
    a, b = JR3Sensor(defects=defects, seed=3), JR3Sensor(defects=defects, seed=3)
    first = [a.convert(np.zeros(6))[0] for _ in range(7)]
    assert a.state.draws == 7 and b.state.draws == 0
    b.device.state = a.state                               # a's state copied into b
    assert np.array_equal(a.convert(np.zeros(6))[0], b.convert(np.zeros(6))[0])
    a.reset()
    assert a.state.draws == 0 and np.array_equal(a.convert(np.zeros(6))[0], first[0])
    normals = np.array([JR3Sensor(seed=seed).standard_normals(n) for seed in range(20)
                        for n in range(500)])
    assert abs(normals.mean()) < 0.02 and abs(normals.std() - 1.0) < 0.02
    assert np.abs(np.corrcoef(normals.T) - np.eye(6)).max() < 0.03
    assert not np.array_equal(JR3Sensor(seed=1).standard_normals(0),
                              JR3Sensor(seed=2).standard_normals(0))


@settings(max_examples=200, deadline=None)
@given(counts=st.lists(st.integers(-2048, 2047), min_size=6, max_size=6),
       sat=st.lists(st.booleans(), min_size=6, max_size=6), seq=st.integers(0, 10**6))
def test_packet_round_trip(counts, sat, seq):
    words = encode_packet(np.array(counts), np.array(sat), seq)
    assert words.shape == (11,) and words.dtype == np.uint16
    assert words[9] == words[10]                    # the trailer word is sent twice
    reading = decode_packet(words)
    assert reading.counts.tolist() == counts
    assert reading.saturated.tolist() == sat
    assert reading.sequence == seq % 256


def _good_packet():
    return encode_packet(np.array([1, -2, 3, -4, 5, -6]), np.zeros(6, bool), 3)


@pytest.mark.parametrize("corrupt, message", [
    (lambda w: w[:10], "must have 11 words"),
    (lambda w: np.concatenate([[0x1234], w[1:]]), "header is 0x1234"),
    (lambda w: np.concatenate([w[:10], [0]]), "trailer words"),
    (lambda w: np.concatenate([w[:2], [w[2] + 1], w[3:]]), "checksum"),
    (lambda w: w.astype(float) + 0.5, "must be integers"),
    (lambda w: np.where(np.arange(11) == 4, 70000, w.astype(np.int64)), "16-bit"),
])
def test_malformed_packets_are_rejected_with_the_reason(corrupt, message):
    with pytest.raises(SensorFault, match=message):
        decode_packet(corrupt(_good_packet()))


@pytest.mark.parametrize("a, b", [(2, 3), (3, 4), (1, 2), (2, 7)])
def test_two_swapped_words_are_caught_by_the_checksum(a, b):
    words = encode_packet(np.array([100, -200, 300, 5, -6, 7]), np.zeros(6, bool), 9)
    words[[a, b]] = words[[b, a]]
    with pytest.raises(SensorFault, match="checksum"):
        decode_packet(words)


def test_counts_outside_12_bits_are_rejected():
    words = _good_packet().astype(np.int64)
    words[2] = 3000
    words[8] = _weighted_sum(words)
    with pytest.raises(SensorFault, match="12-bit range: Fx=3000"):
        decode_packet(words)


def test_the_cycle_serves_each_sample_once_and_times_out_in_between():
    sensor = JR3Sensor(JR3Spec(cycle_us=10_000))
    wrench = lambda t: np.array([t / 1000.0, 0, 0, 0, 0, 0])   # noqa: E731  Fx grows 1 N/ms
    got = {}
    for t in range(0, 40_001, 1_000):        # plant steps and controller reads every 1 ms
        sensor.update(t, wrench(t))
        with suppress(SensorTimeout):              # between samples: nothing new
            got[t] = decode_packet(sensor.read_packet(t))
    assert sorted(got) == [10_000, 20_000, 30_000, 40_000]   # one new sample per cycle
    # the sample read at 20 ms was latched at 10 ms (one conversion cycle old)
    assert got[20_000].counts[0] == round(10.0 / (111.2 / 2048))
    assert [r.sequence for r in got.values()] == [0, 1, 2, 3]
    with pytest.raises(SensorTimeout, match="no new sample"):
        sensor.read_packet(40_500)


def test_14_ms_reads_of_a_10_ms_sensor_never_time_out():
    sensor = JR3Sensor()
    for t in range(0, 200_001, 1_000):
        sensor.update(t, np.zeros(6))
        if t % 14_000 == 0 and t > 0:
            sensor.read_packet(t)


def test_non_finite_true_wrench_is_a_sensor_fault():
    with pytest.raises(SensorFault, match="finite"):
        JR3Sensor().convert([0, 0, np.nan, 0, 0, 0])


# -- the plain numpy forms of the device model: the compiled device must equal them ----------
def _reference_convert(sensor, wrench, draws):
    """``draws``: a one-element list, the noisy conversions so far (advanced here)."""
    d = sensor.defects
    value = d.gain * np.asarray(wrench, dtype=float) + d.bias
    if np.any(d.noise_std > 0):
        value = value + sensor.standard_normals(draws[0]) * d.noise_std
        draws[0] += 1
    with np.errstate(over="ignore"):
        raw = np.round(value * (1.0 / sensor.spec.count_size))
    saturated = (raw < -2048) | (raw > 2047)
    return np.clip(raw, -2048, 2047).astype(np.int64), saturated


def _weighted_sum(words):
    """The checksum as the layout states it: words 1-8 weighted 1, 3, ..., 15, mod 65536."""
    return int(np.dot(np.asarray(words[:8], dtype=np.int64), 2 * np.arange(8) + 1)) & 0xFFFF


def _reference_packet(counts, saturated, sequence):
    words = np.empty(11, dtype=np.int64)
    words[0] = 0x4A52
    words[1] = int(np.dot(np.asarray(saturated, dtype=np.int64), 1 << np.arange(6))) | (
        (sequence % 256) << 8)
    words[2:8] = np.asarray(counts).astype(np.int64) & 0xFFFF
    words[8] = _weighted_sum(words)
    words[9] = words[10] = 0x5AA5
    return words.astype(np.uint16)


@pytest.mark.parametrize("noisy", [False, True])
def test_fast_conversion_equals_the_plain_form_bit_for_bit(noisy):
    rng = np.random.default_rng(11)
    spec = JR3Spec()
    defects = JR3Defects(bias=rng.normal(0, 2, 6), gain=rng.uniform(0.9, 1.1, 6),
                         noise_std=spec.count_size * (2 if noisy else 0))
    fast = JR3Sensor(spec, defects, seed=5)
    plain = JR3Sensor(spec, defects, seed=5)
    cases = [rng.normal(0, 1, 6) * spec.full_scale * scale for scale in (0.01, 0.5, 1.5)
             for _ in range(300)]
    cases += [(np.arange(6) - 2.5) * spec.count_size,                  # exact half counts
              np.full(6, 1e300), np.full(6, -1e308), -0.0 * np.ones(6)]  # beyond any scale
    draws = [0]
    for wrench in cases:
        counts, saturated = fast.convert(wrench)
        want_counts, want_saturated = _reference_convert(plain, wrench, draws)
        assert counts.dtype == np.int64 and saturated.dtype == bool
        assert np.array_equal(counts, want_counts), wrench
        assert np.array_equal(saturated, want_saturated), wrench


def test_timed_packets_equal_the_plain_conversion_and_encoding():
    spec = JR3Spec(cycle_us=10_000)
    defects = JR3Defects(noise_std=spec.count_size)
    sensor = JR3Sensor(spec, defects, seed=3)
    plain = JR3Sensor(spec, defects, seed=3)
    wrenches = np.random.default_rng(4).normal(0, 1.2, (300, 6)) * spec.full_scale
    draws = [0]
    for k, wrench in enumerate(wrenches):
        sensor.update(k * 10_000, wrench)
        if k:                                # the sample latched one cycle ago
            expected = _reference_packet(*_reference_convert(plain, wrenches[k - 1], draws),
                                         k - 1)
            assert np.array_equal(sensor.read_packet(k * 10_000), expected)


@settings(max_examples=300, deadline=None)
@given(counts=st.lists(st.integers(-2048, 2047), min_size=6, max_size=6),
       sat=st.lists(st.booleans(), min_size=6, max_size=6), seq=st.integers(0, 10**9))
def test_fast_packet_encoding_equals_the_plain_form(counts, sat, seq):
    got = encode_packet(np.array(counts), np.array(sat), seq)
    assert got.dtype == np.uint16
    assert np.array_equal(got, _reference_packet(counts, sat, seq))


def test_encode_refuses_counts_outside_12_bits():
    from forcer.errors import ModelInputError
    for bad in ([2048, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, -2049], [0, 0, 0]):
        with pytest.raises(ModelInputError, match="counts must be 6 integers"):
            encode_packet(np.array(bad), np.zeros(6, bool), 0)


@pytest.mark.parametrize("form", [list, lambda w: w.astype(np.int64), lambda w: w.astype(float),
                                  lambda w: w.astype(np.int32)])
def test_decode_reads_any_integer_valued_form_of_a_packet(form):
    words = encode_packet(np.array([2047, -2048, 0, -1, 1, 300]),
                          np.array([1, 0, 1, 0, 0, 1], bool), 260)
    reading = decode_packet(form(words))
    assert reading.counts.tolist() == [2047, -2048, 0, -1, 1, 300]
    assert reading.saturated.tolist() == [True, False, True, False, False, True]
    assert reading.sequence == 4
    reading.saturated[0] = False                     # each reading owns its arrays
    assert decode_packet(words).saturated[0]


def test_negative_words_are_not_16_bit():
    words = _good_packet().astype(np.int64)
    words[3] = -1
    with pytest.raises(SensorFault, match="16-bit"):
        decode_packet(words)


def test_the_low_pass_steps_exactly_along_the_first_order_response():
    """A 10 N step through the 100 Hz low-pass, fed every 1 ms: y_k = 10 (1 - exp(-k dt /
    tau)), tau = 1 / (2 pi 100 Hz), to rounding; without the filter the weight is 1."""
    spec = JR3Spec(lowpass_Hz=100.0)
    weight = spec.lowpass_weight(1000)
    sensor = JR3Sensor(spec)
    sensor.low_pass(np.zeros(6), weight)
    tau_s = 1 / (2 * np.pi * 100.0)
    for k in range(1, 20):
        y = sensor.low_pass(np.full(6, 10.0), weight)
        assert y == pytest.approx(np.full(6, 10 * (1 - np.exp(-k * 1e-3 / tau_s))), rel=1e-12)
    assert JR3Spec().lowpass_weight(1000) == 1.0
    sensor.reset()
    assert sensor.low_pass(np.full(6, 3.0), weight) == pytest.approx(np.full(6, 3.0))


def test_the_low_pass_cuts_a_one_step_spike_below_the_overload():
    """A moment spike logged in a six-DOF refuelling run (seed 1's draws), 1 ms steps: a MuJoCo
    contact changing its points in one step took Mx from 1.0 to 9.14 N m, then 4.84, 2.26 and
    back. Sampled every 2 ms at the spike, the JR3 saturates (full scale 8.473 N m); through a
    100 Hz low-pass the sample peaks at 4.80 N m, under 60 % of it."""
    spike = [1.0, 1.0, 1.0, 9.14, 4.84, 2.26, 1.0, 1.0]
    for lowpass_Hz, saturates in ((0.0, True), (100.0, False)):
        spec = JR3Spec(cycle_us=2000, lowpass_Hz=lowpass_Hz)
        sensor, weight = JR3Sensor(spec), spec.lowpass_weight(1000)
        loads = [np.array([0, 0, 0, m, 0, 0]) for m in spike]
        flags, samples = [], []
        for step, load in enumerate(loads):
            y = sensor.low_pass(load, weight)
            if step % 2 == 1:
                counts, saturated = sensor.convert(y)
                flags.append(saturated[3])
                samples.append(counts[3] * spec.count_size[3])
        assert any(flags) == saturates
        if not saturates:
            assert max(samples) < 0.6 * spec.full_scale[3]


def test_a_negative_or_non_finite_low_pass_is_refused():
    for bad in (-1.0, float("nan"), float("inf")):
        with pytest.raises(Exception, match="lowpass_Hz"):
            JR3Spec(lowpass_Hz=bad)
