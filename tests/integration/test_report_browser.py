"""The report as a reader sees it: opened in headless Chromium, every figure loads;
read as HTML, its tables are tables (not Markdown shown in <pre>).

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
    """Collects the attributes of the check's result <div>, the text of every <pre> and the
    number of <table> elements."""

    def __init__(self):
        super().__init__()
        self.result, self.pres, self.tables, self._in_pre = None, [], 0, 0

    def handle_starttag(self, tag, attrs):
        if tag == "div" and dict(attrs).get("id") == RESULT_ID:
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


def image_check(page, tmp_path):
    """Opens ``page`` in headless Chromium.

    Returns:
        (number of <img>, list of those that did not load, by alt text or source).
    """
    chromium = browser()
    text = page.read_text(encoding="utf-8")
    copy = page.with_name(".browser-check-" + page.name)   # beside it: relative links still work
    at = text.lower().rfind("</body>")
    copy.write_text(text[:at] + CHECK_SCRIPT + text[at:] if at >= 0 else text + CHECK_SCRIPT,
                    encoding="utf-8")
    try:
        done = subprocess.run(
            [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
             f"--user-data-dir={tmp_path / 'chromium-profile'}", "--virtual-time-budget=10000",
             "--dump-dom", copy.resolve().as_uri()],
            capture_output=True, text=True, timeout=180)
    finally:
        copy.unlink()
    result = _parse(done.stdout).result
    assert result is not None, (f"the image check did not run in Chromium (exit "
                                f"{done.returncode}); stderr: {done.stderr[-2000:]}")
    return int(result["data-images"]), json.loads(result["data-broken"])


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
