"""The report, the figures and the statics check, on short runs made here: the headline table
and the contents, grouped sections, runs named in words, metric tables named by the catalogue
(the whole summary folded), comparisons only where they apply, real tables, captions that name
their run, stops, interruptions and killed runs shown."""

import html.parser
import re
from pathlib import Path

import numpy as np
import pytest

from forcer.coordinator.safety import StopRequest
from forcer.organizer.plots import (MAX_POINTS, draw_figures, draw_press_comparison, envelope,
                                    write_figures)
from forcer.organizer.metrics import describe, flatten
from forcer.organizer.registry import DEFAULT_REGISTRY, Registry, run_heading, run_words
from forcer.organizer.report import anchor, write_report
from forcer.organizer.results import ResultsError, contact_surface, impedance_rows, load_run
from forcer.organizer.runner import build, execute, run
from forcer.organizer.scenario import load_run_config

STOP_OVERRIDES = ["duration_s=0.6", "controller.K_N_per_m=3000",
                  "trajectory.target_xz_m=[0.45212, -0.95]"]


@pytest.fixture(autouse=True)
def close_figures():
    """The figures a test draws and inspects, closed after it (pyplot keeps them otherwise)."""
    yield
    import matplotlib.pyplot as plt

    plt.close("all")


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
    make("circle", "compliance-active", ["duration_s=0.5", "sequence=direct"])   # moving contact
    make("stationary", "stationary", ["duration_s=1"])       # calibrates and moves first

    request = StopRequest()                    # Ctrl-C 1 s into the run (its first progress)
    config = load_run_config("plate-press", ["duration_s=2.5"])
    folders["interrupted"] = root / "interrupted"
    built = build(config, folders["interrupted"], request,
                  progress=lambda t: t >= 1.0 and request.request("test", 2))
    execute(config, built, folders["interrupted"])

    config = load_run_config("plate-press", ["duration_s=3"])      # killed: never closed
    folders["killed"] = root / "killed"
    built = build(config, folders["killed"])
    built.servo.run_impedance(built.interpolator, 2500)   # 2 s flushed
    built.servo.parallel.close()
    return folders


@pytest.fixture(scope="module")
def report(runs, tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    html_path, md_path = write_report(list(runs.values()), out)
    return out, html_path.read_text(encoding="utf-8"), md_path.read_text(encoding="utf-8")


class _Page(html.parser.HTMLParser):
    """Headings with the text under them, tables, <pre> texts, each figure's image and
    caption, the ids of the h2 headings, the links, the cells with a class, and the text
    outside <details> (what a reader sees before unfolding anything)."""

    def __init__(self):
        super().__init__()
        self.sections, self.pres, self.figures, self.tables = [], [], [], 0
        self.stops, self._tag, self._class = [], None, None
        self.ids, self.links, self.classed_cells, self.shown = [], [], [], ""
        self._details, self._cell_class = 0, None

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "details":
            self._details += 1
        elif tag == "h2" and attrs.get("id"):
            self.ids.append(attrs["id"])
        elif tag == "a":
            self.links.append(attrs.get("href", ""))
        elif tag == "td" and attrs.get("class"):
            self._cell_class = attrs["class"]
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
        if tag == "details":
            self._details -= 1

    def handle_data(self, data):
        if not self._details:
            self.shown += data + " "
        if self._cell_class:
            self.classed_cells.append((self._cell_class, data))
            self._cell_class = None
        if self._tag in ("h2", "h3"):
            self.sections[-1][1] += data
        elif self._tag == "pre":
            self.pres[-1] += data
        elif self._tag == "figcaption":
            self.figures[-1][1] = (self.figures[-1][1] or "") + data
        elif self._tag == "p" and self._class == "stop":
            self.stops.append(data)
        if self.sections and self._tag != "h2" and self._tag != "h3" and not self._details:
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


def test_runs_of_one_experiment_share_a_section_named_in_words(report, runs):
    _, text, _ = report
    page = _page(text)
    h2 = [head for tag, head, _ in page.sections if tag == "h2"]
    assert h2.count("plate-press") == 1 and h2.count("linear") == 1
    hogan, thesis = load_run(runs["hogan"]), load_run(runs["thesis"])
    # the demo's title for the thesis's force term, and the other overrides in words
    assert run_heading(thesis) == "plate-press: the thesis's printed force term, duration_s = 0.8"
    assert run_heading(hogan) == "plate-press: duration_s = 0.8"
    start = [i for i, (tag, head, _) in enumerate(page.sections) if head == "plate-press"][0]
    inside = [head for tag, head, _ in page.sections[start + 1:] if tag == "h3"]
    assert run_heading(hogan) in inside[:5] and run_heading(thesis) in inside[:5]
    comparison = page.sections[start][2]
    assert "the runs side by side" in comparison
    assert describe("contact.predicted_normal_force_N").label in comparison
    for r in (hogan, thesis):
        assert f"{r.summary['contact']['predicted_normal_force_N']:.4g}" in comparison
        assert run_words(r) in comparison
    for r in map(load_run, runs.values()):          # no raw override string anywhere shown
        assert all(o not in page.shown for o in r.overrides), r.overrides
        assert r.label not in page.shown or not r.overrides


def test_the_demo_runs_are_named_by_their_titles_not_their_overrides(tmp_path):
    from forcer.organizer.results import LoadedRun

    def named(experiment, overrides):
        record = {"overrides": list(overrides)}
        return run_heading(LoadedRun(tmp_path, experiment, "scenario", record, {}, None))

    for experiment in DEFAULT_REGISTRY:
        for demo_run in experiment.demo:
            heading = named(experiment.name, demo_run.overrides)
            assert "=" not in heading, heading
            assert heading == (f"{experiment.name}: {demo_run.title}" if demo_run.title
                               else experiment.name)
    assert named("six-dof-wall-press", (*DEFAULT_REGISTRY.get("six-dof-wall-press").demo[1]
                                        .overrides, "duration_s=1.0")) == (
        "six-dof-wall-press: wall facing -y, duration_s = 1.0")         # the quick demo's


def test_the_headline_table_comes_first_with_a_row_per_experiment_and_its_verdict(report, runs):
    _, text, md = report
    page = _page(text)
    first = text.index("<table")
    assert text.index('class="headline"') == first + len("<table ")
    assert first < text.index("<nav") < text.index("<h2")       # then the contents
    headline = text[first:text.index("</table>", first)]
    for name in ("plate-press", "linear", "compliance-active", "stationary"):
        experiment = DEFAULT_REGISTRY.get(name)
        assert f'href="#{anchor(name)}">{experiment.what}</a>' in headline
        assert experiment.thesis_figure.replace("'", "&#x27;") in headline
    assert headline.count("<tr>") == 1 + 4                      # the head, four experiments
    linear = load_run(runs["linear"])
    assert f"{100 * linear.summary['tracking_z_max_m']:.1f} cm (Z)" in headline
    statuses = {"reproduced", "partly-reproduced", "not-reproduced", "interrupted",
                "no-thesis-figure"}
    verdicts = [(css, data) for css, data in page.classed_cells if css in statuses]
    assert len(verdicts) >= 4 and all(css == data.replace(" ", "-") for css, data in verdicts)
    assert ".reproduced{background:" in text and ".not-reproduced{background:" in text
    # the contents: a link to every section, and every section has its anchor
    assert page.ids == [anchor(h) for tag, h, _ in page.sections if tag == "h2"]
    assert all(f"#{i}" in page.links for i in page.ids)
    assert "**Contents**" in md
    assert f"- [{DEFAULT_REGISTRY.get('plate-press').what} (plate-press)](#plate-press)" in md
    assert f"[{DEFAULT_REGISTRY.get('linear').what}](#linear)" in md


def test_metric_tables_name_every_number_and_fold_the_whole_summary(report, runs):
    _, text, md = report
    page = _page(text)
    loaded = list(map(load_run, runs.values()))
    # the runs' own overrides are shown as "key = value": the user's words
    own = {o.split("=", 1)[0] for r in loaded for o in r.overrides}
    for r in loaded:
        keys = [k for k in flatten(r.summary or {}) if ("_" in k or "." in k) and k not in own]
        bare = [k for k in keys if re.search(rf"(?<![\w.]){re.escape(k)}(?![\w.])", page.shown)]
        assert bare == [], f"{r.folder.name}: summary keys shown bare: {bare}"
    heading = run_heading(load_run(runs["linear"]))
    metrics = re.search(rf"<caption>{re.escape(heading)}: metrics</caption>.*?</table>",
                        text).group(0)
    assert "tracking error in Z, RMS (mm)" in metrics and "interface moment Mz" not in metrics
    linear = load_run(runs["linear"]).summary
    assert f"<td>{1000 * linear['tracking_z_rms_m']:.4g}</td>" in metrics
    # the whole summary, folded: every key beside its name
    assert text.count("<details>") == len(runs)
    assert "<td>F_int_Mz_mean_Nm</td><td>interface moment Mz, mean (N m)</td>" in text
    assert md.count("<details>") == len(runs)


def test_comparisons_are_shown_only_where_they_apply(report, runs):
    from forcer.organizer.results import comparison_applies

    circle, hogan = load_run(runs["circle"]), load_run(runs["hogan"])
    assert circle.summary["contact"]["predicted_normal_force_N"] is not None    # computed ...
    assert not comparison_applies("steady press", circle.config())              # ... not shown
    assert comparison_applies("steady press", hogan.config())
    page = _page(report[1])
    label = describe("contact.predicted_normal_force_N").label
    assert label not in _run_section(page, run_heading(circle))
    assert "interface force Fz, mean while in contact (N)" in _run_section(page,
                                                                          run_heading(circle))
    assert label in _run_section(page, run_heading(hogan))
    flat = {"six-dof-rotational-press": True, "misalignment": True,
            "six-dof-wall-press": False, "six-dof-press": False, "plate-press": False}
    for scenario, held_flat in flat.items():
        config = load_run_config(scenario)
        assert comparison_applies("steady press", config), scenario
        assert comparison_applies("flat moment", config) == held_flat, scenario
    with pytest.raises(ResultsError, match="comparisons: steady press, flat moment, step response"):
        comparison_applies("moment", hogan.config())


def test_the_time_axis_starts_with_the_test_and_says_where_that_was(runs):
    stationary = load_run(runs["stationary"])
    start = stationary.history.array("t")[impedance_rows(stationary.history).start]
    assert start > 5.0                                  # after the calibration and the move
    figures = draw_figures(stationary)
    for name in ("xz_time.png", "force_time.png"):
        ax = figures[name].axes[-1]
        assert ax.get_xlabel() == (f"time in impedance control (s), from t = {start:.2f} s "
                                   "of the run")
        assert ax.lines[0].get_xdata()[0] == pytest.approx(0.0)
    linear = draw_figures(load_run(runs["linear"]))["xz_time.png"].axes[-1]
    assert linear.get_xlabel() == "time in impedance control (s)"      # the run's start


def test_histograms_count_whole_trials(tmp_path):
    from forcer.organizer.plots import draw_histogram

    ax = draw_histogram([1.0, 1.2, 1.21, 2.0], "x (N)", "x over 4 trials").axes[0]
    ticks = [t for t in ax.get_yticks() if ax.get_ylim()[0] <= t <= ax.get_ylim()[1]]
    assert len(ticks) >= 2 and all(float(t).is_integer() for t in ticks), ticks


def test_speed_ups_below_one_are_written_as_slower():
    from forcer.experiments.timing import speed_up_text

    assert [speed_up_text(v) for v in (0.79, 1.0, 2.54, 103.2, None)] == [
        "0.79x (slower)", "1.0x", "2.5x", "103x", "n/a"]


def test_every_figure_is_embedded_with_a_caption_naming_its_run(report, runs):
    _, text, md = report
    labels = [run_heading(load_run(f)) for f in runs.values()]
    page = _page(text)
    assert len(page.figures) == 3 * len(runs) + 1               # three per run + the group
    group = [run_words(load_run(runs[role])) for role in ("hogan", "thesis", "stop")]
    for src, caption in page.figures:
        assert src.startswith("data:image/png;base64,")
        assert caption and (any(label in caption for label in labels) or (
            caption.startswith("plate-press, all runs") and all(w in caption for w in group))), \
            caption
    out = report[0]
    links = re.findall(r"!\[.*?\]\((.+?\.png)\)", md)
    assert len(links) == len(page.figures)
    assert all(not Path(link).is_absolute() and (out / link).exists() for link in links)
    assert any(link.startswith("figures/") for link in links)


def test_a_run_that_ended_on_a_safety_stop_is_not_reproduced_and_shows_why(report, runs):
    stopped = load_run(runs["stop"])
    assert stopped.stop["kind"] == "safety" and "MAXFOR" in stopped.stop["reason"]
    page = _page(report[1])
    body = _run_section(page, run_heading(stopped))
    assert "Forcer: reproduced" not in body and "Forcer: not reproduced" in body
    assert any(stopped.stop["reason"] in s for s in page.stops)
    # its fault report: the last cycles before the stop, from fault_report.json
    cycles = stopped.fault_report["cycles"]
    assert "Fault report: the last 8 servo cycles before the stop (impedance)" in body
    assert f"{cycles['t'][-1]:.3f}" in body and "no injected fault" in body


def test_interrupted_and_killed_runs_are_reported_as_such(report, runs):
    interrupted, killed = load_run(runs["interrupted"]), load_run(runs["killed"])
    assert interrupted.stop["kind"] == "interrupted" and not interrupted.truncated
    assert 1.0 <= interrupted.summary["simulated_s"] < 1.5
    assert killed.stop["kind"] == "killed" and killed.truncated and killed.history.rows == 2000
    page = _page(report[1])
    body = _run_section(page, run_heading(interrupted))
    assert "Forcer: interrupted" in body and "interrupted by test" in body
    body = _run_section(page, run_heading(killed))
    assert "Forcer: interrupted" in body and "history truncated: 2000 rows" in body
    assert "metrics (computed from the truncated history)" in body
    titles = {r.label: draw_figures(r)["xz_path.png"].axes[0].get_title().replace("\n", " ")
              for r in (interrupted, killed)}
    assert titles[interrupted.label] == f"{run_heading(interrupted)}: XZ path (interrupted)"
    assert titles[killed.label].endswith("(history truncated)")


def test_the_xz_figure_of_a_contact_run_draws_the_surface_across_the_path(runs):
    loaded = load_run(runs["hogan"])
    normal, height = contact_surface(loaded.config())
    figures = draw_figures(loaded)
    ax = figures["xz_path.png"].axes[0]
    assert run_heading(loaded) in ax.get_title().replace("\n", " ")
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
    assert [l.get_label().split(";")[0] for l in solid] == [
        "duration_s = 0.8", "the thesis's printed force term, duration_s = 0.8"]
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
    assert f"| {describe('contact.normal_force_mean_N').label} |" in md
    assert "Forcer: reproduced" not in md
    assert "What Forcer reproduces" not in md                  # no headline row without one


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
