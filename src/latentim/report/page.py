"""The report page: the summary (verdict cards, claims, what was run), then every section,
each drawn by its own ``render``."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from datetime import UTC, datetime

from latentim.report.chapter5 import ANCHOR as CH5
from latentim.report.claims import (
    DIFFERS,
    INDICATIVE,
    MISSING,
    REPRODUCED,
    UNTESTABLE,
    Claim,
    count_verdicts,
)
from latentim.report.compute import GRID_CONTENT, Chapter8Report
from latentim.report.content import ComputedSection
from latentim.report.header import provenance_html
from latentim.report.html import claims_table, esc, page, section, table_html


def section_body(part: ComputedSection, png: Mapping[str, bytes]) -> str:
    """The inner HTML of one computed section, drawn by its own section."""
    return part.section.render(part.content, png)


CARDS = (  # verdict, card class, text; a card with nothing to count is left out
    (REPRODUCED, "ok", "claims reproduced"),
    (DIFFERS, "bad", "claims differ"),
    (INDICATIVE, "ind", "claims indicative (too few runs to reach its p)"),
    (UNTESTABLE, "", "claims untestable"),
    (MISSING, "miss", "grids missing"),
)


def chapter_claims(report: Chapter8Report) -> dict[str, list[Claim]]:
    """The claims the verdict cards count, per chapter: Chapter 5's (judged in its own
    section) and Chapter 8's (the summary's claims, the missing grids among them)."""
    ch5 = [
        c for part in report.sections if part.anchor == CH5 for c in part.content.counted_claims()
    ]
    return {"Chapter 5": ch5, "Chapter 8": report.claims} if ch5 else {"Chapter 8": report.claims}


def verdict_cards(report: Chapter8Report) -> str:
    """One card per verdict, counting the claims of both chapters (each chapter's share
    below the number when the page has both)."""
    per_chapter = {ch: count_verdicts(claims) for ch, claims in chapter_claims(report).items()}
    cards = []
    for verdict, kind, text in CARDS:
        total = sum(counts[verdict] for counts in per_chapter.values())
        if not total and verdict not in (REPRODUCED, DIFFERS):
            continue
        split = ""
        if len(per_chapter) > 1:
            split = (
                "<small>"
                + " · ".join(
                    f"{esc(ch.replace('Chapter ', 'Ch. '))}: {counts[verdict]}"
                    for ch, counts in per_chapter.items()
                )
                + "</small>"
            )
        cards.append(f"<div class='card {kind}'><b>{total}</b>{esc(text)}{split}</div>")
    return "<div class='cards'>" + "".join(cards) + "</div>"


def summary_html(report: Chapter8Report) -> str:
    """Verdict cards, the claims table, the missing grids and what was run."""
    cards = verdict_cards(report)
    missing = ""
    if report.missing:
        items = "".join(
            f"<li><code>{esc(g)}</code>: {esc(GRID_CONTENT[g])}</li>" for g in report.missing
        )
        missing = (
            "<p><b>Not in these experiment folders</b> (run the grid with <code>latentim "
            "explore --inputs MODELS --grid GRID --out EXP/GRID</code> and pass its folder "
            f"to the report too):</p><ul>{items}</ul>"
        )
    return (
        cards
        + "<h3>Thesis claims beside ours</h3>"
        + (claims_table(report.claims) if report.claims else "<p>No claim could be checked.</p>")
        + missing
        + "<h3>What was run</h3>"
        + table_html(report.overview, left=["grid", "content", "folders"])
        + "<p class='note'>Absolute MSE values depend on the simulator, data and scaling, so the "
        "verdicts judge the thesis's claims (orderings, significance); its numbers stand beside "
        "ours for comparison. With fewer runs than the thesis, p-values are larger: a claim "
        "is <b>indicative</b>, not counted as differing, when its test at our number of runs "
        "cannot reach the thesis's p whatever the data (the smallest p it can give, that of "
        "complete separation, is not below it). Every ± sd, std and sd in the report, "
        "Chapter 5's and Chapter 8's, is the sample standard deviation over runs or seeds "
        "(ddof = 1).</p>"
    )


def render_html(report: Chapter8Report, png: Mapping[str, bytes], sources: Sequence[str]) -> str:
    """The report page from computed results and rendered figures (``png``: name -> PNG)."""
    body = [section("summary", "Summary", summary_html(report))]
    nav = [("summary", "Summary")]
    for part in report.sections:
        body.append(section(part.anchor, part.title, section_body(part, png)))
        nav.append((part.anchor, _nav_label(part)))
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    prov = report.provenance
    made_by = "<code>latentim report</code>"
    if prov is not None:
        commit = f", commit <code>{esc(prov.git_commit)}</code>" if prov.git_commit else ""
        made_by = f"<code>latentim report</code> {esc(prov.package_version)}{commit}"
    footer = (
        f"Generated by {made_by} on {stamp} from "
        + ", ".join(f"<code>{esc(source)}</code>" for source in sources)
        + ". Tables as CSV in <code>tables/</code>, figures as PNG in <code>figures/</code>, "
        "provenance in <code>provenance.json</code>."
    )
    # The title says what the page is; whether the claims hold is the verdict cards' to say.
    chapters = " and ".join(ch.removeprefix("Chapter ") for ch in chapter_claims(report))
    which = f"Chapter{'s' if ' and ' in chapters else ''} {chapters}"
    return page(
        f"LatentIM — {which}, rerun",
        f"Sener's thesis, {which}: its figures, tables and statistical tests recomputed from "
        "our runs, each claim set beside our measurement",
        nav,
        "".join(body),
        footer,
        provenance_html(prov) if prov is not None else "",
    )


def _nav_label(part: ComputedSection) -> str:
    return part.title.split(" — ")[0]
