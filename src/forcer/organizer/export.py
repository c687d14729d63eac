"""``forcer export DIR``: a saved run's history in other formats. A run folder keeps its
history as the stream it wrote (``history.f64`` and ``history.json``); these convert it, each
reading the stream in chunks, so a long run exports in flat memory, and each writing a
temporary file renamed into place at the end.

- ``--mcap``: an MCAP file, so it opens in Foxglove. One topic per channel group, JSON
  messages with a JSON Schema each (the units are in the schema's descriptions); the log time
  of a message is the servo tick's simulated time in nanoseconds from the start of the run.
  Events (stops) go on ``/events``.
- ``--csv``: ``history.csv``, a header row of column names, one of units, then a row per servo
  cycle (csv module).
- ``--npz``: ``history.npz``, one array per channel (numpy's format, uncompressed) and
  ``units``.
"""

from __future__ import annotations

import csv
import json
import os
import zipfile
from pathlib import Path

import numpy as np

from forcer.errors import ForcerError

__all__ = ["FORMATS", "TOPICS", "export_csv", "export_mcap", "export_npz"]

# format -> the file it writes in the run folder by default
FORMATS = {"mcap": "run.mcap", "csv": "history.csv", "npz": "history.npz"}

# topic -> the history channels it carries
TOPICS = {
    "/joints": ("q", "qd", "tau", "current"),
    "/tool": ("x_2dof", "tip", "x0"),
    "/force": ("F_int",),
    "/servo": ("phase", "coefficient_age", "set_point"),
}
_CHUNK_ROWS = 20_000


def _schema(history, channels) -> dict:
    properties: dict[str, dict] = {}
    for name in channels:
        c = history.channels[name]
        units = c["units"]
        if len(units) == 1:
            properties[name] = {"type": "number", "description": f"{c['description']} ({units[0]})"}
        else:
            columns = [col[len(name) + 1 :] for col in c["columns"]]
            properties[name] = {
                "type": "object",
                "description": c["description"],
                "properties": {
                    col: {"type": "number", "description": unit}
                    for col, unit in zip(columns, units)
                },
            }
    return {"type": "object", "properties": properties}


def _history(run):
    if run.history is None:
        raise ForcerError(f"{run.folder}: {run.name} has no history to export")
    return run.history


def _rows(history, every: int = 1):
    """Row slices of the history, ``_CHUNK_ROWS`` kept rows at a time."""
    for start in range(0, history.rows, _CHUNK_ROWS * every):
        yield slice(start, min(start + _CHUNK_ROWS * every, history.rows), every)


def export_csv(run, path: str | Path) -> Path:
    """Write ``run``'s history to ``path`` as CSV: column names, units, then the rows."""
    history = _history(run)
    names = list(history.channels)
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    with tmp.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow([col for n in names for col in history.channels[n]["columns"]])
        writer.writerow([unit for n in names for unit in history.channels[n]["units"]])
        for rows in _rows(history):
            chunk = np.column_stack([history.array(n, rows) for n in names])
            writer.writerows(chunk.tolist())
    os.replace(tmp, path)
    return path


def export_npz(run, path: str | Path) -> Path:
    """Write ``run``'s history to ``path`` as npz: one array per channel, streamed into the
    archive (no whole-history copy), and ``units`` ("name: unit, unit, ...")."""
    history = _history(run)
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_STORED, allowZip64=True) as zf:
        for name, channel in history.channels.items():
            width = len(channel["units"])
            shape = (history.rows,) if width == 1 else (history.rows, width)
            with zf.open(f"{name}.npy", "w", force_zip64=True) as entry:
                np.lib.format.write_array_header_1_0(
                    entry, {"descr": "<f8", "fortran_order": False, "shape": shape}
                )
                for rows in _rows(history):
                    entry.write(np.ascontiguousarray(history.array(name, rows)).tobytes())
        with zf.open("units.npy", "w") as entry:
            np.lib.format.write_array(
                entry,
                np.array([f"{n}:{', '.join(c['units'])}" for n, c in history.channels.items()]),
            )
    os.replace(tmp, path)
    return path


def export_mcap(run, path: str | Path, every: int = 1) -> Path:
    """Write ``run`` (a :class:`~forcer.organizer.results.LoadedRun`) to ``path`` as MCAP.

    Args:
        run: the loaded run (it must have a history).
        path: the .mcap file to write (replaced if it exists).
        every: keep every n-th servo tick (1: all).
    """
    from mcap.writer import Writer

    history = _history(run)
    if every < 1:
        raise ForcerError(f"--every must be at least 1, got {every}")
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    with tmp.open("wb") as stream:
        writer = Writer(stream)
        writer.start(profile="", library="forcer")
        ids = {}
        for topic, channels in TOPICS.items():
            schema = writer.register_schema(
                f"forcer{topic.replace('/', '.')}",
                "jsonschema",
                json.dumps(_schema(history, channels)).encode(),
            )
            ids[topic] = writer.register_channel(topic, "json", schema)
        event_schema = writer.register_schema(
            "forcer.event",
            "jsonschema",
            json.dumps(
                {
                    "type": "object",
                    "properties": {
                        "kind": {"type": "string"},
                        "time_s": {"type": "number"},
                        "detail": {"type": "string"},
                    },
                }
            ).encode(),
        )
        events = writer.register_channel("/events", "json", event_schema)
        columns = {
            name: [col[len(name) + 1 :] for col in history.channels[name]["columns"]]
            for channels in TOPICS.values()
            for name in channels
        }
        sequence = 0
        for rows in _rows(history, every):
            t_ns = (history.array("t", rows) * 1e9).round().astype("int64").tolist()
            data = {
                name: history.array(name, rows).tolist()
                for channels in TOPICS.values()
                for name in channels
            }
            for i, stamp in enumerate(t_ns):
                for topic, channels in TOPICS.items():
                    message = {}
                    for name in channels:
                        value = data[name][i]
                        message[name] = (
                            dict(zip(columns[name], value)) if isinstance(value, list) else value
                        )
                    writer.add_message(
                        ids[topic], stamp, json.dumps(message).encode(), stamp, sequence
                    )
                sequence += 1
        for event in run.events:
            stamp = round(event["time_s"] * 1e9)
            writer.add_message(events, stamp, json.dumps(event).encode(), stamp)
        writer.finish()
    tmp.replace(path)
    return path
