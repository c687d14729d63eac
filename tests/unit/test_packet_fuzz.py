"""The packet decoder on any input: a reading or a SensorFault, never another exception.
(Example counts: the Hypothesis profile of tests/conftest.py.)"""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from forcer.errors import SensorFault
from forcer.sensing.jr3 import COUNT_MAX, COUNT_MIN, PACKET_WORDS, decode_packet, encode_packet

WORD = st.one_of(st.integers(-2**70, 2**70), st.floats(allow_nan=True, allow_infinity=True),
                 st.complex_numbers(), st.none(), st.text(max_size=3), st.booleans(),
                 st.lists(st.integers(0, 9), max_size=3))
PACKETS = st.one_of(st.lists(WORD, min_size=0, max_size=14), WORD,
                    st.lists(st.integers(0, 0xFFFF), min_size=11, max_size=11))


@given(PACKETS)
def test_any_input_gives_a_reading_or_a_sensor_fault(words):
    try:
        reading = decode_packet(words)
    except SensorFault:
        return
    assert reading.counts.shape == (6,) and reading.saturated.shape == (6,)
    assert COUNT_MIN <= reading.counts.min() and reading.counts.max() <= COUNT_MAX


@given(st.lists(st.integers(COUNT_MIN, COUNT_MAX), min_size=6, max_size=6),
       st.lists(st.booleans(), min_size=6, max_size=6), st.integers(0, 10**6),
       st.integers(0, PACKET_WORDS - 1), st.integers(1, 0xFFFF))
def test_a_valid_packet_round_trips_and_any_one_corrupted_word_is_caught(counts, saturated,
                                                                         sequence, word, flip):
    packet = encode_packet(np.array(counts), np.array(saturated), sequence)
    reading = decode_packet(packet)
    assert reading.counts.tolist() == counts and reading.sequence == sequence % 256
    corrupted = packet.astype(np.int64)
    corrupted[word] ^= flip             # words 1-8 are in the checksum; 9-11 are checked
    with pytest.raises(SensorFault):
        decode_packet(corrupted)
