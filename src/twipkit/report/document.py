"""Study reports that read top-down: a Markdown file and a self-contained HTML page.

Each page opens with the verdict summary (counts as badges, the findings that matter in plain
words), then the figures, then every claim in collapsible tables (a matrix claim's entries
one click further down), then the assumptions. The index is a dashboard of the studies with
links both ways. Verdicts have distinct colours *and* symbols, so the pages read in grey
print and for colour-blind readers; a print style sheet opens every collapsed table.
"""

from __future__ import annotations

import base64
import html
import json
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from twipkit.studies.claims import VERDICTS, Claim, paper_text, tally, value_text

__all__ = ["SYMBOLS", "StudyCard", "claims_markdown", "print_document", "write_index",
           "write_report"]

#: One symbol per verdict, legible without colour.
SYMBOLS = {"reproduced": "\u2713", "differs": "\u2248", "not reproduced": "\u2717",
           "not applicable": "\u2205"}
_CLASS = {v: "v-" + v.replace(" ", "-") for v in VERDICTS}
_PLURAL = {"differs": "differ"}

_CSS = """
:root{--ok:#1a7f37;--ok-bg:#dafbe1;--df:#7d4e00;--df-bg:#fff1c2;--no:#b3261e;--no-bg:#ffe1de;
--na:#4d5560;--na-bg:#eceff2;--line:#d0d7de}
*{box-sizing:border-box}
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,"DejaVu Sans",sans-serif;
max-width:72em;margin:0 auto;padding:1em 1.5em 3em;line-height:1.45;color:#1f2328}
nav{font-size:.9em;margin-bottom:.5em}nav a{color:#0550ae}
h1{font-size:1.6em;margin:.2em 0 .1em}h2{font-size:1.25em;margin-top:1.6em;
border-bottom:1px solid var(--line);padding-bottom:.2em}
.cite{color:#59636e;margin:.1em 0 .8em;font-style:italic}
.summary{border:1px solid var(--line);border-radius:8px;padding:.8em 1.1em;background:#f6f8fa}
.summary p{margin:.4em 0}.findings{margin:.4em 0 .2em;padding-left:1.3em}
.findings li{margin:.25em 0}
.badges{display:flex;flex-wrap:wrap;gap:.4em;margin:.2em 0 .5em}
.badge{display:inline-block;border-radius:1em;padding:.1em .7em;font-weight:600;
font-size:.92em;border:1.5px solid currentColor;white-space:nowrap}
.badge.zero{opacity:.45}
.v-reproduced{color:var(--ok);background:var(--ok-bg)}
.v-differs{color:var(--df);background:var(--df-bg)}
.v-not-reproduced{color:var(--no);background:var(--no-bg)}
.v-not-applicable{color:var(--na);background:var(--na-bg)}
figure{margin:1.2em 0;page-break-inside:avoid}figure img{max-width:100%;height:auto;
border:1px solid var(--line)}figcaption{font-size:.92em;color:#424a53}
details{margin:.5em 0}details>summary{cursor:pointer;font-weight:600;padding:.3em 0}
details>summary .badge{font-size:.8em;margin-left:.3em}
table{border-collapse:collapse;width:100%;table-layout:fixed;font-size:.9em;margin:.3em 0}
td,th{border:1px solid var(--line);padding:.3em .5em;vertical-align:top;text-align:left;
overflow-wrap:anywhere}
th{background:#f6f8fa}
col.c-claim{width:24%}col.c-num{width:10%}col.c-verdict{width:13%}col.c-reason{width:33%}
col.c-src{width:10%}
td.verdict{font-weight:600;white-space:normal}
tr.entries>td{background:#fafbfc;padding:.2em .8em}
tr.entries table{font-size:.95em}
table.headline{table-layout:auto;font-size:.85em}h3{font-size:1.05em;margin-top:1.4em}
.notes li{margin:.3em 0}
.cards{display:grid;grid-template-columns:repeat(auto-fill,minmax(30em,1fr));gap:1em}
.card{border:1px solid var(--line);border-radius:8px;padding:.8em 1em;background:#fff;
display:flex;flex-direction:column;gap:.3em;min-width:0}
.card h2{font-size:1.1em;margin:0;border:0;padding:0}.card .who{color:#59636e;font-size:.9em}
.card img{width:100%;height:15em;object-fit:contain;background:#fff;border:1px solid var(--line)}
.card p{margin:.2em 0}
.legend{font-size:.9em;color:#424a53}
@page{size:A4;margin:12mm}
.print-study{break-before:page}
@media print{nav,.noprint{display:none}body{max-width:none;padding:0}
details>summary{list-style:none}a{color:inherit;text-decoration:none}
.summary{background:none}table{font-size:8pt}figure{break-inside:avoid}}
"""

# opens every <details> for printing (a closed one would print as its summary line only)
_PRINT_JS = ("<script>addEventListener('beforeprint',()=>document.querySelectorAll('details')"
             ".forEach(d=>d.open=true));</script>")


def _e(text: Any) -> str:
    return html.escape(str(text))


def _badges(counts: dict[str, int], *, hide_zero: bool = False) -> str:
    out = []
    for v in VERDICTS:
        n = counts.get(v, 0)
        if hide_zero and not n:
            continue
        word = _PLURAL.get(v, v) if n != 1 else v
        out.append(f'<span class="badge {_CLASS[v]}{" zero" if not n else ""}" '
                   f'title="{_e(v)}">{SYMBOLS[v]} {n} {_e(word)}</span>')
    return '<span class="badges">' + "".join(out) + "</span>"


def _counts_text(counts: dict[str, int]) -> str:
    return ", ".join(f"{SYMBOLS[v]} {n} {_PLURAL.get(v, v) if n != 1 else v}"
                     for v, n in counts.items() if n) or "no claims"


def _verdict_cell(c: Claim) -> str:
    extra = f" ({_e(c.difference)})" if c.difference else ""
    return (f'<td class="verdict {_CLASS[c.verdict]}">{SYMBOLS[c.verdict]} {_e(c.verdict)}'
            f"{extra}</td>")


def _row(c: Claim, *, with_source: bool = True) -> str:
    cells = [f"<td>{_e(c.claim)}</td>", f"<td>{_e(paper_text(c))}</td>",
             f"<td>{_e(value_text(c.ours, c.unit, c.paper))}</td>", _verdict_cell(c),
             f"<td>{_e(c.reason)}</td>"]
    if with_source:
        cells.append(f"<td>{_e(c.source)}</td>")
    return f'<tr class="{_CLASS[c.verdict]}-row">' + "".join(cells) + "</tr>"


def _table(claims: Sequence[Claim], *, with_source: bool = True) -> str:
    cols = ('<colgroup><col class="c-claim"><col class="c-num"><col class="c-num">'
            '<col class="c-verdict"><col class="c-reason">'
            + ('<col class="c-src">' if with_source else "") + "</colgroup>")
    head = ("<tr><th>claim</th><th>paper</th><th>twipkit</th><th>verdict</th><th>reason</th>"
            + ("<th>source</th>" if with_source else "") + "</tr>")
    body = []
    for c in claims:
        body.append(_row(c, with_source=with_source))
        if c.entries:
            counted = len(c.entries) - c.uncounted
            inner = _table(c.entries[:counted], with_source=False)
            if c.uncounted:
                inner += (f"<p>Not counted ({c.uncounted}: zero by structure or equal by "
                          "construction to entries counted elsewhere):</p>"
                          + _table(c.entries[counted:], with_source=False))
            span = 6 if with_source else 5
            body.append(f'<tr class="entries"><td colspan="{span}"><details><summary>'
                        f"the {len(c.entries)} entries of this claim</summary>{inner}"
                        "</details></td></tr>")
    return f"<table>{cols}{head}{''.join(body)}</table>"


def claims_markdown(claims: list[Claim]) -> str:
    """The claims as a Markdown table (a matrix claim's entries follow it, indented)."""
    lines = ["| claim | paper | twipkit | verdict | reason |", "|---|---|---|---|---|"]
    for c in claims:
        verdict = f"{SYMBOLS[c.verdict]} {c.verdict}" + (f" ({c.difference})"
                                                         if c.difference else "")
        lines.append(f"| {c.claim} | {paper_text(c)} | "
                     f"{value_text(c.ours, c.unit, c.paper)} | {verdict} | {c.reason} |")
        for e in c.entries:
            ev = f"{SYMBOLS[e.verdict]} {e.verdict}" + (f" ({e.difference})"
                                                        if e.difference else "")
            lines.append(f"| &nbsp;&nbsp;&rarr; {e.claim} | "
                         f"{paper_text(e)} | "
                         f"{value_text(e.ours, e.unit, e.paper)} | {ev} | {e.reason} |")
    return "\n".join(lines)


def _sections(claims: list[Claim]) -> dict[str, list[Claim]]:
    sections: dict[str, list[Claim]] = {}
    for c in claims:
        sections.setdefault(c.section, []).append(c)
    return sections


def write_report(folder: Path, *, title: str, citation: str, summary: str,
                 claims: list[Claim], figures: list[tuple[str, str]], notes: list[str],
                 data: dict[str, Any], findings: Sequence[str] = (),
                 tables: Sequence[dict[str, Any]] = (),
                 index: str | None = "../index.html") -> None:
    """Write ``report.md``, ``report.html`` and ``results.json`` into ``folder``.

    Parameters
    ----------
    figures : list of (file name, caption)
        PNG files already in ``folder``, most important first.
    findings : sequence of str
        The three to five findings that matter, in plain words, most important first.
    tables : sequence of dict
        Headline tables shown after the figures: ``title``, ``columns``, ``rows`` (lists of
        cells) and ``caption``.
    index : str or None
        Relative link back to the dashboard (None: no link).
    """
    counts = tally(claims)
    sections = _sections(claims)
    md = [f"# {title}", "", f"*{citation}*", "", f"**Verdicts:** {_counts_text(counts)}", "",
          summary, ""]
    if findings:
        md += ["**What matters:**", ""] + [f"- {f}" for f in findings] + [""]
    if figures:
        md += ["## Results", ""]
        for name, caption in figures:
            md += [f"![{caption}]({name})", "", f"*{caption}*", ""]
    for tb in tables:
        md += [f"### {tb['title']}", "", "| " + " | ".join(tb["columns"]) + " |",
               "|" + "---|" * len(tb["columns"])]
        md += ["| " + " | ".join(str(c) for c in row) + " |" for row in tb["rows"]]
        md += ["", f"*{tb.get('caption', '')}*", ""]
    md += ["## Every claim", ""]
    for name, group in sections.items():
        if name:
            md += [f"### {name}", "", f"{_counts_text(tally(group))}", ""]
        md += [claims_markdown(group), ""]
    if notes:
        md += ["## Assumptions and notes", ""] + [f"- {n}" for n in notes] + [""]
    (folder / "report.md").write_text("\n".join(md), encoding="utf-8")

    claim_tables = ""
    for name, group in sections.items():
        # sections with something other than "reproduced" open, so the reader sees them
        opened = " open" if any(c.verdict != "reproduced" for c in group) else ""
        claim_tables += (f"<details{opened}><summary>{_e(name or 'Claims')} "
                   f"{_badges(tally(group), hide_zero=True)}</summary>{_table(group)}</details>")
    figs = ""
    for name, caption in figures:
        data64 = base64.b64encode((folder / name).read_bytes()).decode()
        figs += (f'<figure id="fig-{_e(Path(name).stem)}"><img src="data:image/png;base64,'
                 f'{data64}" alt="{_e(caption)}"><figcaption>{_e(caption)}</figcaption>'
                 "</figure>")
    for tb in tables:
        head = "".join(f"<th>{_e(c)}</th>" for c in tb["columns"])
        body = "".join("<tr>" + "".join(f"<td>{_e(c)}</td>" for c in row) + "</tr>"
                       for row in tb["rows"])
        figs += (f'<h3>{_e(tb["title"])}</h3><table class="headline"><tr>{head}</tr>{body}'
                 f'</table><p class="legend">{_e(tb.get("caption", ""))}</p>')
    notes_html = "".join(f"<li>{_e(n)}</li>" for n in notes)
    findings_html = ("<ul class=\"findings\">" + "".join(f"<li>{_e(f)}</li>" for f in findings)
                     + "</ul>") if findings else ""
    nav = (f'<nav><a href="{_e(index)}">&larr; all reproductions</a></nav>' if index else "")
    legend = ('<p class="legend">Verdicts: ' + " &middot; ".join(
        f'<span class="badge {_CLASS[v]}">{SYMBOLS[v]} {_e(v)}</span>' for v in VERDICTS)
        + ". One matrix or table of printed numbers is one claim (its worst entry shown); "
        "entries equal by construction are listed but not counted.</p>")
    page = f"""<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width,initial-scale=1">
<title>{_e(title)}</title><style>{_CSS}</style></head><body>
{nav}<header><h1>{_e(title)}</h1><p class="cite">{_e(citation)}</p></header>
<section id="summary" class="summary">{_badges(counts)}<p>{_e(summary)}</p>{findings_html}
</section>
{'<h2 id="results">Results</h2>' + figs if figs else ''}
<h2 id="claims">Every claim</h2>{legend}{claim_tables}
{'<h2 id="notes">Assumptions and notes</h2><details><summary>the ' + str(len(notes))
 + ' assumptions and notes behind these numbers</summary><ul class="notes">' + notes_html
 + '</ul></details>' if notes else ''}
{_PRINT_JS}</body></html>"""
    (folder / "report.html").write_text(page, encoding="utf-8")
    payload = {"title": title, "citation": citation, "verdicts": counts, "tables": list(tables),
               "findings": list(findings), "claims": [c.to_dict() for c in claims],
               "notes": notes, "figures": [name for name, _ in figures], "data": data}
    (folder / "results.json").write_text(json.dumps(payload, indent=2, default=_json_default),
                                         encoding="utf-8")


def _json_default(value: Any) -> Any:
    import numpy as np

    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, complex):
        return [value.real, value.imag]
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


@dataclass(frozen=True)
class StudyCard:
    """One study on the dashboard.

    Attributes
    ----------
    name : str
        The study's folder (``muhammad2013``).
    title : str
        The page title.
    authors : str
        Authors and year as a reader names the paper ("Muhammad et al. 2013").
    counts : dict
        Verdict -> number of claims.
    finding : str
        The key finding, one sentence.
    thumbnail : str or None
        A figure's file name inside the study's folder.
    """

    name: str
    title: str
    authors: str
    counts: dict[str, int]
    finding: str = ""
    thumbnail: str | None = None
    paper: str = ""
    extra: dict[str, Any] = field(default_factory=dict)


def write_index(folder: Path, studies: list[StudyCard]) -> None:
    """``index.html`` (a dashboard: paper, authors and year, badges, key finding,
    thumbnail) and ``index.md`` linking each study's report."""
    total = {v: sum(s.counts.get(v, 0) for s in studies) for v in VERDICTS}
    md = ["# twipkit paper reproductions", "",
          f"{len(studies)} papers; claims: {_counts_text(total)}.", "",
          "| study | paper | verdicts | key finding |", "|---|---|---|---|"]
    cards = ""
    for s in studies:
        link = f"{s.name}/report.html"
        md.append(f"| [{s.authors}]({s.name}/report.md) | {s.paper or s.title} | "
                  f"{_counts_text(s.counts)} | {s.finding} |")
        thumb = (f'<a href="{_e(link)}"><img src="{_e(s.name)}/{_e(s.thumbnail)}" '
                 f'alt="{_e(s.authors)}: {_e(s.thumbnail)}"></a>' if s.thumbnail else "")
        cards += (f'<article class="card" id="study-{_e(s.name)}"><h2><a href="{_e(link)}">'
                  f"{_e(s.authors)}</a></h2><div class=\"who\">{_e(s.paper or s.title)}</div>"
                  f"{_badges(s.counts)}<p>{_e(s.finding)}</p>{thumb}"
                  f'<p><a href="{_e(link)}">read the report &rarr;</a></p></article>')
    (folder / "index.md").write_text("\n".join(md) + "\n", encoding="utf-8")
    legend_text = " &middot; ".join(f"{SYMBOLS[v]} {_e(v)}" for v in VERDICTS)
    (folder / "index.html").write_text(
        f"""<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width,initial-scale=1">
<title>twipkit paper reproductions</title><style>{_CSS}</style></head><body>
<header><h1>twipkit paper reproductions</h1>
<p class="cite">Four papers on two-wheeled inverted pendulum robots, re-derived and re-simulated:
each claim of the paper beside our number, with a verdict and its reason.</p></header>
<section id="summary" class="summary">{_badges(total)}
<p>{sum(total.values())} claims over {len(studies)} papers, counted as a reader would: a printed
matrix is one claim (its worst entry decides), entries equal by construction are not counted
again, and stochastic claims ("it balances", "a push topples it") rest on Monte Carlo runs with
95 % intervals.</p><p class="legend">Verdicts: {legend_text}</p></section>
<div class="cards">{cards}</div>{_PRINT_JS}</body></html>""", encoding="utf-8")


def _body(page: str) -> str:
    """What a page shows: its <body> without the navigation and scripts."""
    body = page.split("<body>", 1)[1].rsplit("</body>", 1)[0]
    body = re.sub(r"<nav>.*?</nav>", "", body, flags=re.S)
    return re.sub(r"<script>.*?</script>", "", body, flags=re.S)


def print_document(folder: Path, names: Sequence[str]) -> str:
    """One HTML document to print: the dashboard (more than one study) and each study's
    page from a new page, every collapsed table opened, links to the studies made links
    inside the document. ``folder`` holds ``index.html`` and ``NAME/report.html``."""
    folder = Path(folder)
    parts = []
    if len(names) > 1 and (folder / "index.html").is_file():
        index = _body((folder / "index.html").read_text(encoding="utf-8"))
        for name in names:
            index = index.replace(f'href="{name}/report.html"', f'href="#page-{name}"')
        parts.append(index)
    for name in names:
        body = _body((folder / name / "report.html").read_text(encoding="utf-8"))
        body = re.sub(r'\bid="', f'id="{name}-', body)      # ids unique across the studies
        parts.append(f'<section class="print-study" id="page-{name}">{body}</section>')
    doc = "".join(parts).replace("<details>", "<details open>")
    title = "twipkit paper reproductions"
    if len(names) == 1:
        page = (folder / names[0] / "report.html").read_text(encoding="utf-8")
        title = html.unescape(page.split("<title>", 1)[1].split("</title>", 1)[0])
    return (f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">'
            f"<title>{_e(title)}</title><style>{_CSS}</style></head>"
            f"<body>{doc}</body></html>")
