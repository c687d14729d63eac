"""The [[faults]] table on any input: Faults with finite, in-range values, or a ConfigError
naming the entry, never another exception."""

import math

from hypothesis import given
from hypothesis import strategies as st

from forcer.config import TomlTable
from forcer.errors import ConfigError
from forcer.hardware.sim.faults import FAULT_KINDS, parse_faults

VALUE = st.one_of(st.integers(-2**70, 2**70), st.floats(allow_nan=True, allow_infinity=True),
                  st.text(max_size=12), st.booleans(), st.none(),
                  st.lists(st.integers(-3, 3), max_size=3), st.dictionaries(st.text(max_size=3),
                                                                             st.integers(),
                                                                             max_size=2))
KEY = st.sampled_from(["kind", "start_s", "duration_s", "size", "channel", "colour"])
ENTRY = st.one_of(
    st.dictionaries(KEY, VALUE, max_size=6),
    st.fixed_dictionaries(
        {"kind": st.sampled_from(sorted(FAULT_KINDS)), "start_s": VALUE},
        optional={"duration_s": VALUE, "size": VALUE, "channel": VALUE}),
    st.fixed_dictionaries(
        {"kind": st.sampled_from(sorted(FAULT_KINDS)),
         "start_s": st.floats(0, 10), "duration_s": st.floats(0, 10),
         "channel": st.integers(0, 7)},
        optional={"size": st.floats(-1e4, 1e4)}),
)
DOCUMENT = st.one_of(st.lists(ENTRY, max_size=4), VALUE)


@given(DOCUMENT)
def test_any_faults_table_gives_checked_faults_or_a_config_error(faults):
    table = TomlTable({"faults": faults}, "fuzz.toml", "")
    try:
        parsed = parse_faults(table.tables("faults", optional=True))
    except ConfigError as exc:
        assert str(exc).startswith("fuzz.toml: faults")
        return
    for fault in parsed:
        kind = FAULT_KINDS[fault.kind]
        assert 0 <= fault.start_us <= 3600 * 10**6
        assert fault.end_us is None or fault.start_us < fault.end_us
        assert math.isfinite(fault.size)
        if kind.size_unit:
            low, high = kind.size_range
            assert low <= fault.size <= high
        assert (fault.channel is None) == (kind.channel is None)
        assert fault.channel is None or 0 <= fault.channel <= 5
