"""`forcer export DIR --mcap`: the run as MCAP, read back with the mcap package's reader."""

import json

import numpy as np
from mcap.reader import make_reader

from forcer.cli import main
from forcer.organizer.results import load_run


def test_export_writes_every_tick_on_its_topics_with_schemas(tmp_path, capsys):
    out = tmp_path / "press"
    assert main(["run", "plate-press", "--out", str(out), "--set", "duration_s=0.3",
                 "--set", "controller.K_N_per_m=3000", "--set",
                 "trajectory.target_xz_m=[0.45212, -0.95]"]) == 0      # stops on MAXFOR
    assert main(["export", str(out), "--mcap"]) == 0
    assert "ticks on /joints, /tool, /force, /servo and /events" in capsys.readouterr().out
    saved = load_run(out)
    with (out / "run.mcap").open("rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        topics = {c.topic: c.id for c in summary.channels.values()}
        counts = summary.statistics.channel_message_counts
        assert {t: counts.get(i, 0) for t, i in topics.items() if t != "/events"} == \
            {t: saved.history.rows for t in ("/joints", "/tool", "/force", "/servo")}
        schemas = {s.name: json.loads(s.data) for s in summary.schemas.values()}
        assert schemas["forcer.force"]["properties"]["F_int"]["properties"]["Mz"] == \
            {"type": "number", "description": "N m"}
        forces = [(m.log_time, json.loads(m.data)["F_int"]["Fz"])
                  for _, _, m in reader.iter_messages(topics=["/force"])]
        events = [json.loads(m.data) for _, _, m in reader.iter_messages(topics=["/events"])]
    times, Fz = np.array(forces).T
    np.testing.assert_array_equal(times, np.round(saved.history.array("t") * 1e9))
    np.testing.assert_array_equal(Fz, saved.history.array("F_int")[:, 2])
    assert events[-1]["kind"] == "stop" and "MAXFOR" in events[-1]["detail"]
    assert main(["export", str(out), "--mcap", "--every", "10", "--out",
                 str(tmp_path / "thin.mcap")]) == 0
    with (tmp_path / "thin.mcap").open("rb") as stream:
        thin = make_reader(stream).get_summary().statistics.message_count
    assert thin == 4 * len(range(0, saved.history.rows, 10)) + len(events)
