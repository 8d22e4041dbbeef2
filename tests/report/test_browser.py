"""The report rendered by headless Chromium: every image loads, no console error, and a
screenshot of the page (saved beside the report) has the window's size and is not blank.

Marked ``browser`` and skipped when ``/usr/bin/chromium`` is missing (CI does not install it;
``make report-check`` does). The page itself has no script: the test renders a copy with a small
probe injected at the top of ``<head>`` that records resource errors (capture phase), uncaught
errors and ``console.error`` calls, and on ``load`` writes them and the broken images into
attributes of ``<body>``, read back from ``--dump-dom``.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

from .conftest import CHROMIUM

pytest.importorskip("matplotlib", reason="reports need matplotlib (extra 'report')")

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="needs /usr/bin/chromium (run `make report-check`)"),
]

PROBE = """<script>
window.__errs = [];
window.addEventListener('error', function (e) {
  var t = e.target;
  if (t && t !== window && t.getAttribute) { window.__errs.push('resource ' + (t.getAttribute('src') || t.getAttribute('href'))); }
  else { window.__errs.push('error ' + e.message); }
}, true);
(function () { var ce = console.error; console.error = function () {
  window.__errs.push('console.error ' + Array.prototype.join.call(arguments, ' ')); ce.apply(console, arguments); }; })();
window.addEventListener('load', function () {
  var bad = [];
  for (var i = 0; i < document.images.length; i++) {
    var im = document.images[i];
    if (!im.complete || im.naturalWidth === 0) { bad.push(im.getAttribute('src')); }
  }
  document.body.setAttribute('data-images', String(document.images.length));
  document.body.setAttribute('data-broken', bad.join(' '));
  document.body.setAttribute('data-errors', window.__errs.join(' | '));
  document.body.setAttribute('data-probe', 'done');
});
</script>"""

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
         "--disable-sync", "--no-first-run", "--hide-scrollbars", "--enable-logging=stderr", "--v=0"]


def chromium(*args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    with tempfile.TemporaryDirectory() as profile:
        return subprocess.run([str(CHROMIUM), *FLAGS, f"--user-data-dir={profile}", *args],
                              capture_output=True, text=True, timeout=timeout, check=False)


def probe(index: Path) -> tuple[dict[str, str], str]:
    """Render a probed copy of ``index`` (beside it, so relative images resolve)."""
    copy = index.with_name("_probe.html")
    copy.write_text(index.read_text(encoding="utf-8").replace("<head>", "<head>\n" + PROBE, 1), encoding="utf-8")
    try:
        res = chromium("--virtual-time-budget=10000", "--dump-dom", copy.as_uri())
    finally:
        copy.unlink()
    m = re.search(r"<body([^>]*)>", res.stdout)
    assert m, f"no DOM dumped (rc {res.returncode}): {res.stderr[-2000:]}"
    attrs = dict(re.findall(r'(data-[a-z]+)="([^"]*)"', m.group(1)))
    console = "\n".join(line for line in res.stderr.splitlines() if "CONSOLE" in line)
    return attrs, console


def test_report_renders_with_every_image(paper_report) -> None:  # type: ignore[no-untyped-def]
    res, _ = paper_report
    attrs, console = probe(res.index)
    assert attrs.get("data-probe") == "done", attrs
    assert attrs["data-images"] == str(len(res.figures))
    assert attrs["data-broken"] == "", f"images that did not load: {attrs['data-broken']}"
    assert attrs["data-errors"] == "", f"errors while loading: {attrs['data-errors']}"
    assert console == "", f"console output: {console}"


#: The browser window of the screenshot (width, height in CSS pixels; device scale factor 1).
WINDOW = (1280, 2400)
#: A screenshot is "not blank" when the standard deviation of its grey levels (0-255) exceeds this
#: and more than :data:`MIN_INK` of its pixels differ from the most common (background) value.
MIN_STD = 8.0
MIN_INK = 0.02


def screenshot(url: str, shot: Path, window: tuple[int, int] = WINDOW) -> np.ndarray:
    """Screenshot of ``url`` in headless Chromium at ``window``, written to ``shot``; its pixels
    (height x width x channels, uint8)."""
    from PIL import Image

    r = chromium(f"--window-size={window[0]},{window[1]}", "--virtual-time-budget=10000",
                 f"--screenshot={shot}", url)
    assert r.returncode == 0 and shot.is_file(), f"no screenshot (rc {r.returncode}): {r.stderr[-2000:]}"
    with Image.open(shot) as im:
        assert im.format == "PNG"
        return np.asarray(im.convert("RGB"))


def blankness(pixels: np.ndarray) -> tuple[float, float]:
    """(standard deviation of the grey levels, fraction of pixels off the background grey level)."""
    grey = pixels.astype(float) @ np.array([0.299, 0.587, 0.114])
    values, counts = np.unique(np.round(grey).astype(int), return_counts=True)
    background = values[np.argmax(counts)]
    return float(grey.std()), float(np.mean(np.abs(grey - background) > 8))


def test_screenshot_of_the_report(paper_report) -> None:  # type: ignore[no-untyped-def]
    """The page as a reader sees it: a PNG of the window's size beside the report, not blank."""
    res, out = paper_report
    shot = out.parent / "report-screenshot.png"  # beside the report folder (its content stays the report's)
    pixels = screenshot(res.index.as_uri(), shot)
    assert pixels.shape[:2] == (WINDOW[1], WINDOW[0])
    std, ink = blankness(pixels)
    assert std > MIN_STD and ink > MIN_INK, f"the screenshot looks blank (std {std:.2f}, ink {ink:.4f})"
    keep = Path(tempfile.gettempdir()) / "verify-report-screenshot.png"
    shutil.copy(shot, keep)  # for a human look; not part of the verdict


def test_a_blank_page_is_detected(tmp_path: Path) -> None:
    """Negative control: a page with nothing on it fails the blankness check."""
    page = tmp_path / "blank.html"
    page.write_text("<!doctype html><html><head><meta charset='utf-8'></head><body></body></html>", encoding="utf-8")
    pixels = screenshot(page.as_uri(), tmp_path / "blank.png", (640, 480))
    assert pixels.shape[:2] == (480, 640)
    std, ink = blankness(pixels)
    assert std <= MIN_STD and ink <= MIN_INK, (std, ink)


def test_probe_detects_a_missing_image(paper_report, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """Negative control: the same page with one image removed must fail the check."""
    res, out = paper_report
    broken = tmp_path / "broken"
    shutil.copytree(out, broken)
    victim = res.figures[0]
    (broken / victim).unlink()
    attrs, _ = probe(broken / "index.html")
    assert victim in attrs["data-broken"].split()
    assert f"resource {victim}" in attrs["data-errors"]
