"""The demo-sized report in a real browser: Debian's headless Chromium, driven by Playwright.

Checks what a reader would meet: no console error, every figure loaded and shown at its
own width (Fig. 5.2's trees two by two), each a link to its PNG in ``figures/`` (Chapter
5's too), no empty table, no snake_case header, nothing fetched from outside, no sideways
scrolling on a 420 px phone, the demo-size warning visible; at 1280 and at 420 px every
verdict in sight (the claims become stacked cards on a phone), the navigation one row,
and each section's heading below it after an anchor jump; the verdict cards and the
title count both chapters. Saves screenshots that must not be blank.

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
# fig8_2a, fig8_2b, fig8_3, fig8_4, fig8_5, strategies; Chapter 5: four trees, 5.3, 5.4, 5.5
FIGURES = 13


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


VERDICTS = """() => {
  const w = document.documentElement.clientWidth;
  return [...document.querySelectorAll('td .badge')].map(b => {
    const r = b.getBoundingClientRect();
    return {text: b.textContent, left: r.left, right: r.right, width: r.width, w: w};
  });
}"""

# Where each section's heading lands after a jump to its anchor, below the sticky nav.
JUMPS = """async () => {
  const out = [];
  for (const a of document.querySelectorAll('nav a')) {
    const id = a.getAttribute('href').slice(1);
    a.click();
    await new Promise(r => setTimeout(r, 60));
    const nav = document.querySelector('nav').getBoundingClientRect();
    const h = document.getElementById(id).querySelector('h2').getBoundingClientRect();
    out.push({id, navBottom: nav.bottom, top: h.top, bottom: h.bottom, h: window.innerHeight});
  }
  window.scrollTo(0, 0);
  return out;
}"""

CARDS = """() => Object.fromEntries([...document.querySelectorAll('.cards .card')].map(c =>
  [c.className.replace('card', '').trim() || 'untestable',
   {n: +c.querySelector('b').textContent, text: c.textContent}]))"""

BADGES = """() => {
  const count = {};
  for (const b of document.querySelectorAll('td.verdict .badge')) {
    count[b.textContent] = (count[b.textContent] || 0) + 1;
  }
  return count;
}"""


def _check_layout(page, width: int) -> list[str]:
    """What the checks at one viewport width find wrong (empty: all good)."""
    problems = []
    verdicts = page.evaluate(VERDICTS)
    if not verdicts:
        problems.append(f"{width}px: no verdict on the page")
    hidden = [v for v in verdicts if v["width"] <= 0 or v["left"] < 0 or v["right"] > v["w"] + 1]
    if hidden:
        problems.append(f"{width}px: {len(hidden)} verdicts off-screen, e.g. {hidden[0]}")
    nav_height = page.evaluate("document.querySelector('nav').getBoundingClientRect().height")
    if nav_height > 60:
        problems.append(f"{width}px: the navigation wraps ({nav_height:.0f} px high)")
    for jump in page.evaluate(JUMPS):
        below_nav = jump["top"] >= jump["navBottom"] - 1
        in_sight = jump["bottom"] <= jump["h"]
        if not (below_nav and in_sight):
            problems.append(f"{width}px: after #{jump['id']} its heading is hidden: {jump}")
    return problems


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
    }  # and report_phone_420.png: the top of the page on a phone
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
            figure_links = page.evaluate(
                "[...document.images].map(i => { const a = i.closest('a.full');"
                " return a ? a.getAttribute('href') : null; })"
            )
            headers = page.evaluate("[...document.querySelectorAll('th')].map(t => t.textContent)")
            cards = page.evaluate(CARDS)
            badges = page.evaluate(BADGES)
            trees = page.evaluate(
                "[...document.querySelectorAll('.fig-grid img')].map(i => {"
                " const r = i.getBoundingClientRect();"
                " return {top: Math.round(r.top), left: r.left, shown: i.clientWidth,"
                " natural: i.naturalWidth}; })"
            )
            problems = _check_layout(page, 1280)
            page.screenshot(path=str(shots["desktop"]))

            page.set_viewport_size({"width": 420, "height": 900})
            page.wait_for_timeout(100)
            problems += _check_layout(page, 420)
            page.screenshot(path=str(shot_dir / "report_phone_420.png"))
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
    assert all(u.startswith(("data:", "#", "figures/")) for u in links), [u[:60] for u in links]
    assert problems == [], problems

    assert len(images) == FIGURES, images
    not_loaded = [i for i in images if not i["complete"] or i["natural"] <= 0]
    assert not_loaded == [], not_loaded
    # the figures are drawn at most as wide as the page shows them: legends stay readable;
    # Fig. 5.2's trees two by two, at least 80 % of their size (their text: 13 px at 100 %)
    grid_widths = {t["natural"] for t in trees}
    shrunk = [i for i in images if i["shown"] < 0.97 * i["natural"]]
    assert [i for i in shrunk if i["natural"] not in grid_widths] == [], shrunk
    assert len(trees) == 4 and all(t["shown"] >= 0.8 * t["natural"] for t in trees), trees
    assert (
        trees[0]["top"] == trees[1]["top"] and trees[2]["top"] == trees[3]["top"] > trees[0]["top"]
    )
    # each figure opens at full size: a link to its PNG, which is in figures/ (Chapter 5's too)
    on_disk = {f"figures/{p.name}" for p in (demo_report.parent / "figures").glob("*.png")}
    assert None not in figure_links and set(figure_links) <= on_disk, figure_links
    assert {"figures/fig5_2_tree_pe_seed0.png", "figures/fig5_4_region_errors.png"} <= on_disk

    assert [h for h in headers if "_" in h] == [], headers  # headers for people
    # the verdict cards count every claim of both chapters, each chapter's share below
    for kind, verdict in (("ok", "reproduced"), ("bad", "differs"), ("ind", "indicative")):
        assert cards.get(kind, {"n": 0})["n"] == badges.get(verdict, 0), (kind, cards, badges)
    assert "Ch. 5:" in cards["ok"]["text"] and "Ch. 8:" in cards["ok"]["text"]
    assert "miss" not in cards  # the demo-sized folders hold every grid

    assert len(tables) >= 10, tables
    empty = [t for t in tables if t["head"] == 0 or t["rows"] == 0 or t["text"] == 0]
    assert empty == [], empty

    assert title == "LatentIM — Chapters 5 and 8, rerun"
    assert warning_visible and "N = 3 per method: not thesis scale" in warning_text

    assert widths["scroll"] <= widths["client"], (widths, overflowing)
    assert overflowing == [], overflowing

    for name, path in shots.items():
        variance, colours = _not_blank(path)
        assert variance > 100 and colours > 50, f"{name} screenshot looks blank: {path}"
