"""The report pages in a real browser: Debian's chromium, headless, driven by
Playwright (no browser download: executable_path=/usr/bin/chromium).

For the demo's ``slapsig validate`` page and ``slapsig analyse``'s page:
every figure decodes, the console shows no error or warning and no script
fails, nothing but the page itself is requested (no network), and the page
is not wider than a 1280 px window (no element sticks out, no table needs
its own scroll bar).  A screenshot of each is kept beside the page.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from slapsig.cli import main

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
WIDTH, HEIGHT = 1280, 900

pytestmark = pytest.mark.slow

_CHECK = """() => {
  const w = window.innerWidth;
  const out = {innerWidth: w, scrollWidth: document.documentElement.scrollWidth,
               bodyScrollWidth: document.body.scrollWidth, wide: [], overflowing: [], images: []};
  for (const el of document.querySelectorAll("body *")) {
    const r = el.getBoundingClientRect();
    if (r.width > 0 && r.right > w + 0.5) out.wide.push(el.tagName + " " + Math.round(r.right));
  }
  for (const el of document.querySelectorAll(".table-wrap")) {
    if (el.scrollWidth > el.clientWidth + 1) out.overflowing.push(el.scrollWidth + " > " + el.clientWidth);
  }
  for (const img of document.images) {
    out.images.push({file: img.getAttribute("data-file"), complete: img.complete, width: img.naturalWidth,
                     height: img.naturalHeight, shown: img.getBoundingClientRect().width});
  }
  return out;
}"""


def _browser():
    if CHROMIUM is None:
        pytest.skip("chromium not installed (apt-get install -y chromium; .ci/run installs it)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("playwright not installed (pip install 'slapsig[test]')")
    return sync_playwright, CHROMIUM


def _render(page_path: Path, shot: Path) -> tuple[dict, list[str], list[str]]:
    """Open ``page_path`` in headless chromium at 1280 x 900; returns the layout check, the console
    messages and script errors, and every request made; writes a full-page screenshot to ``shot``."""
    sync_playwright, exe = _browser()
    messages: list[str] = []
    requests: list[str] = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=exe, args=["--no-sandbox"])
        try:
            page = browser.new_page(viewport={"width": WIDTH, "height": HEIGHT})
            page.on("console", lambda m: messages.append(f"{m.type}: {m.text}"))
            page.on("pageerror", lambda e: messages.append(f"pageerror: {e}"))
            page.on("request", lambda r: requests.append(r.url))
            page.goto(page_path.resolve().as_uri(), wait_until="load")
            check = page.evaluate(_CHECK)
            page.screenshot(path=str(shot), full_page=True)
        finally:
            browser.close()
    return check, messages, requests


def _assert_page(page_path: Path, figures: list[str]) -> dict:
    shot = page_path.with_name(page_path.stem + "-screenshot.png")
    check, messages, requests = _render(page_path, shot)
    assert not [m for m in messages if m.split(":")[0] in ("error", "warning", "pageerror")], messages
    assert requests == [page_path.resolve().as_uri()], "the page fetched more than itself"
    assert check["innerWidth"] == WIDTH
    assert check["scrollWidth"] <= WIDTH and check["bodyScrollWidth"] <= WIDTH, check
    assert not check["wide"], f"elements wider than the window: {check['wide'][:5]}"
    assert not check["overflowing"], f"tables wider than their box: {check['overflowing'][:5]}"
    imgs = check["images"]
    assert [i["file"] for i in imgs] == figures
    for i in imgs:
        assert i["complete"] and i["width"] > 500 and i["height"] > 200, i
        assert 0 < i["shown"] <= WIDTH
    import matplotlib.image as mpimg

    img = mpimg.imread(shot)
    assert img.shape[1] == WIDTH and img.shape[0] > HEIGHT and img.std() > 0.05  # the whole page, not blank
    return check


def test_validate_demo_page_in_chromium(tmp_path):
    _browser()
    out = tmp_path / "reports" / "demo"
    assert main(["validate", "--out", str(out), "--no-progress", "-q"]) == 0
    s = json.loads((out / "summary.json").read_text())
    _assert_page(out / "index.html", s["figures"])


def test_analyse_page_in_chromium(tmp_path):
    _browser()
    out = tmp_path / "analysis"
    assert main(["analyse", "--out", str(out), "--no-progress", "-q"]) == 0
    s = json.loads((out / "summary.json").read_text())
    _assert_page(out / "report.html", s["figures"])
