"""The report as a reader sees it: opened in headless Chromium, every figure loads, the
headline table fills the first screen, a table of contents links to every section, nothing is
wider than the page, and the text a reader sees names runs and numbers in words; read as
HTML, its tables are tables (not Markdown shown in <pre>).

CI installs Chromium with scripts/install-browser; without it these tests fail (not skip).
"""

import base64
import html.parser
import json
import re
import shutil
import subprocess

import pytest

BROWSERS = ("chromium", "chromium-browser")
RESULT_ID = "forcer-image-check"

# Appended to a copy of the page: once the page has loaded, wait for the images still loading
# (lazy ones are made eager) and write the verdict into the DOM for --dump-dom.
CHECK_SCRIPT = """<script>
window.addEventListener("load", function () {
  var images = Array.prototype.slice.call(document.images);
  var pending = images.filter(function (img) { return !img.complete; });
  function report() {
    var broken = images.filter(function (img) {
      return !(img.complete && img.naturalWidth > 0);
    });
    var out = document.createElement("div");
    out.id = "%s";
    out.setAttribute("data-images", String(images.length));
    out.setAttribute("data-broken", JSON.stringify(broken.map(function (img) {
      return img.alt || (img.getAttribute("src") || "").slice(0, 60) || "(no src)";
    })));
    document.body.appendChild(out);
  }
  var left = pending.length;
  if (!left) { report(); return; }
  pending.forEach(function (img) {
    function settled() { if (--left === 0) { report(); } }
    img.addEventListener("load", settled, {once: true});
    img.addEventListener("error", settled, {once: true});
    img.loading = "eager";
  });
});
</script>""" % RESULT_ID

# A 1x1 PNG.
PIXEL = base64.b64encode(bytes.fromhex(
    "89504e470d0a1a0a0000000d4948445200000001000000010806000000"
    "1f15c4890000000d49444154789c6360f8cf00000301010018dd8db000"
    "00000049454e44ae426082")).decode()


def browser() -> str:
    """The Chromium executable; fails the test when there is none."""
    for name in BROWSERS:
        path = shutil.which(name)
        if path:
            return path
    pytest.fail("no Chromium (looked for chromium, chromium-browser): run "
                "`bash scripts/install-browser` (CI does)", pytrace=False)


class _Elements(html.parser.HTMLParser):
    """Collects the attributes of the check's result <div> (id ``result_id``), the text of
    every <pre> and the number of <table> elements."""

    def __init__(self, result_id: str = RESULT_ID):
        super().__init__()
        self.result, self.pres, self.tables, self._in_pre = None, [], 0, 0
        self.result_id = result_id

    def handle_starttag(self, tag, attrs):
        if tag == "div" and dict(attrs).get("id") == self.result_id:
            self.result = dict(attrs)
        elif tag == "table":
            self.tables += 1
        elif tag == "pre":
            self._in_pre += 1
            self.pres.append("")

    def handle_endtag(self, tag):
        if tag == "pre" and self._in_pre:
            self._in_pre -= 1

    def handle_data(self, data):
        if self._in_pre:
            self.pres[-1] += data


def _parse(text: str) -> _Elements:
    parser = _Elements()
    parser.feed(text)
    parser.close()
    return parser


def _checked_in_chromium(page, tmp_path, script: str, result_id: str, width: int = 800,
                         height: int = 600) -> dict:
    """Opens a copy of ``page`` with ``script`` appended in headless Chromium, in a window of
    ``width`` x ``height`` pixels, and returns the attributes of the <div id=result_id> the
    script wrote."""
    chromium = browser()
    text = page.read_text(encoding="utf-8")
    copy = page.with_name(".browser-check-" + page.name)   # beside it: relative links still work
    at = text.lower().rfind("</body>")
    copy.write_text(text[:at] + script + text[at:] if at >= 0 else text + script,
                    encoding="utf-8")
    try:
        done = subprocess.run(
            [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
             f"--user-data-dir={tmp_path / 'chromium-profile'}", "--virtual-time-budget=10000",
             "--hide-scrollbars", f"--window-size={width},{height}", "--dump-dom",
             copy.resolve().as_uri()],
            capture_output=True, text=True, timeout=180)
    finally:
        copy.unlink()
    parser = _Elements(result_id)
    parser.feed(done.stdout)
    parser.close()
    assert parser.result is not None, (f"the check did not run in Chromium (exit "
                                       f"{done.returncode}); stderr: {done.stderr[-2000:]}")
    return parser.result


def image_check(page, tmp_path):
    """Opens ``page`` in headless Chromium.

    Returns:
        (number of <img>, list of those that did not load, by alt text or source).
    """
    result = _checked_in_chromium(page, tmp_path, CHECK_SCRIPT, RESULT_ID)
    return int(result["data-images"]), json.loads(result["data-broken"])


# Appended to a copy of the page: once it has loaded, measure the headline table, the contents,
# the page's width against the window's and the elements wider than the window, and take the
# text a reader sees (innerText: the folded <details> left out), into the DOM for --dump-dom.
LAYOUT_ID = "forcer-layout-check"
LAYOUT_SCRIPT = """<script>
window.addEventListener("load", function () {
  var out = document.createElement("div");
  var headline = document.querySelector("table.headline");
  var box = headline ? headline.getBoundingClientRect() : null;
  var wide = Array.prototype.filter.call(document.body.querySelectorAll("*"), function (e) {
    return e.getBoundingClientRect().right > window.innerWidth + 0.5
        && !e.closest(".table-wrap");
  }).map(function (e) { return e.tagName + "." + e.className; });
  var unwrapped = Array.prototype.filter.call(document.querySelectorAll("table"), function (t) {
    return !t.parentElement.classList.contains("table-wrap");
  }).length;
  out.setAttribute("data-headline", JSON.stringify(box && [box.left, box.top, box.right,
                                                           box.bottom]));
  out.setAttribute("data-contents", JSON.stringify(Array.prototype.map.call(
      document.querySelectorAll("nav.toc a"), function (a) { return a.getAttribute("href"); })));
  out.setAttribute("data-sections", JSON.stringify(Array.prototype.map.call(
      document.querySelectorAll("h2[id]"), function (h) { return "#" + h.id; })));
  out.setAttribute("data-width", JSON.stringify([document.documentElement.scrollWidth,
                                                 window.innerWidth]));
  out.setAttribute("data-wide", JSON.stringify(wide.slice(0, 10)));
  out.setAttribute("data-unwrapped", String(unwrapped));
  out.setAttribute("data-text", document.body.innerText);
  out.id = "%s";
  document.body.appendChild(out);
});
</script>""" % LAYOUT_ID


# A Markdown table row "| a | b |", or a separator row "|---|", "--|:--" (only |, :, - and blanks).
MARKDOWN_TABLE = re.compile(r"^[ \t]*\|.*\|[ \t]*$|^[ \t:|-]*\|[ \t:|-]*-[ \t:|-]*$",
                            re.MULTILINE)


def markdown_in_pre(text: str) -> list[str]:
    """The first line of every <pre> that holds a Markdown table or a ``` fence."""
    return [pre.strip().splitlines()[0] for pre in _parse(text).pres
            if MARKDOWN_TABLE.search(pre) or "```" in pre]


def test_the_image_check_tells_loaded_from_broken_images(tmp_path):
    (tmp_path / "pixel.png").write_bytes(base64.b64decode(PIXEL))
    (tmp_path / "garbage.png").write_bytes(b"not a png")
    page = tmp_path / "page.html"
    page.write_text(f"""<!doctype html><html><body><h1>figures</h1>
<img alt="embedded" src="data:image/png;base64,{PIXEL}">
<img alt="relative" src="pixel.png">
<img alt="lazy" loading="lazy" style="margin-top:5000px" src="pixel.png">
<img alt="lazy-missing" loading="lazy" style="margin-top:5000px" src="gone.png">
<img alt="missing" src="no-such.png">
<img alt="garbage" src="garbage.png">
<img alt="bad-data" src="data:image/png;base64,AAAA">
<img src="">
</body></html>""")
    assert image_check(page, tmp_path) == (8, ["lazy-missing", "missing", "garbage", "bad-data",
                                               "(no src)"])
    assert not (tmp_path / ".browser-check-page.html").exists()


def test_without_chromium_the_tests_fail_and_say_how_to_install_it(monkeypatch):
    monkeypatch.setattr(shutil, "which", lambda name: None)
    with pytest.raises(pytest.fail.Exception, match="run `bash scripts/install-browser`"):
        browser()


def test_markdown_in_pre_is_found_and_plain_pre_is_not():
    page = """<pre>| a | b |
| 1 | 2 |</pre><pre>```
code
```</pre><pre>case  pose (deg)  run
1     (0, -90)    1
noise: Fx 0.064 | Fy 0.064 - both in N</pre><pre>title
|---|</pre><pre>a  | b
--:|:--</pre><table><tr><td>x</td></tr></table>"""
    assert markdown_in_pre(page) == ["| a | b |", "```", "title", "a  | b"]
    assert _parse(page).tables == 1


@pytest.mark.slow
def test_the_demo_report_shows_every_figure_and_real_tables(tmp_path):
    """`forcer demo --quick`'s report.html opened in Chromium: every image loads, the tables
    are real tables, no Markdown is left in <pre>."""
    import subprocess
    import sys

    browser()                                       # fail early, before the demo
    out = tmp_path / "demo"
    done = subprocess.run([sys.executable, "-m", "forcer", "demo", "--quick", "--out", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    page = out / "report.html"
    images, broken = image_check(page, tmp_path)
    assert images >= 19 and broken == [], f"{len(broken)} of {images} images did not load: {broken}"
    text = page.read_text(encoding="utf-8")
    assert _parse(text).tables >= 10, "the report has too few <table>s"
    found = markdown_in_pre(text)
    assert found == [], f"Markdown shown as text in <pre> instead of rendered: {found}"


@pytest.fixture(scope="module")
def small_report(tmp_path_factory):
    """A report of three short runs (two of one experiment, one named by a demo title) and a
    two-trial sweep, and the loaded runs and trials."""
    from forcer.organizer.report import write_report
    from forcer.organizer.results import load_run
    from forcer.organizer.runner import run
    from forcer.organizer.scenario import load_run_config
    from forcer.organizer.sweep import plan_trials, run_sweep

    browser()                                       # fail early, before the runs
    root = tmp_path_factory.mktemp("small-report")
    folders = []
    for name, scenario, overrides in (
            ("hogan", "plate-press", ["duration_s=0.6"]),
            ("thesis", "plate-press", ["duration_s=0.6", "controller.force_term=thesis"]),
            ("linear", "linear", ["duration_s=0.5", "sequence=direct"])):
        run(load_run_config(scenario, overrides), root / name)
        folders.append(root / name)
    planned = plan_trials({"controller.K_N_per_m": ["200", "400"]},
                          {"plant.scene.friction": (0.0, 0.3)}, 1, seed=3,
                          base_overrides=("duration_s=0.3",))
    run_sweep("plate-press", root / "sweep", planned, "serial")
    folders.append(root / "sweep")
    page, _ = write_report(folders, root / "report")
    loaded = [load_run(f) for f in folders]
    trials = [load_run(root / "sweep" / t.folder) for t in planned]
    return page, loaded, trials


@pytest.mark.parametrize("width", [1280, 700])
def test_the_report_reads_on_one_screen_and_fits_the_window(small_report, tmp_path, width):
    """In a 1280 x 900 window the headline table lies within the first screen; at 1280 and at
    700 pixels nothing but a table's own scrolling wrapper is wider than the window."""
    page, runs, trials = small_report
    result = _checked_in_chromium(page, tmp_path, LAYOUT_SCRIPT, LAYOUT_ID, width, 900)
    left, top, right, bottom = json.loads(result["data-headline"])
    if width == 1280:
        assert 0 <= left and 0 <= top and right <= 1280 and bottom <= 900, (left, top, right,
                                                                           bottom)
    sections = json.loads(result["data-sections"])
    assert len(sections) == 3 and json.loads(result["data-contents"]) == sections
    scroll, window = json.loads(result["data-width"])
    assert scroll <= window, f"the page is {scroll} px wide in a {window} px window"
    assert json.loads(result["data-wide"]) == [] and result["data-unwrapped"] == "0"


def test_the_text_a_reader_sees_names_runs_and_numbers_in_words(small_report, tmp_path):
    """No run is shown by its raw overrides, and no summary key is shown without its name
    (the keys appear only in the folded whole summary, each beside its name)."""
    from forcer.organizer.metrics import flatten

    page, runs, trials = small_report
    result = _checked_in_chromium(page, tmp_path, LAYOUT_SCRIPT, LAYOUT_ID, 1280, 900)
    shown = result["data-text"]
    assert "plate-press: the thesis's printed force term, duration_s = 0.6" in shown
    for r in runs + trials:
        for override in r.overrides:
            assert override not in shown, f"a raw override shown: {override}"
        assert not r.overrides or r.label not in shown, f"a raw label shown: {r.label}"
    own = {o.split("=", 1)[0] for r in runs for o in r.overrides}    # shown as the user's
    keys = {k for r in runs + trials for k in flatten(r.summary)
            if ("_" in k or "." in k) and k not in own}
    bare = sorted(k for k in keys if re.search(rf"(?<![\w.]){re.escape(k)}(?![\w.])", shown))
    assert bare == [], f"summary keys shown without their names: {bare}"
    text = page.read_text(encoding="utf-8")
    assert "<td>F_int_Mz_mean_Nm</td><td>interface moment Mz, mean (N m)</td>" in text  # folded
    assert "interface moment Mz, mean (N m)" not in shown
