"""The soak run, two simulated minutes of it (benchmarks/soak.py runs the hour and measures the
memory): pressing on the plate and lifting off 15 times at a 1 ms servo, nothing drifts."""

import pytest

from forcer.experiments.soak import drift_checks, run_soak


@pytest.mark.slow
def test_two_minutes_of_pressing_and_lifting_off_do_not_drift(tmp_path):
    result = run_soak(2.0, tmp_path)
    assert result.stop is None
    checks = drift_checks(result.config, result.history)
    assert [c.name for c in checks] == ["history length", "time base", "interpolation index",
                                        "lift-off", "press force"]
    assert [c for c in checks if not c.ok] == []
