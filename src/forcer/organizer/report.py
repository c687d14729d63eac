"""``forcer report DIR...``: one self-contained HTML page (figures embedded) and a Markdown
file beside it, Forcer's numbers beside the thesis's for every run folder given.

The page opens with the headline table: a row per experiment with a thesis finding or a
project target (the registry's ``what``, ``thesis_figure`` and ``headline``; a sweep of an
experiment gives its row the trials' success count), the verdict coloured, each row linked to
its section; then a table of contents, then one section per experiment. Runs are read
through :mod:`forcer.organizer.results` only and grouped by experiment (several runs of one
experiment share a section with a comparison table and the experiment's group figures); a
run is named in words (:func:`~forcer.organizer.registry.run_heading`). A run's metric table
holds its headline numbers only, named and in units by the catalogue
(:mod:`forcer.organizer.metrics`), closed-form comparisons only where they apply
(:func:`~forcer.organizer.results.comparison_applies`); above it, each design check that
applies with its criterion and pass or fail (:func:`~forcer.organizer.results.design_checks`,
:func:`~forcer.organizer.statics.statics_design_check`); the whole summary is folded away
beneath it. A run that is not in the registry gets "no thesis figure" and still its numbers
and figures. Both files are rendered from one list of parts (headings, paragraphs,
:class:`~forcer.organizer.tables.Table` s, figures, the contents, folded tables), so they say
the same.
"""

from __future__ import annotations

import base64
import html
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

from forcer.errors import ForcerError
from forcer.organizer.metrics import describe, flatten, headline_keys
from forcer.organizer.plots import status_note, surface_label, write_figures
from forcer.organizer.registry import (
    DEFAULT_REGISTRY,
    INTERRUPTED,
    Registry,
    combined_status,
    judge,
    run_heading,
    run_words,
    sweep_headline,
)
from forcer.organizer.results import (
    LoadedRun,
    ResultsError,
    contact_surface,
    design_checks,
    load_run,
    summarize,
)
from forcer.organizer.statics import statics_design_check
from forcer.organizer.sweep import histogram_key
from forcer.organizer.tables import Cell, Table, format_cell

__all__ = ["anchor", "write_report"]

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
body{font-family:system-ui,sans-serif;max-width:1150px;margin:1.2em auto;padding:0 1em;
line-height:1.45;color:#222;overflow-wrap:anywhere}
h1{border-bottom:2px solid #444;margin:0.2em 0 0.3em}
h2{margin-top:2.2em;border-bottom:1px solid #bbb}
h3{margin-top:1.6em}
.table-wrap{overflow-x:auto;max-width:100%;margin:1em 0}
table{border-collapse:collapse;font-size:0.9em;overflow-wrap:normal}
caption{caption-side:top;text-align:left;font-weight:bold;padding:4px 0}
th,td{border:1px solid #ccc;padding:3px 8px;vertical-align:top;text-align:left}
th{background:#f0f0f0}tbody tr:nth-child(even){background:#fafafa}
table.headline{font-size:0.8em;line-height:1.2;width:100%}table.headline td{padding:2px 5px}
table.headline td:nth-child(1){width:19%}table.headline td:nth-child(2){width:24%}
table.headline td:last-child{white-space:nowrap}
figure{margin:1.2em 0}img{max-width:100%;border:1px solid #ddd}
figcaption{font-size:0.9em;color:#444;margin-top:4px}
.reproduced{background:#d9f2d9}.partly-reproduced{background:#fbe9c6}
.not-reproduced{background:#f7d4d4}.interrupted,.no-thesis-figure{background:#e6e6e6}
p.verdict{padding:4px 8px;border-left:6px solid #888}p.reproduced{border-color:#2a2}
p.partly-reproduced{border-color:#d90}p.not-reproduced{border-color:#c22}
.stop{padding:4px 8px;background:#fde8e8;border:1px solid #c22}
.note{font-size:0.9em;color:#555}
p.check{padding:2px 8px;border-left:4px solid #888}
p.pass{border-color:#2a2}p.fail{border-color:#c22}
.missing{padding:4px 8px;border:1px dashed #999;color:#444}
nav.toc{font-size:0.9em}nav.toc ul{columns:3;margin:0.3em 0;padding-left:1.2em}
details{margin:0.6em 0}summary{cursor:pointer;color:#444}
"""


@dataclass
class _Part:
    """One piece of the report: kind "h1" "h2" (with its ``anchor``) "h3", "p" (with a CSS
    class), "table" (with a CSS class), "figure" (a PNG and its caption), "toc" (``items``:
    (text, anchor) of each section) or "details" (a table folded away under ``text``)."""

    kind: str
    text: str = ""
    css: str = ""
    table: Table | None = None
    png: Path | None = None
    anchor: str = ""
    items: list = field(default_factory=list)

    @property
    def the_table(self) -> Table:
        """The table of a "table" or "details" part."""
        if self.table is None:
            raise ForcerError(f"a {self.kind!r} part without its table")
        return self.table

    @property
    def the_png(self) -> Path:
        """The image of a "figure" part."""
        if self.png is None:
            raise ForcerError(f"a {self.kind!r} part without its image")
        return self.png


def anchor(name: str) -> str:
    """A section's anchor: its heading lower-cased, spaces as hyphens, other punctuation
    dropped (as Markdown renderers make heading anchors, so one link serves both files)."""
    return re.sub(r"[^a-z0-9 _-]", "", name.lower()).replace(" ", "-")


def write_report(
    folders, out_dir, registry: Registry = DEFAULT_REGISTRY, about: str = ""
) -> tuple[Path, Path]:
    """Write report.html and report.md into ``out_dir`` from the given run folders.

    Args:
        folders: run folders (closed-loop runs, experiments, sweeps), in the order to report
            them.
        out_dir: where the report goes; group figures go to ``out_dir/figures/``.
        registry: the experiments (findings, verdicts, headline figures, group figures).
        about: a line on what made these runs, under the title (the demo: which version).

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
    others = {
        name: next((r for r in group if r.summary is not None), group[0])
        for name, group in groups.items()
    }
    verdicts = {id(run): judge(registry.find(run.name), run, others) for run in runs}
    parts = [
        _Part("h1", "Forcer report"),
        _Part(
            "p",
            f"Forcer's numbers beside the thesis's: {len(runs)} run(s) of "
            f"{len(groups)} experiment(s). The headline first, then one section "
            "per experiment." + (f" {about}" if about else ""),
            css="note",
        ),
    ]
    headline = _headline(runs, registry, verdicts, others)
    if headline.rows:
        parts.append(_Part("table", table=headline, css="headline"))
    parts.append(
        _Part(
            "toc",
            items=[
                (_toc_text(name, group, registry), anchor(name)) for name, group in groups.items()
            ],
        )
    )
    for name, group in groups.items():
        parts += _section(name, group, registry, verdicts, out)
    html_path, md_path = out / "report.html", out / "report.md"
    html_path.write_text(_html(parts), encoding="utf-8")
    md_path.write_text(_markdown(parts, out), encoding="utf-8")
    return html_path, md_path


def _experiment_of(run: LoadedRun) -> str:
    """The experiment a run is of: its own name, or for a sweep the experiment swept."""
    return run.sweep_of or run.name


def _headline(runs, registry: Registry, verdicts, others) -> Table:
    """The headline table: a row per experiment in the report that has a headline row (in the
    order of its first run), its runs' and sweeps' figures side by side."""
    table = Table(
        "What Forcer reproduces (each row links to its section)",
        ["what", "thesis", "Forcer", "verdict"],
    )
    for name in dict.fromkeys(_experiment_of(r) for r in runs):
        experiment = registry.find(name)
        if experiment is None or not experiment.what:
            continue
        mine = [r for r in runs if _experiment_of(r) == name]
        figures = []
        for run in mine:
            figures.append(_headline_figure(experiment, run, verdicts[id(run)], others))
        sweep = next((r for r in mine if r.sweep_of is not None), None)
        status = combined_status(verdicts[id(r)].status for r in mine)
        table.add(
            Cell(experiment.what, link=anchor(mine[0].name)),
            experiment.thesis_figure,
            Cell("; ".join(figures), link=anchor(sweep.name) if sweep else ""),
            Cell(status, css=status.replace(" ", "-")),
        )
    return table


def _headline_figure(experiment, run: LoadedRun, verdict, others) -> str:
    """One run's short figure for the headline table, prefixed with what sets it apart when
    that is something (a sweep: "sweep")."""
    if run.sweep_of is not None:
        text = (experiment.sweep_headline or sweep_headline)(run)
        return f"sweep: {text}"
    if verdict.status == INTERRUPTED or run.summary is None:
        text = "interrupted"
    elif experiment.headline is not None:
        text = experiment.headline(run, others) + status_note(run)
    else:
        text = verdict.status
    words = run_words(run)
    return f"{words}: {text}" if words else text


def _toc_text(name: str, group, registry: Registry) -> str:
    experiment = registry.find(_experiment_of(group[0]))
    what = experiment.what if experiment is not None else ""
    return f"{what} ({name})" if what else name


def _section(name, group, registry: Registry, verdicts, out: Path) -> list[_Part]:
    """An experiment's section: the finding, a comparison of its runs, the group figures, then
    one subsection per run."""
    experiment = registry.find(name)
    parts = [_Part("h2", name, anchor=anchor(name))]
    swept = registry.find(group[0].sweep_of) if group[0].sweep_of else None
    if swept is not None:
        parts.append(
            _Part(
                "p",
                f"A sweep of {swept.name}: its trials, a row each, and the "
                "distributions of their headline numbers. "
                f"{swept.name}: {swept.summary}",
            )
        )
        parts.append(_Part("p", f"Thesis: {swept.finding or 'no thesis figure'}"))
    elif experiment is None:
        parts.append(_Part("p", "Not in the experiment registry: no thesis figure."))
    else:
        parts.append(_Part("p", experiment.summary))
        parts.append(_Part("p", f"Thesis: {experiment.finding or 'no thesis figure'}"))
    if len(group) > 1:
        parts.append(_Part("table", table=_comparison(name, group, registry, verdicts)))
    if experiment is not None and experiment.figures is not None:
        for png in experiment.figures(group, out / "figures"):
            labels = "; ".join((run_words(r, registry) or r.name) + status_note(r) for r in group)
            parts.append(
                _Part(
                    "figure",
                    f"{name}, all runs in this report ({labels}): {Path(png).stem}",
                    png=Path(png),
                )
            )
    for run in group:
        parts += _run_parts(run, registry, verdicts[id(run)])
    return parts


def _comparison(name, group, registry: Registry, verdicts) -> Table:
    """The headline numbers of several runs of one experiment, side by side (the union of
    their headline keys, in order)."""
    flats = [flatten(_summary(r) or {}) for r in group]
    keys = list(dict.fromkeys(k for r, flat in zip(group, flats) for k in headline_keys(r, flat)))
    table = Table(
        f"{name}: the runs side by side",
        ["run", *(describe(k).label for k in keys), "stop", "verdict"],
    )
    for run, flat in zip(group, flats):
        status = verdicts[id(run)].status
        table.add(
            run_words(run, registry) or run.name,
            *(describe(k).shown(flat.get(k)) if k in flat else None for k in keys),
            run.stop["reason"] if run.stop else "ran to the end",
            Cell(status, css=status.replace(" ", "-")),
        )
    return table


def _run_parts(run: LoadedRun, registry: Registry, verdict) -> list[_Part]:
    """One run's subsection: verdict, stop, design checks, tables, metrics (the whole summary
    folded beneath), figures."""
    heading = run_heading(run, registry)
    parts = [
        _Part("h3", heading),
        _Part("p", f"Forcer: {verdict.line()}", css="verdict " + verdict.status.replace(" ", "-")),
        _Part("p", f"folder: {run.folder}", css="note"),
    ]
    if run.stop is not None:
        kind = {
            "safety": "ended on a safety stop",
            "interrupted": "interrupted",
            "killed": "killed (history truncated)",
        }.get(run.stop["kind"], run.stop["kind"])
        parts.append(_Part("p", f"{kind}: {run.stop['reason']}", css="stop"))
    note = (run.summary or {}).get("note")
    if note:
        parts.append(_Part("p", note, css="stop"))
    if run.fault_report is not None:
        parts.append(_Part("table", table=_fault_table(run.fault_report)))
    if run.truncated and run.history is not None:
        end = (
            f" at t = {run.history.array('t', slice(-1, None))[0]:.2f} s"
            if run.history.rows
            else ""
        )
        parts.append(
            _Part(
                "p",
                f"history truncated: {run.history.rows} rows, ending{end} "
                "(the last flush before the run ended)",
                css="stop",
            )
        )
    if run.kind == "scenario" and run.record is not None:
        checks = design_checks(run.config(), _summary(run))
        statics = statics_design_check(run) if run.history is not None else None
        for check in checks + ([statics] if statics is not None else []):
            parts.append(
                _Part(
                    "p",
                    f"check {check.line()}",
                    css="check " + ("pass" if check.passed else "fail"),
                )
            )
    for data in run.tables:
        parts.append(_Part("table", table=Table.from_dict(data)))
    flat = flatten(_summary(run) or {})
    metrics = _metrics(run, heading, flat)
    if metrics.rows:
        parts.append(_Part("table", table=metrics))
    if flat:
        parts.append(
            _Part(
                "details",
                f"the whole summary: {len(flat)} values, by key",
                table=_raw_summary(heading, flat),
            )
        )
    figures = run.figures
    if (
        run.kind == "scenario"
        and run.history is not None
        and not any(f.name in STANDARD_FIGURES for f in figures)
    ):
        write_figures(run)
        figures = sorted(run.folder.glob("*.png"))
    order = list(STANDARD_FIGURES)
    figures = sorted(
        figures, key=lambda f: (order.index(f.name) if f.name in order else len(order), f.name)
    )
    for png in figures:
        parts.append(_Part("figure", _caption(run, heading, png), png=png))
    for note in (run.summary or {}).get("figure_notes", []):  # a figure that is not there
        parts.append(_Part("p", note, css="missing"))
    return parts


def _fault_table(report: dict, last: int = 8) -> Table:
    """The fault report's last servo cycles, one row each (fault_report.json has all 50 of
    every channel, and the raw packets)."""
    faults = "; ".join(
        f"{f['kind']} from {f['start_s']:g} s"
        + (f" on channel {f['channel']}" if f["channel"] else "")
        for f in report["faults"]
    )
    table = Table(
        f"Fault report: the last {last} servo cycles before the stop ({report['phase']})",
        [
            "t (s)",
            "sensor reads missed",
            "|F_int| max (N, N m)",
            "|tau| max (N m)",
            "|current| max (A)",
        ],
        notes=[
            f"injected: {faults}" if faults else "no injected fault",
            "fault_report.json holds the last 50 cycles of every channel and the "
            "last 50 sensor packets",
        ],
    )
    c = report["cycles"]
    for i in range(max(0, len(c["t"]) - last), len(c["t"])):
        table.add(
            f"{c['t'][i]:.3f}",
            int(c["sensor_missed"][i]),
            f"{max(map(abs, c['F_int'][i])):.2f}",
            f"{max(map(abs, c['tau'][i])):.2f}",
            f"{max(map(abs, c['current'][i])):.3f}",
        )
    return table


def _summary(run: LoadedRun) -> dict | None:
    """The run's summary; for a killed run (none saved) computed from its truncated history."""
    if (
        run.summary is not None
        or run.record is None
        or not run.truncated
        or run.history is None
        or not run.history.rows
    ):
        return run.summary
    return summarize(run.config(), run.history, None, 0.0)


def _metrics(run: LoadedRun, heading: str, flat: dict) -> Table:
    """The run's headline numbers (:func:`~forcer.organizer.metrics.headline_keys`), each
    named, in its unit."""
    title = f"{heading}: metrics"
    if run.summary is None:
        title += " (computed from the truncated history)"
    table = Table(title, ["metric", "value"])
    for key in headline_keys(run, flat):
        table.add(describe(key).label, describe(key).shown(flat[key]))
    return table


def _raw_summary(heading: str, flat: dict) -> Table:
    """Every value of the summary: its key, its name and unit, the value in that unit."""
    table = Table(f"{heading}: summary.json", ["key", "metric", "value"])
    for key, value in flat.items():
        shown = describe(key).shown(value)
        table.add(
            key,
            describe(key).label,
            "[" + ", ".join(map(format_cell, shown)) + "]" if isinstance(shown, list) else shown,
        )
    return table


def _caption(run: LoadedRun, heading: str, png: Path) -> str:
    """The run's heading, then what the figure shows and what sets the run apart."""
    key = histogram_key(png.name) if run.sweep_of is not None else None
    what = (
        STANDARD_FIGURES.get(png.name)
        or OTHER_FIGURES.get(png.name)
        or (f"{describe(key).name}, its distribution over the trials" if key else png.stem)
    )
    if run.record is not None and png.name in ("xz_path.png", "xz_time.png"):
        surface = contact_surface(run.config())
        if surface is not None:
            what += f"; {surface_label(surface)} ({run.config().plant.scene.name})"
    band = (run.summary or {}).get("controller", {}).get("deadband")
    if png.name == "force_time.png" and band and any(band):
        what += f"; deadband ±{band[0]:g} N, ±{band[1]:g} N m"
    return f"{heading}{status_note(run)}: {what}"


# -- rendering ------------------------------------------------------------------------------------
def _html(parts: list[_Part]) -> str:
    body = []
    for part in parts:
        if part.kind == "table":
            body.append(part.the_table.to_html(part.css))
        elif part.kind == "details":
            body.append(
                f"<details><summary>{html.escape(part.text)}</summary>"
                f"{part.the_table.to_html()}</details>"
            )
        elif part.kind == "toc":
            items = "".join(
                f'<li><a href="#{html.escape(target)}">{html.escape(text)}</a></li>'
                for text, target in part.items
            )
            body.append(f'<nav class="toc"><strong>Contents</strong><ul>{items}</ul></nav>')
        elif part.kind == "figure":
            data = base64.b64encode(part.the_png.read_bytes()).decode("ascii")
            mime = "image/gif" if part.the_png.suffix == ".gif" else "image/png"
            body.append(
                f'<figure><img alt="{html.escape(part.text)}" '
                f'src="data:{mime};base64,{data}">'
                f"<figcaption>{html.escape(part.text)}</figcaption></figure>"
            )
        elif part.kind == "p":
            css = f' class="{part.css}"' if part.css else ""
            body.append(f"<p{css}>{html.escape(part.text)}</p>")
        else:
            target = f' id="{html.escape(part.anchor)}"' if part.anchor else ""
            body.append(f"<{part.kind}{target}>{html.escape(part.text)}</{part.kind}>")
    return (
        '<!doctype html><html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>Forcer report</title><style>{STYLE}</style></head><body>\n"
        + "\n".join(body)
        + "\n</body></html>\n"
    )


def _markdown(parts: list[_Part], out: Path) -> str:
    lines = []
    for part in parts:
        if part.kind == "table":
            lines.append(part.the_table.to_markdown())
        elif part.kind == "details":
            lines.append(
                f"<details><summary>{html.escape(part.text)}</summary>\n\n"
                f"{part.the_table.to_markdown()}\n\n</details>"
            )
        elif part.kind == "toc":
            lines.append(
                "**Contents**\n\n"
                + "\n".join(f"- [{text}](#{target})" for text, target in part.items)
            )
        elif part.kind == "figure":
            link = Path(os.path.relpath(part.the_png.resolve(), out.resolve())).as_posix()
            alt = part.text.replace("[", "\\[").replace("]", "\\]")
            lines.append(f"![{alt}]({link})\n\n*{alt}*")
        elif part.kind == "p":
            lines.append(f"**{part.text}**" if part.css == "stop" else part.text)
        else:
            lines.append("#" * int(part.kind[1]) + " " + part.text)
    return "\n\n".join(lines) + "\n"
