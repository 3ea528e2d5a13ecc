"""Small helpers that build the self-contained HTML report (no template engine needed).

One escaping rule: every argument these helpers take is text, escaped with :func:`esc`,
except the ones named as HTML (``table_html``'s ``raw`` columns and ``formats``, a section's
``inner``, the page's ``body``, ``footer`` and ``header_extra``), which their builders
assemble from ``esc``-ed pieces.
"""

from __future__ import annotations

import base64
import html
import io
import math
import warnings
from collections.abc import Callable, Mapping, Sequence

import pandas as pd
from matplotlib.figure import Figure

from latentim.config.report import DEFAULT_DPI
from latentim.report.claims import Claim

CSS = """
:root { --ink:#1d2330; --muted:#5b6474; --line:#e3e7ee; --bg:#f6f7fa; --card:#fff;
        --ok:#1e8e4f; --ok-bg:#e4f5ea; --bad:#b3361f; --bad-bg:#fbe9e5;
        --miss:#7a6a12; --miss-bg:#fbf4d6; --accent:#1f5fbf; }
* { box-sizing: border-box; }
body { margin:0; background:var(--bg); color:var(--ink);
       font: 15px/1.55 -apple-system, "Segoe UI", Roboto, "Helvetica Neue", Arial, sans-serif; }
header { background:linear-gradient(120deg,#16325c,#1f5fbf); color:#fff; padding:28px 0 22px; }
header h1 { margin:0 0 4px; font-size:26px; font-weight:650; }
header p { margin:0; opacity:.85; }
.wrap { max-width:1120px; margin:0 auto; padding:0 24px; }
nav { position:sticky; top:0; z-index:5; background:#fff; border-bottom:1px solid var(--line); }
/* one row that scrolls sideways on a phone (the fade says there is more), never three */
nav .wrap { display:flex; overflow-x:auto; white-space:nowrap; scrollbar-width:thin;
            -webkit-mask-image:linear-gradient(90deg,#000 88%,transparent);
            mask-image:linear-gradient(90deg,#000 88%,transparent); }
nav a { flex:0 0 auto; display:inline-block; padding:10px 12px; color:var(--accent);
        text-decoration:none; font-size:14px; }
nav a:hover { background:var(--bg); }
/* an anchor jump lands below the sticky navigation, heading in sight */
html { scroll-padding-top:56px; }
section[id], h3[id] { scroll-margin-top:56px; }
section { background:var(--card); border:1px solid var(--line); border-radius:10px;
          margin:22px 0; padding:18px 24px 20px; }
h2 { margin:2px 0 10px; font-size:20px; }
h3 { margin:18px 0 8px; font-size:16px; color:#2b3445; }
p.note, .muted { color:var(--muted); font-size:13.5px; }
table { border-collapse:collapse; margin:8px 0 14px; font-size:13.5px; width:auto; }
th, td { padding:5px 10px; border-bottom:1px solid var(--line); text-align:right;
         vertical-align:top; }
th { background:#f0f3f8; font-weight:600; color:#2b3445; }
td.l, th.l { text-align:left; }
tbody tr:hover { background:#fafbfd; }
.scroll { overflow-x:auto; }
figure { margin:10px 0 16px; text-align:center; }
figure img { max-width:100%; border:1px solid var(--line); border-radius:6px; }
figure a.full { display:inline-block; cursor:zoom-in; }
.fig-grid { display:grid; grid-template-columns:repeat(2, minmax(0, 1fr)); gap:6px 14px;
            align-items:end; }
.fig-grid figure { margin:4px 0 8px; }
figcaption { color:var(--muted); font-size:13px; margin-top:4px; }
.badge { display:inline-block; padding:1px 9px; border-radius:10px; font-size:12.5px;
         font-weight:600; white-space:nowrap; }
.badge.reproduced { color:var(--ok); background:var(--ok-bg); }
.badge.differs { color:var(--bad); background:var(--bad-bg); }
.badge.missing { color:var(--miss); background:var(--miss-bg); }
.badge.untestable { color:#555; background:#eceef2; }
.badge.indicative { color:#2f4f8f; background:#e6edf9; }
.cards { display:flex; gap:14px; flex-wrap:wrap; margin:6px 0 4px; }
.card { flex:1 1 150px; border:1px solid var(--line); border-radius:8px; padding:10px 14px; }
.card b { display:block; font-size:24px; }
.card.ok b { color:var(--ok); } .card.bad b { color:var(--bad); }
.card.miss b { color:var(--miss); } .card.ind b { color:#2f4f8f; }
.card small { display:block; color:var(--muted); font-size:12px; }
details summary { cursor:pointer; color:var(--accent); margin:6px 0; }
span.th { color:#8a93a3; font-size:12px; }
code { background:#f0f3f8; padding:1px 5px; border-radius:4px; font-size:13px; }
footer { color:var(--muted); font-size:12.5px; padding:10px 0 40px; }
p, li, dd, figcaption, footer { overflow-wrap:anywhere; }
dl.prov { margin:14px 0 0; font-size:13px; }
dl.prov div { display:flex; gap:10px; padding:1px 0; }
dl.prov dt { flex:0 0 74px; opacity:.75; }
dl.prov dd { margin:0; min-width:0; }
dl.prov code { background:rgba(255,255,255,.16); color:#fff; }
.warn { margin:12px 0 0; padding:8px 14px; border-radius:8px; background:#fff4d6;
        color:#4d3b00; border-left:5px solid #e0a800; font-size:13.5px; }
.warn ul { margin:4px 0 0; padding-left:20px; }
.undef { color:#6b5a00; font-style:italic; white-space:nowrap; }
ol.undef-notes { color:var(--muted); font-size:12.5px; margin:0 0 12px; padding-left:22px; }
@media (max-width: 640px) {
  .wrap { padding:0 12px; }
  section { padding:12px 12px 14px; }
  header h1 { font-size:21px; }
  .fig-grid { grid-template-columns:1fr; }
  /* claims: one stacked card per claim, the verdict on top, each cell named */
  table.stack, table.stack tbody { display:block; }
  table.stack thead { display:none; }
  table.stack tr { display:flex; flex-direction:column; border:1px solid var(--line);
                   border-radius:8px; margin:0 0 10px; padding:6px 10px; }
  table.stack td { border:0; padding:2px 0; text-align:left; }
  table.stack td.verdict { order:-1; }
  table.stack td[data-label]:not(.verdict)::before { content:attr(data-label) ": ";
                   color:var(--muted); font-weight:600; }
  .stack-wrap { overflow-x:visible; }
}
"""


# Column headers for people, at the HTML layer only: the CSV files keep their names (their
# bytes are what scripts read, and the demo's fingerprint). A name not listed here reads as
# itself with its underscores as spaces (:func:`display_name`).
DISPLAY_NAMES = {
    "n": "N",
    "std": "sd",
    "F": "F",
    "U": "U",
    "H": "H",
    "df": "df",
    "p": "p",
    "p_anova": "p (ANOVA)",
    "levene_p": "p (Levene)",
    "p_less": "p (a < b)",
    "p_two_sided": "p (two-sided)",
    "min_p": "smallest p possible",
    "min_p_less": "smallest p possible (a < b)",
    "n_a": "N a",
    "n_b": "N b",
    "dy_cm": "Δy (cm)",
    "dphi_deg": "Δφz (°)",
    "dphi_std_deg": "Δφz spread (°)",
    "n_regions": "regions",
    "n_points": "interactions",
    "share_half_open": "half-open",
    "share_closed": "closed",
    "share_open": "open",
    "share_cup": "cup",
    "share_cylinder": "cylinder",
    "share_sphere": "sphere",
    "share_lifted": "lifted",
    "runs_per_condition": "runs per condition",
    "thesis_runs": "thesis runs",
    "median_lp": "median LP",
    "mean_lp": "mean LP",
    "std_lp": "sd of LP",
    "peak_step": "peak step",
    "run_id": "run",
    "lowest_significant": "lowest (significant)",
    "epsilon": "ε",
    "purity_aperture": "aperture purity",
    "purity_lift": "lift purity",
    "purity_kind_min": "kind purity (at least)",
    "objects_uniform": "objects uniform",
}
_PAIR_NAMES = {"L": "LatentIM", "E": "EffectIM", "R": "RandomIM"}
_METHOD_NAMES = {"latent": "LatentIM", "effect": "EffectIM", "random": "RandomIM"}


def display_name(column: str) -> str:
    """How a table's column is headed on the page (its CSV keeps ``column``).

    >>> display_name("share_half_open"), display_name("p_L_E"), display_name("mu_latent")
    ('half-open', 'p LatentIM–EffectIM', 'mean LatentIM')
    >>> display_name("dy_cm"), display_name("weighted MSE")
    ('Δy (cm)', 'weighted MSE')
    """
    if column in DISPLAY_NAMES:
        return DISPLAY_NAMES[column]
    head, _, rest = column.partition("_")
    pair = rest.split("_")
    if (
        head in ("p", "diff", "stars", "reason")
        and len(pair) == 2
        and set(pair) <= set(_PAIR_NAMES)
    ):
        return f"{head} {_PAIR_NAMES[pair[0]]}–{_PAIR_NAMES[pair[1]]}"
    if head in ("mu", "sd", "n") and rest in _METHOD_NAMES:
        return f"{ {'mu': 'mean', 'sd': 'sd', 'n': 'N'}[head] } {_METHOD_NAMES[rest]}"
    return column.replace("_", " ")


def esc(text: object) -> str:
    """HTML-escape anything printable."""
    return html.escape(str(text), quote=True)


def figure_png(fig: Figure, dpi: int = DEFAULT_DPI) -> bytes:
    """Render a matplotlib figure to PNG bytes."""
    buf = io.BytesIO()
    with warnings.catch_warnings():
        # a figure of a degenerate grid (one run, all p undefined) cannot lay out: still draw it
        warnings.filterwarnings("ignore", message="constrained_layout not applied")
        fig.savefig(buf, format="png", dpi=dpi, facecolor="white")
    return buf.getvalue()


class FigurePNG(bytes):
    """A rendered figure that knows its file: ``figures/NAME.png`` beside the page.

    The report's ``png`` mapping holds these (:func:`latentim.report.build.render_files`),
    so that every section's figure links to its file without saying so itself.
    """

    name: str

    def __new__(cls, data: bytes, name: str) -> FigurePNG:
        png = super().__new__(cls, data)
        png.name = name
        return png


def figure_html(png: bytes, caption: str = "", alt: str = "", name: str = "") -> str:
    """An ``<figure>`` with the PNG embedded as base64; ``caption`` is text (escaped here,
    like every string this module puts in a page: names in it come from files). ``name``
    (the figure's, ``figures/NAME.png`` beside the page; a :class:`FigurePNG` knows its
    own) makes the figure a link to that file: on a phone a figure is shrunk to the
    screen, and opens at full size."""
    name = name or getattr(png, "name", "")
    data = base64.b64encode(png).decode("ascii")
    cap = f"<figcaption>{esc(caption)}</figcaption>" if caption else ""
    img = f'<img alt="{esc(alt or caption)}" src="data:image/png;base64,{data}">'
    if name:
        title = "open the figure at full size"
        img = f'<a class="full" href="figures/{esc(name)}.png" title="{title}">{img}</a>'
    return f"<figure>{img}{cap}</figure>"


def figure_grid(figures: Sequence[str]) -> str:
    """Figures (``figure_html``'s) two by two, one column on a phone: Fig. 5.2's trees."""
    return f"<div class='fig-grid'>{''.join(figures)}</div>"


def fmt_number(value: object, digits: int = 4) -> str:
    """Compact number formatting for tables (NaN -> em dash)."""
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "—"
        if value == 0:
            return "0"
        if abs(value) >= 1e4 or abs(value) < 1e-3:
            return f"{value:.{digits - 1}e}"
        return f"{value:.{digits}g}" if abs(value) >= 1 else f"{value:.{digits}f}"
    return str(value)


def fmt_p(p: object) -> str:
    """p-values: ``<1e-16`` for those below double precision, else 2 significant digits."""
    if not isinstance(p, float | int) or math.isnan(float(p)):
        return "—"
    if p < 1e-16:
        return "<1e-16"  # plain text: every HTML writer escapes cells itself
    return f"{p:.2g}"


def table_html(
    df: pd.DataFrame,
    formats: Mapping[str, Callable[[object], str]] | None = None,
    left: Sequence[str] = (),
    raw: Sequence[str] = (),
    headers: Mapping[str, str] | None = None,
    stacked: bool = False,
) -> str:
    """A DataFrame as an HTML table; ``raw`` columns are inserted without escaping.

    Headers are ``headers[c]``, else :func:`display_name` (the CSV keeps the column's
    name). ``stacked``: on a phone each row becomes a card, a ``verdict`` column first.
    """
    formats = formats or {}
    headers = headers or {}
    cols = list(df.columns)
    names = {c: headers.get(c, display_name(str(c))) for c in cols}
    head = "".join(f'<th class="{"l" if c in left else ""}">{esc(names[c])}</th>' for c in cols)
    body = []
    for row in df.itertuples(index=False):
        cells = []
        for c, v in zip(cols, row, strict=True):
            if c in raw:
                text = str(v)
            elif c in formats:
                text = formats[c](v)
            else:
                py = v.item() if hasattr(v, "item") else v
                text = esc(fmt_number(py))
            kind = ("l " if c in left else "") + ("verdict" if stacked and c == "verdict" else "")
            label = f' data-label="{esc(names[c])}"' if stacked else ""
            cells.append(f'<td class="{kind.strip()}"{label}>{text}</td>')
        body.append("<tr>" + "".join(cells) + "</tr>")
    table = "<table class='stack'>" if stacked else "<table>"
    return (
        f'<div class="scroll{" stack-wrap" if stacked else ""}">{table}<thead><tr>{head}</tr>'
        f"</thead><tbody>{''.join(body)}</tbody></table></div>"
    )


class UndefinedNotes:
    """Numbered reasons for the undefined tests of one table, listed below it.

    >>> notes = UndefinedNotes()
    >>> notes.cell("0.03", ""), notes.cell("<1e-16", "2 values per group", "Levene")
    ('0.03', "<span class='undef'>undefined<sup>1</sup></span>")
    >>> notes.html()
    "<ol class='undef-notes'><li>Levene undefined: 2 values per group</li></ol>"
    """

    def __init__(self) -> None:
        self.reasons: list[str] = []

    def cell(self, defined: str, reason: object, test: str = "") -> str:
        """``defined`` (already-escaped HTML) when ``reason`` is empty, else "undefined" + note."""
        if not isinstance(reason, str) or not reason:
            return defined
        note = f"{test} undefined: {reason}" if test else f"undefined: {reason}"
        if note not in self.reasons:
            self.reasons.append(note)
        return f"<span class='undef'>undefined<sup>{self.reasons.index(note) + 1}</sup></span>"

    def html(self) -> str:
        if not self.reasons:
            return ""
        items = "".join(f"<li>{esc(r)}</li>" for r in self.reasons)
        return f"<ol class='undef-notes'>{items}</ol>"


def badge(verdict: str) -> str:
    """A coloured verdict label: reproduced / differs / indicative / missing / untestable."""
    return f'<span class="badge {esc(verdict)}">{esc(verdict)}</span>'


def claims_table(claims: Sequence[Claim]) -> str:
    """The thesis's claims beside ours, one row each, the verdict as a badge."""
    df = pd.DataFrame(
        [
            dict(
                where=esc(c.where),
                claim=esc(c.claim),
                thesis=esc(c.thesis),
                ours=esc(c.ours),
                verdict=badge(c.verdict),
            )
            for c in claims
        ]
    )
    return table_html(
        df, left=["where", "claim", "thesis", "ours"], raw=list(df.columns), stacked=True
    )


def section(anchor: str, title: str, inner: str) -> str:
    """A report section (a card with an anchor for the navigation bar)."""
    return f'<section id="{esc(anchor)}"><h2>{esc(title)}</h2>{inner}</section>'


def page(
    title: str,
    subtitle: str,
    nav: Sequence[tuple[str, str]],
    body: str,
    footer: str,
    header_extra: str = "",
) -> str:
    """The whole document; ``header_extra`` (HTML, e.g. the provenance) goes in the header."""
    links = "".join(f'<a href="#{esc(a)}">{esc(t)}</a>' for a, t in nav)
    return (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
        "<meta name='viewport' content='width=device-width, initial-scale=1'>"
        f"<title>{esc(title)}</title><style>{CSS}</style></head><body>"
        f"<header><div class='wrap'><h1>{esc(title)}</h1><p>{esc(subtitle)}</p>"
        f"{header_extra}</div></header>"
        f"<nav><div class='wrap scroll'>{links}</div></nav>"
        f"<main class='wrap'>{body}</main>"
        f"<footer class='wrap'>{footer}</footer></body></html>"
    )
