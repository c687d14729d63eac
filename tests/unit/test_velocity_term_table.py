"""The velocity-term experiment's table when a case stops before impedance control (a Ctrl-C
during its calibration or its move to the start): the case is listed with "-" for the
tracking it never measured, and the experiment is saved with the interruption as its stop."""

import json
from types import SimpleNamespace

from forcer.coordinator.sequence import Stop
from forcer.experiments import velocity_term as experiment


def test_a_case_stopped_before_impedance_control_shows_dashes(tmp_path, monkeypatch):
    stop = Stop("interrupted", "interrupted by Ctrl-C (SIGINT)", signal=2)

    def stopped_run(config, folder, progress=None):
        return SimpleNamespace(summary={"simulated_s": 0.3}, stop=stop,
                               stop_reason=stop.reason)

    monkeypatch.setattr("forcer.organizer.runner.run", stopped_run)
    experiment.velocity_term(tmp_path, [])
    tables = json.loads((tmp_path / "tables.json").read_text())
    rows = tables[0]["rows"]
    assert len(rows) == 1                                      # it stopped at the first case
    assert rows[0][3:6] == ["-", "-", "-"]
    assert rows[0][-1] == "interrupted by Ctrl-C (SIGINT)"
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["stop"]["kind"] == "interrupted"
