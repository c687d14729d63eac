"""``forcer report DIR...``: one self-contained HTML page (figures embedded) and a Markdown
file, Forcer's numbers beside the thesis's for every run folder given, with a one-line verdict
per experiment. Reads saved results only (summary.json, table.md, *.png)."""

from __future__ import annotations

import base64
import html
import os
import json
from pathlib import Path

__all__ = ["THESIS_FINDINGS", "write_report"]

# What the thesis reported (thesis-notes.md sections 6-7), per experiment name.
THESIS_FINDINGS = {
    "linear": "tracking errors up to 2.7 cm in X and 6.8 cm in Z mid-way; stick-slip pauses",
    "circular": "oscillates about the path, lags it, and runs displaced slightly left of (-X) "
                "and above (+Z) it; stick-slip stops (section 5.3.1.3)",
    "stationary": "tracked well but for a 1.5 cm jump in X (stiction) and a 0.5 cm start-up "
                  "jump, left uncorrected (section 5.3.1.1)",
    "velocity-effects": "4 interpolations (faster) against 19: faster motion tracks worse",
    "compliance-active": "active compliance: mean normal force 2-3 N, peaks 13 N",
    "compliance-active-thesis-law": "active compliance: mean normal force 2-3 N, peaks 13 N",
    "compliance-passive": "passive compliance (joint-5 PD only): about 10 N normal, 4 N tangential",
    "plate-press": "(not a thesis test) the sign proof: Hogan's law gives K d, the printed term "
                   "K d / (1 + 2 M / Lambda)",
    "force-accuracy": "Table 5.2: errors up to about 4-6 N and 1.5 N m where joints 4 and 6 "
                      "moved, blamed on encoder calibration",
    "timing": "Table 5.3: 9.85 ms per servo cycle on the PDP-11/73 (law 7.50, interpolation "
              "0.70, force 1.40, overhead 0.25 ms)",
    "sample-time": "recommendation: a shorter sample time (a separate force processor)",
}


def _compliance_verdict(name: str, s: dict, folder: Path, context: dict) -> str:
    from forcer.organizer.statics import statics_check

    mean = abs(s.get("F_int_Fz_mean_in_contact_N", 0))
    check = statics_check(folder)
    statics = (f"; closed-loop statics of this law predict the slow contact forces to "
               f"{100 * check['median_relative_error']:.0f} % (median; plant friction "
               f"{s.get('plant', {}).get('friction', '?')})" if check else "")
    stop = f"; stopped: {s['stopped']}" if s.get("stopped") else ""
    passive = context.get("compliance-passive")
    if name == "compliance-passive" or passive is None:
        return f"mean normal force in contact {mean:.1f} N, peak {s.get('F_int_Fz_peak_N', 0):.1f} N{statics}{stop}"
    ratio = mean / max(abs(passive.get("F_int_Fz_mean_in_contact_N", 0)), 1e-9)
    term = s.get("controller", {}).get("force_term")
    if term == "thesis":
        head = ("reproduced with the printed sign" if ratio < 0.75 else "not reproduced") + (
            f": active {mean:.1f} N is {ratio:.2f} x the passive (thesis about 1/3); the printed "
            "term divides K e by 1 + 2 M / Lambda")
    else:
        head = (f"not reproduced with Hogan's law: active {mean:.1f} N is {ratio:.2f} x the "
                "passive; Hogan's law delivers K (x0 - x), so the thesis's lower active force "
                "came from its printed sign")
    return head + statics + stop


def _verdict(name: str, s: dict, folder: Path, context: dict) -> str:
    """One line: is the thesis's finding reproduced, and why not where it is not."""
    if name == "linear":
        x, z = 100 * s.get("tracking_x_max_m", 0), 100 * s.get("tracking_z_max_m", 0)
        ok = 0.3 < z / 6.8 < 3.0
        return (f"{'reproduced' if ok else 'not reproduced'}: largest errors {x:.1f} cm (X), "
                f"{z:.1f} cm (Z) beside 2.7 and 6.8 cm; friction without compensation and the "
                "thesis model against the corke-1994 plant set their size")
    if name.startswith("compliance"):
        return _compliance_verdict(name, s, folder, context)
    if name == "stationary":
        x, z = 100 * s.get("tracking_x_max_m", 0), 100 * s.get("tracking_z_max_m", 0)
        ok = max(x, z) < 3.0
        return (f"{'reproduced' if ok else 'not reproduced'}: largest errors {x:.1f} cm (X), "
                f"{z:.1f} cm (Z) beside the thesis's 1.5 cm jump; stiction leaves small errors "
                "uncorrected" + ("" if ok else ", and here the thesis model's gravity against "
                                 "the corke-1994 plant adds a steady offset"))
    if name == "circular":
        ex, ez = s.get("tracking_x_mean_m", 0), s.get("tracking_z_mean_m", 0)
        left, above = ex > 0, ez < 0          # error = x0 - x
        ok = left and above
        return (f"{'reproduced' if ok else 'partly reproduced'}: the track runs on average "
                f"{100 * abs(ex):.1f} cm {'left of' if left else 'right of'} and "
                f"{100 * abs(ez):.1f} cm {'above' if above else 'below'} the path (thesis: "
                "left and above), RMS errors "
                f"{100 * s.get('tracking_x_rms_m', 0):.1f} / {100 * s.get('tracking_z_rms_m', 0):.1f} cm")
    if name == "plate-press":
        return "see the table: the steady press under each force term beside its prediction"
    if name == "force-accuracy":
        return (f"offsets alone give at most {s['ready_pose_max_force_error_N']:.2f} N: not the "
                "thesis's 4-6 N, which a wrist-angle-dependent load reproduces; multi-pose "
                f"calibration brings every case to {s['multi_pose_max_force_error_N']:.3f} N")
    if name == "timing":
        total = s["rows_us"]["total"]
        return (f"a servo cycle takes {total:.0f} us here, {9850 / total:.0f}x faster than the "
                "PDP-11/73")
    if name == "sample-time":
        cases = s["cases"]
        ripple = {k: v["Fz_ripple_in_contact_N"] for k, v in cases.items()}
        return ("reproduced: the force ripple on the plate falls from "
                f"{ripple.get('14ms', 0):.2f} N at 14 ms to {ripple.get('1ms', 0):.2f} N at 1 ms "
                "with a 1 ms sensor")
    return "see the figures"


def _embed(png: Path) -> str:
    data = base64.b64encode(png.read_bytes()).decode("ascii")
    return f'<img alt="{html.escape(png.stem)}" src="data:image/png;base64,{data}">'


def write_report(run_dirs, out_dir) -> tuple[Path, Path]:
    """Write report.html and report.md into ``out_dir`` from the given run folders."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    md = ["# Forcer report", "", "Forcer's numbers beside the thesis's, one section per run.", ""]
    body = ["<h1>Forcer report</h1>",
            "<p>Forcer's numbers beside the thesis's, one section per run.</p>"]
    summary_rows = []
    loaded = []
    for folder in map(Path, run_dirs):
        summary_file = folder / "summary.json"
        if not summary_file.exists():
            raise FileNotFoundError(f"{folder}: no summary.json; run it with 'forcer run' first")
        s = json.loads(summary_file.read_text())
        name = folder.name if folder.name in THESIS_FINDINGS else s.get("name", folder.name)
        loaded.append((folder, name, s))
    context = {name: s for _, name, s in loaded}
    for folder, name, s in loaded:
        verdict = _verdict(name, s, folder, context)
        thesis = THESIS_FINDINGS.get(name, "no thesis figure")
        summary_rows.append((name, thesis, verdict))
        md += [f"## {name}", "", f"- thesis: {thesis}", f"- Forcer: {verdict}"]
        body += [f"<h2>{html.escape(name)}</h2>", "<ul>",
                 f"<li><b>thesis</b>: {html.escape(thesis)}</li>",
                 f"<li><b>Forcer</b>: {html.escape(verdict)}</li>", "</ul>"]
        if s.get("stopped"):
            md.append(f"- stopped: {s['stopped']}")
            body.append(f"<p><b>stopped</b>: {html.escape(str(s['stopped']))}</p>")
        table = folder / "table.md"
        if table.exists():
            md += ["", table.read_text()]
            body.append(f"<pre>{html.escape(table.read_text())}</pre>")
        metrics = {k: v for k, v in s.items() if isinstance(v, (int, float)) and k != "name"}
        if metrics:
            md += ["", "| metric | value |", "|---|---|"]
            md += [f"| {k} | {v:.4g} |" for k, v in metrics.items()]
            body.append("<table><tr><th>metric</th><th>value</th></tr>" + "".join(
                f"<tr><td>{html.escape(k)}</td><td>{v:.4g}</td></tr>" for k, v in metrics.items())
                + "</table>")
        for png in sorted(folder.glob("*.png")):
            md.append(f"\n![{png.stem}]({os.path.relpath(png, out)})")
            body.append(_embed(png))
        md.append("")
    overview_md = ["## Overview", "", "| experiment | thesis | Forcer |", "|---|---|---|"]
    overview_md += [f"| {n} | {t} | {v} |" for n, t, v in summary_rows]
    overview_html = ("<h2>Overview</h2><table><tr><th>experiment</th><th>thesis</th>"
                     "<th>Forcer</th></tr>" + "".join(
                         f"<tr><td>{html.escape(n)}</td><td>{html.escape(t)}</td>"
                         f"<td>{html.escape(v)}</td></tr>" for n, t, v in summary_rows)
                     + "</table>")
    md = md[:4] + overview_md + [""] + md[4:]
    style = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.4}"
             "img{max-width:100%;display:block;margin:1em 0}table{border-collapse:collapse}"
             "td,th{border:1px solid #ccc;padding:2px 8px;vertical-align:top}pre{background:#f6f6f6;"
             "padding:8px;overflow:auto}")
    page = ("<!doctype html><html><head><meta charset='utf-8'><title>Forcer report</title>"
            f"<style>{style}</style></head><body>" + body[0] + body[1] + overview_html
            + "".join(body[2:]) + "</body></html>")
    html_path, md_path = out / "report.html", out / "report.md"
    html_path.write_text(page)
    md_path.write_text("\n".join(md))
    return html_path, md_path
