"""``forcer export DIR --mcap``: a saved run as an MCAP file, so it opens in Foxglove.

One topic per channel group, JSON messages with a JSON Schema each (the units are in the
schema's descriptions); the log time of a message is the servo tick's simulated time in
nanoseconds from the start of the run. Events (stops) go on ``/events``. The history is read
in chunks, so a long run exports in flat memory.
"""

from __future__ import annotations

import json
from pathlib import Path

from forcer.errors import ForcerError

__all__ = ["TOPICS", "export_mcap"]

# topic -> the history channels it carries
TOPICS = {
    "/joints": ("q", "qd", "tau", "current"),
    "/tool": ("x_2dof", "tip", "x0"),
    "/force": ("F_int",),
    "/servo": ("phase", "coefficient_age", "set_point"),
}
_CHUNK_ROWS = 20_000


def _schema(history, channels) -> dict:
    properties = {}
    for name in channels:
        c = history.channels[name]
        units = c["units"]
        if len(units) == 1:
            properties[name] = {"type": "number",
                                "description": f"{c['description']} ({units[0]})"}
        else:
            columns = [col[len(name) + 1:] for col in c["columns"]]
            properties[name] = {
                "type": "object",
                "description": c["description"],
                "properties": {col: {"type": "number", "description": unit}
                               for col, unit in zip(columns, units)}}
    return {"type": "object", "properties": properties}


def export_mcap(run, path: str | Path, every: int = 1) -> Path:
    """Write ``run`` (a :class:`~forcer.organizer.results.LoadedRun`) to ``path`` as MCAP.

    Args:
        run: the loaded run (it must have a history).
        path: the .mcap file to write (replaced if it exists).
        every: keep every n-th servo tick (1: all).
    """
    from mcap.writer import Writer

    history = run.history
    if history is None:
        raise ForcerError(f"{run.folder}: {run.name} has no history to export")
    if every < 1:
        raise ForcerError(f"--every must be at least 1, got {every}")
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    with tmp.open("wb") as stream:
        writer = Writer(stream)
        writer.start(profile="", library="forcer")
        ids = {}
        for topic, channels in TOPICS.items():
            schema = writer.register_schema(f"forcer{topic.replace('/', '.')}", "jsonschema",
                                            json.dumps(_schema(history, channels)).encode())
            ids[topic] = writer.register_channel(topic, "json", schema)
        event_schema = writer.register_schema("forcer.event", "jsonschema", json.dumps(
            {"type": "object", "properties": {"kind": {"type": "string"},
                                              "time_s": {"type": "number"},
                                              "detail": {"type": "string"}}}).encode())
        events = writer.register_channel("/events", "json", event_schema)
        columns = {name: [col[len(name) + 1:] for col in history.channels[name]["columns"]]
                   for channels in TOPICS.values() for name in channels}
        sequence = 0
        for start in range(0, history.rows, _CHUNK_ROWS * every):
            rows = slice(start, min(start + _CHUNK_ROWS * every, history.rows), every)
            t_ns = (history.array("t", rows) * 1e9).round().astype("int64").tolist()
            data = {name: history.array(name, rows).tolist()
                    for channels in TOPICS.values() for name in channels}
            for i, stamp in enumerate(t_ns):
                for topic, channels in TOPICS.items():
                    message = {}
                    for name in channels:
                        value = data[name][i]
                        message[name] = (dict(zip(columns[name], value))
                                         if isinstance(value, list) else value)
                    writer.add_message(ids[topic], stamp, json.dumps(message).encode(), stamp,
                                       sequence)
                sequence += 1
        for event in run.events:
            stamp = round(event["time_s"] * 1e9)
            writer.add_message(events, stamp, json.dumps(event).encode(), stamp)
        writer.finish()
    tmp.replace(path)
    return path
