"""Study reports: a Markdown file and a self-contained HTML page (figures embedded)."""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path
from typing import Any

from twipkit.studies.claims import Claim, tally

__all__ = ["claims_markdown", "write_index", "write_report"]


def _fmt(value: Any, unit: str) -> str:
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        text = f"{value:.4g}"
    else:
        text = str(value)
    return f"{text} {unit}".strip()


def claims_markdown(claims: list[Claim]) -> str:
    """The claims as a Markdown table."""
    lines = ["| claim | paper | twipkit | verdict | reason |", "|---|---|---|---|---|"]
    for c in claims:
        lines.append(f"| {c.claim} | {_fmt(c.paper, c.unit)} | {_fmt(c.ours, c.unit)} | "
                     f"{c.verdict} | {c.reason} |")
    return "\n".join(lines)


def write_report(folder: Path, *, title: str, citation: str, summary: str,
                 claims: list[Claim], figures: list[tuple[str, str]], notes: list[str],
                 data: dict[str, Any]) -> None:
    """Write ``report.md``, ``report.html`` and ``results.json`` into ``folder``.

    Parameters
    ----------
    figures : list of (file name, caption)
        PNG files already in ``folder``.
    """
    tally_text = tally(claims)
    sections: dict[str, list[Claim]] = {}
    for c in claims:
        sections.setdefault(c.section, []).append(c)
    md = [f"# {title}", "", f"*{citation}*", "", summary, "", f"**Verdicts:** {tally_text}.", ""]
    for name, group in sections.items():
        if name:
            md += [f"## {name}", ""]
        md += [claims_markdown(group), ""]
    if notes:
        md += ["## Assumptions and notes", ""] + [f"- {n}" for n in notes] + [""]
    if figures:
        md += ["## Figures", ""]
        for name, caption in figures:
            md += [f"![{caption}]({name})", "", f"*{caption}*", ""]
    (folder / "report.md").write_text("\n".join(md), encoding="utf-8")

    tables = ""
    for name, group in sections.items():
        rows = "".join(
            f'<tr class="{"ok" if c.reproduced else "off"}">' + "".join(
                f"<td>{html.escape(str(cell))}</td>" for cell in (
                    c.claim, _fmt(c.paper, c.unit), _fmt(c.ours, c.unit), c.verdict, c.reason))
            + "</tr>" for c in group)
        tables += (f"<h2>{html.escape(name)}</h2>" if name else "") + (
            "<table><tr><th>claim</th><th>paper</th><th>twipkit</th><th>verdict</th>"
            f"<th>reason</th></tr>{rows}</table>")
    figs = ""
    for name, caption in figures:
        data64 = base64.b64encode((folder / name).read_bytes()).decode()
        figs += (f'<figure><img src="data:image/png;base64,{data64}" alt="{html.escape(caption)}">'
                 f"<figcaption>{html.escape(caption)}</figcaption></figure>")
    notes_html = "".join(f"<li>{html.escape(n)}</li>" for n in notes)
    page = f"""<!DOCTYPE html><html><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>body{{font-family:sans-serif;max-width:70em;margin:2em auto;line-height:1.4}}
table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;padding:.3em .6em;vertical-align:top}}
img{{max-width:100%}}figure{{margin:1.5em 0}}tr.off td{{background:#fff3e0}}</style></head><body>
<h1>{html.escape(title)}</h1><p><em>{html.escape(citation)}</em></p><p>{html.escape(summary)}</p>
<p><strong>Verdicts:</strong> {html.escape(tally_text)}.</p>
{tables}{'<h2>Assumptions and notes</h2><ul>' + notes_html + '</ul>' if notes else ''}
{'<h2>Figures</h2>' + figs if figures else ''}</body></html>"""
    (folder / "report.html").write_text(page, encoding="utf-8")
    payload = {"title": title, "citation": citation, "claims": [c.to_dict() for c in claims],
               "notes": notes, "figures": [name for name, _ in figures], "data": data}
    (folder / "results.json").write_text(json.dumps(payload, indent=2, default=_json_default),
                                         encoding="utf-8")


def _json_default(value: Any) -> Any:
    import numpy as np

    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, complex):
        return [value.real, value.imag]
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def write_index(folder: Path, studies: list[tuple[str, str, str]]) -> None:
    """``index.html`` and ``index.md`` linking each study: (folder name, title, tally)."""
    md = ["# twipkit paper reproductions", ""]
    items = ""
    for name, title, verdicts in studies:
        md.append(f"- [{title}]({name}/report.md) — {verdicts}")
        items += (f'<li><a href="{html.escape(name)}/report.html">{html.escape(title)}</a> '
                  f"— {html.escape(verdicts)}</li>")
    (folder / "index.md").write_text("\n".join(md) + "\n", encoding="utf-8")
    (folder / "index.html").write_text(
        f'<!DOCTYPE html><html><head><meta charset="utf-8"><title>twipkit reproductions'
        f"</title></head><body><h1>twipkit paper reproductions</h1><ul>{items}</ul>"
        f"</body></html>", encoding="utf-8")
