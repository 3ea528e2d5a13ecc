"""The demo-sized report in a real browser: Debian's headless Chromium, driven by Playwright.

Checks what a reader would meet: no console error, every figure loaded and shown at its
own width, no empty table, nothing fetched from outside, no sideways scrolling on a
420 px phone, the demo-size warning visible; and saves screenshots that must not be blank.

Skipped only when no Chromium is installed (``.ci/run`` installs it with apt-get), and
then loudly, in the skip reason and in a banner on the terminal. Playwright is a dev
dependency: without it the test fails rather than skips.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

BROWSERS = ("chromium-headless-shell", "chromium", "chromium-browser")
# Offline, no first-run work, no sandbox (CI runs as root in a container).
BROWSER_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
NO_BROWSER = (
    "NO BROWSER: none of {names} is installed, so the report was NOT checked in a browser. "
    "Install Debian's headless Chromium (`apt-get install -y chromium-headless-shell`, as "
    ".ci/run does) or set LATENTIM_CHROMIUM to a Chromium binary."
)
FIGURES = 6  # fig8_2a, fig8_2b, fig8_3, fig8_4, fig8_5, strategies


def find_browser() -> str | None:
    """A Chromium binary: $LATENTIM_CHROMIUM, else the first of :data:`BROWSERS` on PATH."""
    given = os.environ.get("LATENTIM_CHROMIUM")
    if given:
        return given
    return next((p for p in map(shutil.which, BROWSERS) if p), None)


def _not_blank(path: Path) -> tuple[float, int]:
    """Grey-level variance and number of distinct colours of a screenshot."""
    img = Image.open(path).convert("RGB")
    grey = np.asarray(img.convert("L"), dtype=float)
    colours = len(img.getcolors(maxcolors=1 << 24) or [])
    return float(grey.var()), colours


OVERFLOWING = """() => {
  const w = document.documentElement.clientWidth;
  const out = [];
  for (const el of document.querySelectorAll('body *')) {
    if (el.closest('.scroll')) continue;  // tables scroll inside their own box
    const r = el.getBoundingClientRect();
    if (r.width > 0 && r.right > w + 1) out.push(el.tagName + '.' + el.className + ' ' + r.right);
  }
  return out.slice(0, 10);
}"""


def _shot_dir(request: pytest.FixtureRequest, tmp_path: Path) -> Path:
    """Where the screenshots stay after the run: pytest's cache folder (``.pytest_cache/d/``),
    which outlives the temporary folders that pytest prunes; else ``tmp_path``."""
    cache = getattr(request.config, "cache", None)
    return Path(cache.mkdir("latentim-browser")) if cache is not None else tmp_path


@pytest.fixture(scope="session")
def chromium(pytestconfig: pytest.Config) -> str:
    """The browser, looked up before the report is built (a skip then costs nothing)."""
    exe = find_browser()
    if exe is None:
        reason = NO_BROWSER.format(names=", ".join(BROWSERS))
        capture = pytestconfig.pluginmanager.get_plugin("capturemanager")
        banner = f"\n{'!' * 78}\n{reason}\n{'!' * 78}"
        if capture is not None:  # past the output capture, as capsys.disabled() does
            with capture.global_and_fixture_disabled():
                print(banner, flush=True)
        pytest.skip(reason)
    return exe


def test_demo_report_in_a_real_browser(
    chromium: str, demo_report: Path, tmp_path: Path, capsys, request: pytest.FixtureRequest
) -> None:
    exe = chromium
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.fail("playwright is not installed: `pip install -e .[dev]` (it is a dev dependency)")

    console_errors: list[str] = []
    outside: list[str] = []
    shot_dir = _shot_dir(request, tmp_path)
    shots = {
        "desktop": shot_dir / "report_desktop_1280.png",
        "phone": shot_dir / "report_phone_420_full.png",
    }
    with sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            str(tmp_path / "chromium-profile"),  # a fresh profile for every run
            executable_path=exe,
            headless=True,
            args=BROWSER_ARGS,
            viewport={"width": 1280, "height": 900},
        )
        try:

            def guard(route):  # a self-contained page fetches nothing from outside
                url = route.request.url
                if url.startswith(("file://", "data:")):
                    route.continue_()
                else:
                    outside.append(url)
                    route.abort()

            context.route("**/*", guard)
            page = context.new_page()
            page.on(
                "console", lambda m: console_errors.append(m.text) if m.type == "error" else None
            )
            page.on("pageerror", lambda e: console_errors.append(f"page error: {e}"))
            page.goto(demo_report.as_uri(), wait_until="load")
            page.evaluate("Promise.all([...document.images].map(i => i.decode()))")

            images = page.evaluate(
                "[...document.images].map(i => ({alt: i.alt.slice(0, 40), complete: i.complete,"
                " natural: i.naturalWidth, shown: i.clientWidth}))"
            )
            tables = page.evaluate(
                "[...document.querySelectorAll('table')].map(t => ({"
                " head: t.querySelectorAll('thead th').length,"
                " rows: t.querySelectorAll('tbody tr').length,"
                " text: t.tBodies[0] ? t.tBodies[0].textContent.trim().length : 0}))"
            )
            links = page.evaluate(
                "[...document.querySelectorAll('[src],[href]')]"
                ".map(e => e.getAttribute('src') || e.getAttribute('href'))"
            )
            warning = page.locator("header .warn")
            warning_visible = warning.is_visible()
            warning_text = warning.inner_text() if warning_visible else ""
            title = page.title()
            page.screenshot(path=str(shots["desktop"]))

            page.set_viewport_size({"width": 420, "height": 900})
            page.wait_for_timeout(100)
            widths = page.evaluate(
                "({scroll: document.documentElement.scrollWidth,"
                " client: document.documentElement.clientWidth})"
            )
            overflowing = page.evaluate(OVERFLOWING)
            page.screenshot(path=str(shots["phone"]), full_page=True)
        finally:
            context.close()

    with capsys.disabled():
        for name, path in shots.items():
            print(f"\nbrowser test screenshot ({name}): {path}")

    assert console_errors == [], console_errors
    assert outside == [], f"the page fetched from outside: {outside}"
    assert all(u.startswith(("data:", "#")) for u in links), [u[:60] for u in links]

    assert len(images) == FIGURES, images
    not_loaded = [i for i in images if not i["complete"] or i["natural"] <= 0]
    assert not_loaded == [], not_loaded
    # the figures are drawn at most as wide as the page shows them: legends stay readable
    shrunk = [i for i in images if i["shown"] < 0.97 * i["natural"]]
    assert shrunk == [], shrunk

    assert len(tables) >= 10, tables
    empty = [t for t in tables if t["head"] == 0 or t["rows"] == 0 or t["text"] == 0]
    assert empty == [], empty

    assert title == "LatentIM — Chapter 8, rerun"
    assert warning_visible and "N = 3 per method: not thesis scale" in warning_text

    assert widths["scroll"] <= widths["client"], (widths, overflowing)
    assert overflowing == [], overflowing

    for name, path in shots.items():
        variance, colours = _not_blank(path)
        assert variance > 100 and colours > 50, f"{name} screenshot looks blank: {path}"
