"""The report, the figures and the statics check, on short runs made here: grouped sections,
real tables, captions that name their run, stops, interruptions and killed runs shown."""

import html.parser
import re
from pathlib import Path

import numpy as np
import pytest

from forcer.coordinator.safety import StopRequest
from forcer.organizer.plots import (MAX_POINTS, draw_figures, draw_press_comparison, envelope,
                                    write_figures)
from forcer.organizer.registry import Registry
from forcer.organizer.report import write_report
from forcer.organizer.results import ResultsError, contact_surface, load_run
from forcer.organizer.runner import build, execute, run
from forcer.organizer.scenario import load_run_config

STOP_OVERRIDES = ["duration_s=0.6", "controller.K_N_per_m=3000",
                  "trajectory.target_xz_m=[0.45212, -0.95]"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Short runs of every kind the report must handle, by role."""
    root = tmp_path_factory.mktemp("runs")
    folders = {}

    def make(role, scenario, overrides):
        folders[role] = root / role
        return run(load_run_config(scenario, overrides), folders[role])

    make("hogan", "plate-press", ["duration_s=0.8"])
    make("thesis", "plate-press", ["duration_s=0.8", "controller.force_term=thesis"])
    make("stop", "plate-press", STOP_OVERRIDES)
    make("linear", "linear", ["duration_s=0.5", "sequence=direct"])

    request = StopRequest()                    # Ctrl-C 0.2 s into the run
    config = load_run_config("plate-press", ["duration_s=0.9"])
    folders["interrupted"] = root / "interrupted"
    built = build(config, folders["interrupted"], request,
                  progress=lambda t: t >= 0.2 and request.request("test", 2))
    execute(config, built, folders["interrupted"])

    config = load_run_config("plate-press", ["duration_s=0.7"])      # killed: never closed
    folders["killed"] = root / "killed"
    built = build(config, folders["killed"])
    built.servo.run_impedance(built.interpolator, 250)
    built.servo.parallel.close()
    return folders


@pytest.fixture(scope="module")
def report(runs, tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    html_path, md_path = write_report(list(runs.values()), out)
    return out, html_path.read_text(encoding="utf-8"), md_path.read_text(encoding="utf-8")


class _Page(html.parser.HTMLParser):
    """Headings with the text under them, tables, <pre> texts, and each figure's image and
    caption."""

    def __init__(self):
        super().__init__()
        self.sections, self.pres, self.figures, self.tables = [], [], [], 0
        self.stops, self._tag, self._class = [], None, None

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag in ("h2", "h3", "pre", "figcaption") or (tag == "p" and attrs.get("class")):
            self._tag, self._class = tag, attrs.get("class")
            if tag in ("h2", "h3"):
                self.sections.append([tag, "", ""])
            elif tag == "pre":
                self.pres.append("")
        elif tag == "table":
            self.tables += 1
        elif tag == "img":
            self.figures.append([attrs.get("src", ""), None])

    def handle_endtag(self, tag):
        if tag == self._tag:
            self._tag = None

    def handle_data(self, data):
        if self._tag in ("h2", "h3"):
            self.sections[-1][1] += data
        elif self._tag == "pre":
            self.pres[-1] += data
        elif self._tag == "figcaption":
            self.figures[-1][1] = (self.figures[-1][1] or "") + data
        elif self._tag == "p" and self._class == "stop":
            self.stops.append(data)
        if self.sections and self._tag != "h2" and self._tag != "h3":
            self.sections[-1][2] += data


def _page(text) -> _Page:
    page = _Page()
    page.feed(text)
    return page


def _run_section(page, label):
    """The text of the h3 subsection headed ``label``."""
    found = [body for tag, head, body in page.sections if tag == "h3" and head == label]
    assert len(found) == 1, f"{len(found)} subsections headed {label!r}"
    return found[0]


def test_the_html_has_tables_and_no_markdown_in_pre(report):
    _, text, md = report
    page = _page(text)
    assert page.tables >= 3
    assert not [p for p in page.pres if "|---" in p or "```" in p]
    assert "```" not in md and "|---|" in md       # Markdown tables in the Markdown file


def test_runs_of_one_experiment_share_a_section_told_apart_by_overrides(report, runs):
    _, text, _ = report
    page = _page(text)
    h2 = [head for tag, head, _ in page.sections if tag == "h2"]
    assert h2.count("plate-press") == 1 and h2.count("linear") == 1
    hogan, thesis = load_run(runs["hogan"]), load_run(runs["thesis"])
    assert hogan.label != thesis.label
    start = [i for i, (tag, head, _) in enumerate(page.sections) if head == "plate-press"][0]
    inside = [head for tag, head, _ in page.sections[start + 1:] if tag == "h3"]
    assert hogan.label in inside[:5] and thesis.label in inside[:5]
    comparison = page.sections[start][2]
    assert "the runs side by side" in comparison
    for r in (hogan, thesis):
        assert f"{r.summary['contact']['predicted_normal_force_N']:.4g}" in comparison
        assert r.summary["controller"]["force_term"] in comparison


def test_every_figure_is_embedded_with_a_caption_naming_its_run(report, runs):
    _, text, md = report
    labels = [load_run(f).label for f in runs.values()]
    page = _page(text)
    assert len(page.figures) == 3 * len(runs) + 1               # three per run + the group
    for src, caption in page.figures:
        assert src.startswith("data:image/png;base64,")
        assert caption and any(label in caption for label in labels), caption
    out = report[0]
    links = re.findall(r"!\[.*?\]\((.+?\.png)\)", md)
    assert len(links) == len(page.figures)
    assert all(not Path(link).is_absolute() and (out / link).exists() for link in links)
    assert any(link.startswith("figures/") for link in links)


def test_a_run_that_ended_on_a_safety_stop_is_not_reproduced_and_shows_why(report, runs):
    stopped = load_run(runs["stop"])
    assert stopped.stop["kind"] == "safety" and "MAXFOR" in stopped.stop["reason"]
    page = _page(report[1])
    body = _run_section(page, stopped.label)
    assert "Forcer: reproduced" not in body and "Forcer: not reproduced" in body
    assert any(stopped.stop["reason"] in s for s in page.stops)
    # its fault report: the last cycles before the stop, from fault_report.json
    cycles = stopped.fault_report["cycles"]
    assert "Fault report: the last 8 servo cycles before the stop (impedance)" in body
    assert f"{cycles['t'][-1]:.3f}" in body and "no injected fault" in body


def test_interrupted_and_killed_runs_are_reported_as_such(report, runs):
    interrupted, killed = load_run(runs["interrupted"]), load_run(runs["killed"])
    assert interrupted.stop["kind"] == "interrupted" and not interrupted.truncated
    assert 0.2 <= interrupted.summary["simulated_s"] < 0.5
    assert killed.stop["kind"] == "killed" and killed.truncated and killed.history.rows == 200
    page = _page(report[1])
    body = _run_section(page, interrupted.label)
    assert "Forcer: interrupted" in body and "interrupted by test" in body
    body = _run_section(page, killed.label)
    assert "Forcer: interrupted" in body and "history truncated: 200 rows" in body
    assert "metrics (computed from the truncated history)" in body
    titles = {r.label: draw_figures(r)["xz_path.png"].axes[0].get_title().replace("\n", " ")
              for r in (interrupted, killed)}
    assert titles[interrupted.label].endswith("(interrupted)")
    assert titles[killed.label].endswith("(history truncated)")


def test_the_xz_figure_of_a_contact_run_draws_the_surface_across_the_path(runs):
    loaded = load_run(runs["hogan"])
    normal, height = contact_surface(loaded.config())
    figures = draw_figures(loaded)
    ax = figures["xz_path.png"].axes[0]
    assert loaded.label in ax.get_title().replace("\n", " ")
    surface = [line for line in ax.lines if line.get_label().startswith("contact surface")]
    assert len(surface) == 1
    assert np.allclose(surface[0].get_ydata(), height)
    x = surface[0].get_xdata()
    tip = loaded.history.array("tip")[:, 0]
    assert x.min() < tip.min() and x.max() > tip.max()
    written = write_figures(loaded)
    assert [p.name for p in written] == ["xz_path.png", "xz_time.png", "force_time.png"]
    assert all(p.stat().st_size > 1000 for p in written)


def test_free_space_figures_draw_no_surface_and_say_the_deadband_zeroed_the_force(runs):
    loaded = load_run(runs["linear"])
    assert contact_surface(loaded.config()) is None
    figures = draw_figures(loaded)
    assert not [l for l in figures["xz_path.png"].axes[0].lines
                if l.get_label().startswith("contact surface")]
    band = loaded.summary["controller"]["deadband"][0]
    assert band > 0 and not np.any(loaded.history.array("F_int")[:, :3])
    texts = [t.get_text() for ax in figures["force_time.png"].axes for t in ax.texts]
    assert f"the ±{band:g} N deadband zeroed every sample" in texts
    press = draw_figures(load_run(runs["hogan"]))["force_time.png"]
    assert not [t for ax in press.axes for t in ax.texts]


def test_the_press_comparison_has_a_line_and_a_prediction_per_run(runs):
    loaded = [load_run(runs[role]) for role in ("hogan", "thesis")]
    ax = draw_press_comparison(loaded).axes[0]
    solid = [l for l in ax.lines if l.get_linestyle() == "-"]
    dashed = [l for l in ax.lines if l.get_linestyle() == "--"]
    assert [l.get_label().split(";")[0] for l in solid] == ["hogan [duration_s=0.8]",
                                                             "thesis [duration_s=0.8]"]
    assert sorted(float(l.get_ydata()[0]) for l in dashed) == sorted(
        r.summary["contact"]["predicted_normal_force_N"] for r in loaded)


def test_envelope_thins_long_lines_and_keeps_their_extremes():
    t = np.arange(1_200_000) * 1e-3                  # 20 minutes at 1 ms
    y = np.sin(t)
    y[654_321] = 5.0
    tt, yy = envelope(t, y)
    assert len(yy) <= MAX_POINTS and len(tt) == len(yy)
    assert yy.max() == 5.0 and yy.min() == y.min()
    assert np.all(np.diff(tt) >= 0)
    short = np.arange(10.0)
    assert envelope(short, short)[1] is short


def test_runs_outside_the_registry_get_no_thesis_figure_but_their_numbers(runs, tmp_path):
    html_path, md_path = write_report([runs["hogan"]], tmp_path, registry=Registry())
    md = md_path.read_text()
    assert "no thesis figure" in md
    assert "contact.normal_force_mean_N" in md
    assert "Forcer: reproduced" not in md


def test_folders_without_a_run_are_refused_in_one_line(tmp_path):
    with pytest.raises(ResultsError, match="no summary.json") as info:
        write_report([tmp_path], tmp_path / "r")
    assert "\n" not in str(info.value)
    with pytest.raises(ResultsError):
        write_report([], tmp_path / "r")
    assert not (tmp_path / "r").exists()


def test_statics_check_uses_the_runs_own_controller_model(runs):
    from forcer.organizer.statics import statics_check

    check = statics_check(load_run(runs["thesis"]))
    assert check["force_term"] == "thesis" and check["samples"] > 20
    assert check["median_relative_error"] < 0.05
    assert statics_check(load_run(runs["linear"])) is None          # no contact
