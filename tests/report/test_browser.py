"""The default report (the two shipped hood cases) in real headless Chromium: no console
errors, every plot loaded, and a screenshot that is not a blank page."""

from __future__ import annotations

import os
import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from click.testing import CliRunner

from chutecli.cli.main import cli
from tests.conftest import CASES, HOOD_5TPH

CHROMIUM = Path("/usr/bin/chromium")
pytestmark = pytest.mark.skipif(not CHROMIUM.exists(), reason="/usr/bin/chromium is not installed")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def chromium(tmp_path: Path, url: str, *extra: str) -> subprocess.CompletedProcess:
    profile = tmp_path / f"profile{len(list(tmp_path.glob('profile*')))}"
    argv = [str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync",
            f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0", "--virtual-time-budget=5000",
            *extra, url]
    return subprocess.run(argv, capture_output=True, text=True, timeout=120, check=False)


#: make demo's DEM run of the 5 t/h case (its tables and one steady frame).
DEMO_DEM = CASES / "dem" / "results" / "uow_hood_table3_test2"


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> Path:
    """make demo's report, with its 3-D views: the only renders of the session (three)."""
    out = tmp_path_factory.mktemp("browser") / "report"
    res = CliRunner().invoke(cli, ["compare", str(HOOD_5TPH), str(CASES / "uow_hood_2mps_28tph.yaml"), "--out", str(out),
                                   "--mu-e", "0.303", "--mu-e", "0.551", "--dem", str(DEMO_DEM), "--dem", "NONE",
                                   "--views"], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    return out


def test_dom_has_every_plot_loaded_and_no_console_errors(report, tmp_path):
    res = chromium(tmp_path, (report / "report.html").as_uri(), "--dump-dom")
    assert res.returncode == 0, res.stderr[-2000:]
    console = [line for line in res.stderr.splitlines() if "CONSOLE" in line]
    assert console == []
    body = re.search(r"<body[^>]*>", res.stdout)
    assert body and 'data-plots="ok"' in body.group(0)
    # per case the 3-D transfer, the geometry and the velocity plot; the DEM frame of the 5 t/h case
    assert res.stdout.count("<img ") == len(list(report.glob("*.png"))) == 7


# Written into a copy of the report: once the page has loaded, each 3-D view drawn onto a
# canvas by the browser and the standard deviation of its pixels' grey level measured there.
PIXELS = """<script>
window.addEventListener("load", function () {
  var out = [];
  document.querySelectorAll("#geometry figure.view-3d img").forEach(function (img) {
    var c = document.createElement("canvas");
    c.width = img.naturalWidth; c.height = img.naturalHeight;
    var ctx = c.getContext("2d");
    ctx.drawImage(img, 0, 0);
    var d = ctx.getImageData(0, 0, c.width, c.height).data, n = 0, s = 0, s2 = 0;
    for (var i = 0; i < d.length; i += 4 * 7) {
      var g = (d[i] + d[i + 1] + d[i + 2]) / 3; n++; s += g; s2 += g * g;
    }
    var mean = s / n;
    out.push({alt: img.alt, width: img.naturalWidth, height: img.naturalHeight, std: Math.sqrt(s2 / n - mean * mean)});
  });
  document.body.setAttribute("data-views", JSON.stringify(out));
});
</script>"""


def test_the_3d_views_lead_the_geometry_section_and_are_not_blank(report, tmp_path):
    """The geometry section opens with the 3-D views (the transfer of each case, then the DEM
    frame); each is present, loaded and not blank in Chromium: the grey level of its pixels
    varies (std above 5 of 255: a blank picture is 0, these are 20-50)."""
    import html as html_lib
    import json

    page = (report / "report.html").read_text()
    geometry = page[page.index('<section id="geometry">'):]
    assert geometry.index('class="view-3d"') < geometry.index("_geometry.png")  # shown first
    probe = report / "pixel_probe.html"
    probe.write_text(page.replace("</body>", PIXELS + "</body>"))
    try:
        res = chromium(tmp_path, probe.as_uri(), "--dump-dom")
    finally:
        probe.unlink()
    assert res.returncode == 0, res.stderr[-2000:]
    found = re.search(r'data-views="([^"]*)"', res.stdout)
    assert found, "the pixel probe did not run"
    views = json.loads(html_lib.unescape(found.group(1)))
    alts = [v["alt"] for v in views]
    assert len(views) == 3 and sum(a.startswith("3-D view of the transfer") for a in alts) == 2, alts
    assert any(a.startswith(f"DEM ({DEMO_DEM.name})") for a in alts), alts
    for v in views:
        assert (v["width"], v["height"]) == (1400, 900), v
        assert v["std"] > 5, v


def test_screenshot_of_the_default_report_is_not_blank(report, tmp_path):
    shot, blank = tmp_path / "report.png", tmp_path / "blank.png"
    (tmp_path / "blank.html").write_text("<!DOCTYPE html><html><body></body></html>")
    for url, png in (((report / "report.html").as_uri(), shot), ((tmp_path / "blank.html").as_uri(), blank)):
        res = chromium(tmp_path, url, f"--screenshot={png}", "--window-size=1280,2000")
        assert res.returncode == 0 and png.is_file(), res.stderr[-2000:]
        assert png.read_bytes()[:8] == PNG_MAGIC
    # a page of tables and plots compresses far worse than a white page
    assert shot.stat().st_size > 10 * blank.stat().st_size


def test_diagnosis_report_shows_its_section_and_every_plot(tmp_path):
    # chute diagnose's report is the comparison report plus the diagnosis section
    out = tmp_path / "diag"
    res = CliRunner().invoke(cli, ["diagnose", str(HOOD_5TPH), "--out", str(out), "--effect", "air_drag",
                                   "--effect", "wall_friction"], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    page = chromium(tmp_path, (out / "report.html").as_uri(), "--dump-dom")
    assert page.returncode == 0, page.stderr[-2000:]
    assert [line for line in page.stderr.splitlines() if "CONSOLE" in line] == []
    body = re.search(r"<body[^>]*>", page.stdout)
    assert body and 'data-plots="ok"' in body.group(0)
    # the section shows the verdict diagnosis.json holds, whichever it is: this test is about the
    # page, the verdict on Table 2 is tested in tests/analysis
    verdict = json.loads((out / "diagnosis.json").read_text())["verdict"]
    assert 'id="diagnosis"' in page.stdout and f"Diagnosis: verdict {verdict}" in page.stdout
    assert page.stdout.count("<img ") == len(list(out.glob("*.png")))


# Written into a copy of the report: after the page has loaded, the positions of the elements
# the first screen must show, in CSS pixels of the 1280 x 800 window.
MEASURE = """<script>
window.addEventListener("load", function () {
  var out = {};
  ["verdict", "exit-table", "lead-plot", "diagnosis-verdict"].forEach(function (id) {
    var el = document.getElementById(id);
    if (el) { var r = el.getBoundingClientRect(); out[id] = [r.left, r.top, r.right, r.bottom]; }
  });
  var img = document.querySelector("#lead-plot img");
  if (img) { out.lead_image = [img.naturalWidth, img.getBoundingClientRect().width]; }
  out.viewport = [window.innerWidth, window.innerHeight];
  document.body.setAttribute("data-layout", JSON.stringify(out));
});
</script>"""
FIRST_SCREEN = (1280, 800)


def first_screen_layout(tmp_path: Path, report_html: Path) -> dict:
    import html as html_lib
    import json

    probe = report_html.parent / "layout_probe.html"  # beside the report: same relative context
    probe.write_text(report_html.read_text().replace("</body>", MEASURE + "</body>"))
    try:
        res = chromium(tmp_path, probe.as_uri(), "--dump-dom", f"--window-size={FIRST_SCREEN[0]},{FIRST_SCREEN[1]}")
    finally:
        probe.unlink()
    assert res.returncode == 0, res.stderr[-2000:]
    found = re.search(r'data-layout="([^"]*)"', res.stdout)
    assert found, "the layout probe did not run"
    return json.loads(html_lib.unescape(found.group(1)))


def inside_first_screen(box, layout) -> bool:
    """Wholly inside the window's viewport (headless Chromium's is the window less its frame:
    657 px high for an 800 px window, stricter than the screen it stands for)."""
    left, top, right, bottom = box
    width, height = layout["viewport"]
    return left >= 0 and top >= 0 and right <= width and bottom <= height


def test_first_screen_shows_the_answer_and_a_plot(report, tmp_path):
    """At 1280 x 800 the exit-velocity answer and the first velocity plot are both wholly in view,
    the plot side by side with the answer and drawn at a readable size (at least 500 px wide);
    and a screenshot of that screen is written (looked at by hand when the layout changes)."""
    layout = first_screen_layout(tmp_path, report / "report.html")
    assert layout["viewport"][0] == FIRST_SCREEN[0] and 600 <= layout["viewport"][1] <= FIRST_SCREEN[1]
    assert inside_first_screen(layout["exit-table"], layout), layout
    assert inside_first_screen(layout["lead-plot"], layout), layout
    assert layout["verdict"][1] < FIRST_SCREEN[1] / 4  # the answer starts near the top
    assert layout["lead_image"][1] >= 500
    assert layout["lead-plot"][0] >= layout["exit-table"][2]  # beside the table, not under it
    shot = tmp_path / "first_screen.png"
    res = chromium(tmp_path, (report / "report.html").as_uri(), f"--screenshot={shot}",
                   f"--window-size={FIRST_SCREEN[0]},{FIRST_SCREEN[1]}")
    assert res.returncode == 0 and shot.read_bytes()[:8] == PNG_MAGIC
    if os.environ.get("CHUTE_KEEP_SCREENSHOT"):
        shutil.copy(shot, os.environ["CHUTE_KEEP_SCREENSHOT"])


def test_diagnosis_verdict_is_on_the_first_screen(tmp_path):
    out = tmp_path / "diag"
    res = CliRunner().invoke(cli, ["diagnose", str(HOOD_5TPH), "--out", str(out), "--effect", "air_drag"],
                             catch_exceptions=False)
    assert res.exit_code == 0, res.output
    layout = first_screen_layout(tmp_path, out / "report.html")
    assert inside_first_screen(layout["diagnosis-verdict"], layout), layout
    assert inside_first_screen(layout["lead-plot"], layout), layout
