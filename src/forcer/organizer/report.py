"""``forcer report DIR...``: one self-contained HTML page (figures embedded) and a Markdown
file beside it, Forcer's numbers beside the thesis's for every run folder given.

Runs are read through :mod:`forcer.organizer.results` only and grouped by experiment (several
runs of one experiment, told apart by their overrides, share a section with a comparison
table and the experiment's group figures). The thesis's findings and the verdicts come from
the experiment registry; a run that is not in it gets "no thesis figure" and still its
numbers and figures. Both files are rendered from one list of parts (headings, paragraphs,
:class:`~forcer.organizer.tables.Table` s, figures), so they say the same.
"""

from __future__ import annotations

import base64
import html
import os
from dataclasses import dataclass
from pathlib import Path

from forcer.organizer.plots import status_note, surface_label, write_figures
from forcer.organizer.registry import DEFAULT_REGISTRY, Registry, judge
from forcer.organizer.results import (LoadedRun, ResultsError, contact_surface, load_run,
                                      summarize)
from forcer.organizer.statics import statics_check
from forcer.organizer.tables import Table

__all__ = ["write_report"]

STANDARD_FIGURES = {
    "xz_path.png": "XZ path: desired path x0, 2-DOF position and the six-joint tip",
    "xz_time.png": "X and Z against time, with the errors x0 - x",
    "force_time.png": "F_int X and Z against time",
}
# captions of the other figures a run folder can hold (their file names otherwise)
OTHER_FIGURES = {
    "refuel-timeline.png": "the refuelling run: forces, tip position and poppet travel over "
                           "time, the phases shaded",
    "refuel.gif": "the refuelling run replayed in MuJoCo's offscreen renderer (from the "
                  "history's joint angles and the simulated poppet)",
}

STYLE = """
body{font-family:system-ui,sans-serif;max-width:1150px;margin:2em auto;padding:0 1em;
line-height:1.45;color:#222}
h1{border-bottom:2px solid #444}h2{margin-top:2.2em;border-bottom:1px solid #bbb}
h3{margin-top:1.6em}
table{border-collapse:collapse;margin:1em 0;font-size:0.9em}
caption{caption-side:top;text-align:left;font-weight:bold;padding:4px 0}
th,td{border:1px solid #ccc;padding:3px 8px;vertical-align:top;text-align:left}
th{background:#f0f0f0}tbody tr:nth-child(even){background:#fafafa}
figure{margin:1.2em 0}img{max-width:100%;border:1px solid #ddd}
figcaption{font-size:0.9em;color:#444;margin-top:4px}
.verdict{padding:4px 8px;border-left:4px solid #888;background:#f6f6f6}
.reproduced{border-color:#2a2}.partly-reproduced{border-color:#d90}
.not-reproduced{border-color:#c22}.interrupted{border-color:#c60}
.stop{padding:4px 8px;background:#fde8e8;border:1px solid #c22}
.note{font-size:0.9em;color:#555}
"""


@dataclass
class _Part:
    """One piece of the report: kind "h1" "h2" "h3", "p" (with a CSS class), "table" or
    "figure" (a PNG and its caption)."""

    kind: str
    text: str = ""
    css: str = ""
    table: Table | None = None
    png: Path | None = None


def write_report(folders, out_dir, registry: Registry = DEFAULT_REGISTRY) -> tuple[Path, Path]:
    """Write report.html and report.md into ``out_dir`` from the given run folders.

    Args:
        folders: run folders (closed-loop runs or experiments), in the order to report them.
        out_dir: where the report goes; group figures go to ``out_dir/figures/``.
        registry: the experiments (findings, verdicts, group figures).

    Returns:
        (html path, markdown path).

    Raises:
        ResultsError: no folders given, or a folder holds no run.
    """
    runs = [load_run(folder) for folder in folders]
    if not runs:
        raise ResultsError("no run folders given to report on")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    groups: dict[str, list[LoadedRun]] = {}
    for run in runs:
        groups.setdefault(run.name, []).append(run)
    others = {name: next((r for r in group if r.summary is not None), group[0])
              for name, group in groups.items()}
    verdicts = {id(run): judge(registry.find(run.name), run, others) for run in runs}
    parts = [_Part("h1", "Forcer report"),
             _Part("p", f"Forcer's numbers beside the thesis's: {len(runs)} run(s) of "
                        f"{len(groups)} experiment(s), one section per experiment.")]
    overview = Table("Overview", ["experiment / run", "thesis", "Forcer", "verdict"])
    for name, group in groups.items():
        experiment = registry.find(name)
        finding = (experiment.finding if experiment else "") or "no thesis figure"
        for i, run in enumerate(group):
            overview.add(run.label, finding if i == 0 else "(as above)",
                         verdicts[id(run)].status, verdicts[id(run)].text)
    parts.append(_Part("table", table=overview))
    for name, group in groups.items():
        parts += _section(name, group, registry.find(name), verdicts, out)
    html_path, md_path = out / "report.html", out / "report.md"
    html_path.write_text(_html(parts), encoding="utf-8")
    md_path.write_text(_markdown(parts, out), encoding="utf-8")
    return html_path, md_path


def _section(name, group, experiment, verdicts, out: Path) -> list[_Part]:
    """An experiment's section: the finding, a comparison of its runs, the group figures, then
    one subsection per run."""
    parts = [_Part("h2", name)]
    if experiment is None:
        parts.append(_Part("p", "Not in the experiment registry: no thesis figure."))
    else:
        parts.append(_Part("p", experiment.summary))
        parts.append(_Part("p", f"Thesis: {experiment.finding or 'no thesis figure'}"))
    if len(group) > 1:
        parts.append(_Part("table", table=_comparison(name, group, verdicts)))
    if experiment is not None and experiment.figures is not None:
        for png in experiment.figures(group, out / "figures"):
            labels = "; ".join(r.label + status_note(r) for r in group)
            parts.append(_Part("figure", f"{name}, all runs in this report ({labels}): "
                                         f"{Path(png).stem}", png=Path(png)))
    for run in group:
        parts += _run_parts(run, verdicts[id(run)])
    return parts


def _comparison(name, group, verdicts) -> Table:
    """The headline numbers of several runs of one experiment, side by side."""
    contact = any((r.summary or {}).get("contact") for r in group)
    if contact:
        columns = ["run", "force term", "steady normal force mean (N)", "sd (N)",
                   "predicted (N)", "relative difference (%)", "stop", "verdict"]
    else:
        columns = ["run", "tracking_x_rms_m", "tracking_z_rms_m", "F_int_Fz_peak_N", "stop",
                   "verdict"]
    table = Table(f"{name}: the runs side by side", columns)
    for run in group:
        s = _summary(run) or {}
        stop = run.stop["reason"] if run.stop else "ran to the end"
        verdict = verdicts[id(run)].status
        if contact:
            c = s.get("contact") or {}
            diff = c.get("relative_difference")
            table.add(run.label, s.get("controller", {}).get("force_term"),
                      c.get("normal_force_mean_N"), c.get("normal_force_sd_N"),
                      c.get("predicted_normal_force_N"), None if diff is None else 100 * diff,
                      stop, verdict)
        else:
            table.add(run.label, s.get("tracking_x_rms_m"), s.get("tracking_z_rms_m"),
                      s.get("F_int_Fz_peak_N"), stop, verdict)
    return table


def _run_parts(run: LoadedRun, verdict) -> list[_Part]:
    """One run's subsection: verdict, stop, statics, tables, metrics, figures."""
    parts = [_Part("h3", run.label),
             _Part("p", f"Forcer: {verdict.line()}", css="verdict " + verdict.status.replace(" ", "-")),
             _Part("p", f"folder: {run.folder}", css="note")]
    if run.stop is not None:
        kind = {"safety": "ended on a safety stop", "interrupted": "interrupted",
                "killed": "killed (history truncated)"}.get(run.stop["kind"], run.stop["kind"])
        parts.append(_Part("p", f"{kind}: {run.stop['reason']}", css="stop"))
    if run.fault_report is not None:
        parts.append(_Part("table", table=_fault_table(run.fault_report)))
    if run.truncated:
        t = run.history.array("t", slice(-1, None)) if run.history.rows else []
        end = f" at t = {t[0]:.2f} s" if len(t) else ""
        parts.append(_Part("p", f"history truncated: {run.history.rows} rows, ending{end} "
                                "(the last flush before the run ended)", css="stop"))
    if run.kind == "scenario" and run.history is not None:
        check = statics_check(run)
        if check is not None:
            parts.append(_Part("p", f"closed-loop statics of the {check['force_term']} law "
                                    "predict the slow contact forces to "
                                    f"{100 * check['median_relative_error']:.1f} % (median over "
                                    f"{check['samples']} samples)"))
    for data in run.tables:
        parts.append(_Part("table", table=Table.from_dict(data)))
    metrics = _metrics(run)
    if metrics.rows:
        parts.append(_Part("table", table=metrics))
    figures = run.figures
    if run.kind == "scenario" and run.history is not None and not any(
            f.name in STANDARD_FIGURES for f in figures):
        write_figures(run)
        figures = sorted(run.folder.glob("*.png"))
    order = list(STANDARD_FIGURES)
    figures = sorted(figures, key=lambda f: (order.index(f.name) if f.name in order
                                             else len(order), f.name))
    for png in figures:
        parts.append(_Part("figure", _caption(run, png), png=png))
    return parts


def _fault_table(report: dict, last: int = 8) -> Table:
    """The fault report's last servo cycles, one row each (fault_report.json has all 50 of
    every channel, and the raw packets)."""
    faults = "; ".join(f"{f['kind']} from {f['start_s']:g} s" + (
        f" on channel {f['channel']}" if f["channel"] else "") for f in report["faults"])
    table = Table(f"Fault report: the last {last} servo cycles before the stop ({report['phase']})",
                  ["t (s)", "sensor reads missed", "|F_int| max (N, N m)", "|tau| max (N m)",
                   "|current| max (A)"],
                  notes=[f"injected: {faults}" if faults else "no injected fault",
                         "fault_report.json holds the last 50 cycles of every channel and the "
                         "last 50 sensor packets"])
    c = report["cycles"]
    for i in range(max(0, len(c["t"]) - last), len(c["t"])):
        table.add(f"{c['t'][i]:.3f}", int(c["sensor_missed"][i]),
                  f"{max(map(abs, c['F_int'][i])):.2f}", f"{max(map(abs, c['tau'][i])):.2f}",
                  f"{max(map(abs, c['current'][i])):.3f}")
    return table


def _summary(run: LoadedRun) -> dict | None:
    """The run's summary; for a killed run (none saved) computed from its truncated history."""
    if run.summary is not None or run.record is None or not run.truncated or not run.history.rows:
        return run.summary
    return summarize(run.config(), run.history, None, 0.0)


def _metrics(run: LoadedRun) -> Table:
    """The summary's scalar numbers (nested ones as "group.key"), names as saved."""
    title = f"{run.label}: metrics"
    if run.summary is None:
        title += " (computed from the truncated history)"
    table = Table(title, ["metric", "value"])
    for key, value in (_summary(run) or {}).items():
        items = value.items() if isinstance(value, dict) else [(None, value)]
        for sub, v in items:
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                table.add(key if sub is None else f"{key}.{sub}", v)
    return table


def _caption(run: LoadedRun, png: Path) -> str:
    """The run's label, then what the figure shows and what sets the run apart."""
    what = STANDARD_FIGURES.get(png.name) or OTHER_FIGURES.get(png.name, png.stem)
    if run.record is not None and png.name in ("xz_path.png", "xz_time.png"):
        surface = contact_surface(run.config())
        if surface is not None:
            what += f"; {surface_label(surface)} ({run.config().scene})"
    band = (run.summary or {}).get("controller", {}).get("deadband")
    if png.name == "force_time.png" and band and any(band):
        what += f"; deadband ±{band[0]:g} N, ±{band[1]:g} N m"
    return f"{run.label}{status_note(run)}: {what}"


# -- rendering ------------------------------------------------------------------------------------
def _html(parts: list[_Part]) -> str:
    body = []
    for part in parts:
        if part.kind == "table":
            body.append(part.table.to_html())
        elif part.kind == "figure":
            data = base64.b64encode(part.png.read_bytes()).decode("ascii")
            mime = "image/gif" if part.png.suffix == ".gif" else "image/png"
            body.append(f"<figure><img alt=\"{html.escape(part.text)}\" "
                        f"src=\"data:{mime};base64,{data}\">"
                        f"<figcaption>{html.escape(part.text)}</figcaption></figure>")
        elif part.kind == "p":
            css = f" class=\"{part.css}\"" if part.css else ""
            body.append(f"<p{css}>{html.escape(part.text)}</p>")
        else:
            body.append(f"<{part.kind}>{html.escape(part.text)}</{part.kind}>")
    return ("<!doctype html><html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>Forcer report</title><style>{STYLE}</style></head><body>\n"
            + "\n".join(body) + "\n</body></html>\n")


def _markdown(parts: list[_Part], out: Path) -> str:
    lines = []
    for part in parts:
        if part.kind == "table":
            lines.append(part.table.to_markdown())
        elif part.kind == "figure":
            link = Path(os.path.relpath(part.png.resolve(), out.resolve())).as_posix()
            alt = part.text.replace("[", "\\[").replace("]", "\\]")
            lines.append(f"![{alt}]({link})\n\n*{alt}*")
        elif part.kind == "p":
            lines.append(f"**{part.text}**" if part.css == "stop" else part.text)
        else:
            lines.append("#" * int(part.kind[1]) + " " + part.text)
    return "\n\n".join(lines) + "\n"
