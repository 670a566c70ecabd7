"""The HTML report in a real headless browser (Chromium): the page loads, every image decodes, nothing scrolls
sideways in a 1,400 px wide window (scenario folded or open), the figures show at their intended size (so their
fonts read at 100 % zoom), and a screenshot is taken.

Skipped, with the reason printed, when no Chromium is found (Debian: ``apt-get install -y chromium``;
``TRACDEM_CHROMIUM`` names another binary). Set ``TRACDEM_REPORT_SCREENSHOTS`` to a folder to keep the
screenshots (full pages) for a look.
"""

from __future__ import annotations

import html
import json
import os
import re
import shutil
import signal
import subprocess
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import pytest  # noqa: E402

import report_runs  # noqa: E402
from tracdem.plot.report import write_report  # noqa: E402

WIDTH, HEIGHT = 1400, 1000
TIMEOUT_S = 120
BINARIES = ("chromium", "chromium-browser", "chromium-headless-shell", "headless_shell", "google-chrome",
            "google-chrome-stable")

# appended to a copy of the report (the report itself has no script): after the load event it writes what it
# measured into <pre id="tracdem-probe"> for --dump-dom
PROBE = """<script>
window.addEventListener('load', function () {
  var root = document.documentElement, imgs = Array.prototype.slice.call(document.images);
  var r = {loaded_event: true, images: imgs.length, innerWidth: window.innerWidth,
           complete: imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length,
           shown: imgs.map(function (i) { return {alt: i.alt, width: i.getBoundingClientRect().width,
                                                   design: Number(i.getAttribute('width'))}; }),
           scrollWidth: root.scrollWidth, height: root.scrollHeight,
           details: document.querySelectorAll('details').length,
           details_open: document.querySelectorAll('details[open]').length};
  document.querySelectorAll('details').forEach(function (d) { d.open = true; });
  r.scrollWidthOpen = root.scrollWidth;
  document.querySelectorAll('details').forEach(function (d) { d.open = false; });
  var wide = document.createElement('div'); wide.style.width = '3000px'; wide.style.height = '1px';
  document.body.appendChild(wide);
  r.scrollWidthControl = root.scrollWidth;  /* the measure sees an overflow when there is one */
  document.body.removeChild(wide);
  var out = document.createElement('pre'); out.id = 'tracdem-probe'; out.textContent = JSON.stringify(r);
  document.body.appendChild(out);
});
</script>"""


def chromium() -> str | None:
    env = os.environ.get("TRACDEM_CHROMIUM")
    if env:
        return env if shutil.which(env) else None
    for name in BINARIES:
        path = shutil.which(name)
        if path:
            return path
    return None


@pytest.fixture(scope="module")
def browser() -> str:
    path = chromium()
    if path is None:
        reason = (f"no Chromium binary found (looked for {', '.join(BINARIES)} on PATH, and TRACDEM_CHROMIUM); "
                  "install it with: apt-get install -y chromium")
        print(f"SKIPPED: {reason}")
        pytest.skip(reason)
    return path


def run_browser(binary: str, args: list[str], workdir: Path) -> tuple[int, str, str]:
    """Run headless Chromium with a fresh profile; kill its whole process group after ``TIMEOUT_S`` (and at the
    end, for helpers that outlive it). Returns (exit code, stdout, the tail of stderr)."""
    profile = Path(tempfile.mkdtemp(prefix="chromium-profile-", dir=workdir))
    cmd = [binary, "--headless", "--disable-gpu", "--no-sandbox", "--disable-dev-shm-usage", "--no-first-run",
           "--no-default-browser-check", "--disable-extensions", "--mute-audio", f"--user-data-dir={profile}",
           *args]
    out_path, err_path = workdir / "chromium.out", workdir / "chromium.err"
    with open(out_path, "wb") as out, open(err_path, "wb") as err:
        proc = subprocess.Popen(cmd, stdout=out, stderr=err, stdin=subprocess.DEVNULL, start_new_session=True)
        try:
            rc = proc.wait(timeout=TIMEOUT_S)
        except subprocess.TimeoutExpired:
            rc = None
        finally:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait()
    shutil.rmtree(profile, ignore_errors=True)
    stderr = err_path.read_text(errors="replace")[-3000:]
    if rc is None:
        pytest.fail(f"Chromium did not finish within {TIMEOUT_S} s: {' '.join(cmd)}\n{stderr}")
    return rc, out_path.read_text(errors="replace"), stderr


def probe(binary: str, page: Path, workdir: Path) -> dict:
    probed = page.with_name(page.stem + ".probe.html")
    probed.write_text(page.read_text(encoding="utf-8").replace("</body>", PROBE + "</body>"), encoding="utf-8")
    rc, dom, err = run_browser(binary, [f"--window-size={WIDTH},{HEIGHT}", "--virtual-time-budget=15000",
                                        "--dump-dom", probed.as_uri()], workdir)
    m = re.search(r'<pre id="tracdem-probe">(.*?)</pre>', dom, re.S)
    assert m, f"the page did not finish loading (exit {rc}); stderr:\n{err}"
    return json.loads(html.unescape(m.group(1)))


def screenshot(binary: str, page: Path, out: Path, workdir: Path, height: int = HEIGHT) -> Path:
    rc, _, err = run_browser(binary, [f"--window-size={WIDTH},{height}", "--hide-scrollbars",
                                      f"--screenshot={out}", page.as_uri()], workdir)
    assert out.exists() and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", f"no screenshot (exit {rc}):\n{err}"
    return out


@pytest.fixture(scope="module")
def reports(browser, tmp_path_factory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("report_browser")
    out = {}
    for name in ("spheres", "cubes"):
        run = report_runs.make_run(base / name, name)
        # the page's layout as users get it (100 CSS px per figure inch); PNGs at 1x to keep the test quick
        out[name] = write_report(run, base / f"{name}.html", pixel_ratio=1.0, sequence_frames=4,
                                 max_stats_frames=4)
    return out


@pytest.mark.parametrize("name", ["spheres", "cubes"])
def test_report_in_a_headless_browser(browser, reports, name, tmp_path):
    page = reports[name]
    r = probe(browser, page, tmp_path)
    assert r["loaded_event"]
    assert r["innerWidth"] == WIDTH
    # every image decodes: the network rows (speed + 3 + 2 strong), the sequence, distributions, chains, series
    assert r["images"] >= 10 and r["complete"] == r["images"], r
    # no horizontal scroll at 1,400 px, with the scenario and the tables folded or open
    assert r["scrollWidthControl"] > WIDTH, "the probe cannot see an overflow"
    assert r["scrollWidth"] <= WIDTH and r["scrollWidthOpen"] <= WIDTH, r
    # the scenario starts folded
    assert r["details"] >= 2 and r["details_open"] == 0
    # every figure shows at its design size (not shrunk), so its 11 pt fonts are about 15 px on the page
    for img in r["shown"]:
        assert img["design"] <= WIDTH - 60, img
        assert img["width"] >= 0.98 * img["design"], img
    shot = screenshot(browser, page, tmp_path / f"{name}.png", tmp_path)
    from PIL import Image

    with Image.open(shot) as im:
        assert im.size == (WIDTH, HEIGHT)
        colours = im.convert("RGB").getcolors(maxcolors=1 << 20)
        assert colours is not None and len(colours) > 50  # text and a figure, not a blank page
    keep = os.environ.get("TRACDEM_REPORT_SCREENSHOTS")
    if keep:
        Path(keep).mkdir(parents=True, exist_ok=True)
        full = screenshot(browser, page, Path(keep) / f"report-{name}.png", tmp_path,
                          height=min(20000, int(r["height"])))
        print(f"screenshot: {full}")
