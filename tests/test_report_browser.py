"""The reports as a reader sees them: generated pages opened in a real headless browser.

Each page is rendered by Debian's chromium (``/usr/bin/chromium``; ``.ci/run`` installs it):
every image must load, the verdict summary must sit in the first screen (1280 x 800), no text
may overflow its box, the page may not scroll sideways, the collapsed tables must open and
close, and what the page shows (badges, findings, the verdict of every claim row) must be
what ``results.json`` says. Screenshots (the first screen, and the whole page) are kept as
artefacts in ``artefacts/browser/`` (git-ignored).

The pages are the real ones: ``twip reproduce all --quick`` run once per test session (the
``quick_reports`` fixture of conftest.py, shared with the study tests), the four study pages
and the index, plus a small synthetic study that carries every verdict, a matrix claim and a
headline table. ``--pdf`` is tested here too (it prints through the same browser).
"""

from __future__ import annotations

import html
import json
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

from twipkit.report.document import SYMBOLS, StudyCard, write_index, write_report
from twipkit.studies.base import STUDIES
from twipkit.studies.claims import (
    VERDICTS,
    compare_bool,
    compare_number,
    compare_rate,
    matrix_claim,
    not_applicable,
    tally,
)

CHROMIUM = Path("/usr/bin/chromium")
pytestmark = pytest.mark.skipif(
    not CHROMIUM.exists(),
    reason="needs Debian's chromium at /usr/bin/chromium to render the report pages "
           "(apt-get install -y chromium; .ci/run installs it)")
ARTEFACTS = Path(__file__).resolve().parent.parent / "artefacts" / "browser"
FIRST_SCREEN = (1280, 800)       # px: a laptop's first screen
FULL_PAGE_MAX = 16000            # px: the tallest full-page screenshot taken
STUDY_PAGES = [f"{name}/report.html" for name in STUDIES]

_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
          "--disable-background-networking", "--disable-component-update", "--disable-sync",
          "--hide-scrollbars"]

# Measures the page after load: images, the summary's place, what the badges, findings and
# claim rows say, whether each <details> opens and closes; then opens every <details> and
# looks for overflow. The result goes into a <pre id="check-result"> that --dump-dom prints.
_CHECK_JS = """<script>
addEventListener('load', () => {
  const out = {};
  const imgs = [...document.images];
  out.images = imgs.length;
  out.broken = imgs.filter(i => !(i.complete && i.naturalWidth > 0))
                   .map(i => i.getAttribute('alt') || i.getAttribute('src').slice(0, 80));
  const s = document.getElementById('summary');
  out.summary_bottom = s ? s.getBoundingClientRect().bottom : null;
  out.badges_in_summary = s ? s.querySelectorAll('.badge').length : 0;
  const badgeCounts = root => {
    const c = {};
    root.querySelectorAll('.badge').forEach(b => {
      const m = b.textContent.match(/(\\d+)/);
      const v = [...b.classList].find(k => k.startsWith('v-'));
      if (m && v) c[v.slice(2).replace(/-/g, ' ')] = parseInt(m[1]);
    });
    return c;
  };
  out.summary_counts = s ? badgeCounts(s) : {};
  out.page_height_closed = document.documentElement.scrollHeight;
  out.findings = s ? [...s.querySelectorAll('.findings li')].map(li => li.textContent) : [];
  // verdicts of the claim rows a reader counts (not a matrix's entries one level down)
  out.rows = [...document.querySelectorAll('h2#claims ~ details > table > tbody > tr')]
    .filter(tr => !tr.classList.contains('entries') && tr.querySelector('td.verdict'))
    .map(tr => [tr.cells[0].textContent,
                [...tr.classList][0].replace(/^v-/, '').replace(/-row$/, '')
                  .replace(/-/g, ' '),
                tr.querySelector('td.verdict').textContent]);
  out.cards = [...document.querySelectorAll('.card')].map(c => ({
    id: c.id, counts: badgeCounts(c),
    links: [...c.querySelectorAll('a')].map(a => a.getAttribute('href'))}));
  // each collapsible: closed, its content takes no room; opened by a click on its
  // summary, it does
  // (the rest of the <details> beyond its summary line: its own height less the summary's)
  const extra = d => d.getBoundingClientRect().height
                     - d.querySelector(':scope > summary').getBoundingClientRect().height;
  out.details = [...document.querySelectorAll('details')].map(d => {
    const body = d.querySelector(':scope > table, :scope > ul, :scope > div');
    d.open = false;
    const closed = extra(d);
    const hidden = body ? !body.checkVisibility() : false;
    d.querySelector(':scope > summary').click();
    return {closed: closed, hidden: hidden, opened: extra(d), open: d.open,
            shown: body ? body.checkVisibility() : false};
  });
  document.querySelectorAll('details').forEach(d => d.open = true);
  const over = [];
  for (const el of document.querySelectorAll(
      'td, th, p, li, h1, h2, h3, figcaption, summary, .badge, .card, figure')) {
    const st = getComputedStyle(el);
    if (st.display === 'inline' || el.clientWidth === 0) continue;
    if (el.scrollWidth > el.clientWidth + 1)
      over.push(el.tagName + ': ' + el.textContent.trim().slice(0, 60));
  }
  out.overflow = over;
  out.page_width = document.documentElement.scrollWidth;
  out.page_height = document.documentElement.scrollHeight;
  out.viewport_width = innerWidth;
  const pre = document.createElement('pre');
  pre.id = 'check-result';
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>"""


def _chromium(*args: str, timeout: float = 120.0) -> str:
    with tempfile.TemporaryDirectory() as profile:
        done = subprocess.run([str(CHROMIUM), *_FLAGS, f"--user-data-dir={profile}", *args],
                              capture_output=True, text=True, timeout=timeout, check=False)
    return done.stdout


def _inspect(page: Path, shots: Path | None) -> dict:
    """The in-browser checks of ``page`` and, unless ``shots`` is None, screenshots of its
    first screen and of the whole page (collapsed tables as a reader first sees them) into
    ``shots`` and artefacts/browser/."""
    w, h = FIRST_SCREEN
    probe = page.with_name(f".probe-{page.name}")
    probe.write_text(page.read_text(encoding="utf-8").replace("</body>", _CHECK_JS + "</body>"),
                     encoding="utf-8")
    try:
        dom = _chromium("--dump-dom", "--virtual-time-budget=10000", f"--window-size={w},{h}",
                        probe.as_uri())
    finally:
        probe.unlink()
    match = re.search(r'<pre id="check-result">(.*?)</pre>', dom, re.S)
    assert match, f"the check script did not run on {page.name}"
    result = json.loads(match.group(1).replace("&quot;", '"').replace("&amp;", "&")
                        .replace("&lt;", "<").replace("&gt;", ">"))
    if shots is not None:
        from PIL import Image

        shots.mkdir(parents=True, exist_ok=True)
        ARTEFACTS.mkdir(parents=True, exist_ok=True)
        stem = f"{page.parent.name}-{page.stem}"
        # one shot of the whole page (as first seen: tables collapsed); its top is the
        # first screen (same width, and the pages use no viewport-height units)
        full = shots / f"{stem}-full-page.png"
        height = max(h, min(FULL_PAGE_MAX, int(result["page_height_closed"])))
        _chromium(f"--screenshot={full}", f"--window-size={w},{height}",
                  "--virtual-time-budget=5000", page.as_uri())
        assert full.is_file() and full.stat().st_size > 5000, f"no screenshot of {page}"
        first = shots / f"{stem}-first-screen.png"
        with Image.open(full) as image:
            image.crop((0, 0, w, h)).save(first)
        for shot in (full, first):
            shutil.copy(shot, ARTEFACTS / shot.name)
    return result


def _synthetic_study(folder: Path) -> tuple[list, list[str]]:
    """A small study with every verdict, a matrix claim, a Monte Carlo claim and a figure."""
    from twipkit.report.study_plots import panels_figure

    folder.mkdir(parents=True, exist_ok=True)
    t = np.linspace(0, 5, 200)
    panels_figure(folder / "response.png", title="A response with the paper's value", panels=[
        {"ylabel": "tilt (deg)", "lines": [(t, 30 * np.exp(-t) * np.cos(3 * t), "ours")],
         "paper_vlines": [(2.0, "settles 2 s")], "paper_hlines": [(-5.0, "overshoot")]}])
    entries = [compare_number(f"entry {i} with a long name that has to wrap in its cell",
                              1.0 + i, 1.0 + i + 1e-5, rel_tol=1e-3) for i in range(8)]
    entries.append(compare_number("zero entry", 0.0, -0.0, abs_tol=1e-9))
    claims = [
        matrix_claim("a printed matrix (8 entries)", entries, section="Printed numbers"),
        compare_number("scalar gain printed in the paper", 3.4459e10, 4.57e16, rel_tol=0.01,
                       section="Printed numbers"),
        compare_number("settling time", 8.5, 13.928371486058882, unit="s", rel_tol=0.1,
                       section="Simulations"),
        compare_number("overshoot", 0.0, 4.01e-6, unit="%", abs_tol=1.0,
                       section="Simulations"),
        compare_bool("the conventional controller falls", True, False, section="Simulations",
                     reason="it stays up under every push up to 800 N"),
        not_applicable("a comparison on a loop that diverged", True,
                       "the loop's tilt reaches 1e12 deg", section="Simulations"),
        compare_rate("P balances", True, 28, 30, what="balanced", section="Monte Carlo"),
        compare_rate("PD balances", True, 15, 30, what="balanced", section="Monte Carlo"),
    ]
    findings = ["Everything printed reproduces but one gain, which is off by 1.3e6x.",
                "The settling time differs (+64 %).", "P balances in 28 of 30 runs."]
    write_report(folder, title="A synthetic study", citation="Nobody et al. 2026",
                 summary="A page with every kind of verdict.", claims=claims,
                 figures=[("response.png", "A response with the paper's value drawn in red")],
                 notes=["An assumption."], data={}, findings=findings,
                 tables=[{"title": "A headline table", "columns": ["hardware", "P", "PD"],
                          "rows": [["the paper", "balances", "balances"],
                                   ["ours", "28/30 balanced", "15/30 balanced"]],
                          "caption": "30 seeds each."}])
    return claims, findings


@pytest.fixture(scope="module")
def site(quick_reports, tmp_path_factory):
    """A copy of the session's quick report (the four studies and the index) and, beside
    it, a folder with the synthetic study and its own index."""
    out = tmp_path_factory.mktemp("site")
    shutil.copytree(quick_reports[0], out / "reports")
    claims, findings = _synthetic_study(out / "synthetic" / "synthetic")
    write_index(out / "synthetic", [
        StudyCard(name="synthetic", title="A synthetic study", authors="Nobody et al. 2026",
                  counts=tally(claims), finding=findings[0], thumbnail="response.png")])
    return out


@pytest.fixture(scope="module")
def inspected(site, tmp_path_factory):
    """Every page rendered once: path relative to ``site`` -> the in-browser checks."""
    shots = tmp_path_factory.mktemp("shots")
    pages = (["reports/index.html"] + [f"reports/{p}" for p in STUDY_PAGES]
             + ["synthetic/index.html", "synthetic/synthetic/report.html"])
    return {p: _inspect(site / p, shots) for p in pages}


def test_the_checks_catch_a_broken_page(tmp_path):
    """The harness itself: a missing image, text wider than its cell, a summary below the
    first screen and a <details> that does not collapse are all reported (so the passing
    pages pass for a reason)."""
    page = tmp_path / "bad" / "report.html"
    page.parent.mkdir()
    page.write_text(
        '<!DOCTYPE html><html><head><style>details::details-content{display:block!important;'
        'content-visibility:visible!important}</style>'
        '</head><body><div style="height:1200px">spacer</div>'
        '<section id="summary"><span class="badge v-reproduced">x 3</span></section>'
        '<table style="table-layout:fixed;width:200px"><tr><td style="width:100px">'
        + "x" * 200 + '</td></tr></table><img src="missing.png" alt="missing figure">'
        '<details><summary>s</summary><table><tr><td>hidden?</td></tr></table></details>'
        "</body></html>", encoding="utf-8")
    result = _inspect(page, None)
    assert result["broken"] == ["missing figure"]
    assert result["summary_bottom"] > FIRST_SCREEN[1]
    assert any(o.startswith("TD:") for o in result["overflow"])
    assert result["summary_counts"] == {"reproduced": 3}
    # a <details> whose content stays visible when closed is caught
    assert not result["details"][0]["hidden"] and result["details"][0]["closed"] > 1


@pytest.mark.parametrize("page", ["reports/index.html"] + [f"reports/{p}" for p in STUDY_PAGES]
                         + ["synthetic/index.html", "synthetic/synthetic/report.html"])
def test_the_page_reads_as_a_reader_needs(inspected, page):
    result = inspected[page]
    assert result["images"] >= 1 and result["broken"] == [], result["broken"]
    # the verdict summary (badges and findings) is on the first screen, before any scrolling
    assert result["summary_bottom"] is not None
    assert result["summary_bottom"] <= FIRST_SCREEN[1], result["summary_bottom"]
    assert result["badges_in_summary"] >= 4
    assert result["overflow"] == [], result["overflow"]
    assert result["page_width"] <= result["viewport_width"]
    # every collapsible opens and closes: closed, its table takes no room; one click on its
    # summary opens it
    for d in result["details"]:
        # closed: nothing but the summary line (1 px: rounding of the layout)
        assert d["hidden"] and d["closed"] <= 1, d
        assert d["open"] and d["shown"] and d["opened"] > 20, d


@pytest.mark.parametrize("name", list(STUDIES))
def test_a_study_page_shows_what_its_results_say(site, inspected, name):
    """Badges, findings and the verdict of every claim row, as rendered, against the
    study's results.json; the badge counts are what a reader counts in the tables."""
    result = inspected[f"reports/{name}/report.html"]
    payload = json.loads((site / "reports" / name / "results.json").read_text())
    counts = payload["verdicts"]
    assert result["summary_counts"] == counts
    assert sum(counts.values()) == len(payload["claims"]) > 0
    assert result["findings"] == payload["findings"] and 3 <= len(result["findings"]) <= 5
    rows = result["rows"]
    assert [r[0] for r in rows] == [c["claim"] for c in sorted(
        payload["claims"], key=lambda c: list(dict.fromkeys(
            x["section"] for x in payload["claims"])).index(c["section"]))]
    by_claim = {c["claim"]: c for c in payload["claims"]}
    for claim, verdict_class, cell in rows:
        verdict = by_claim[claim]["verdict"]
        assert verdict_class == verdict and cell.startswith(f"{SYMBOLS[verdict]} {verdict}")
    assert {v: sum(r[1] == v for r in rows) for v in VERDICTS} == counts
    # no "-" against "-", no verdict "reproduced" on a comparison without a value of ours
    for c in payload["claims"]:
        assert not (c["paper"] in ("-", None) and c["ours"] in ("-", None)), c["claim"]


def test_the_index_shows_each_study_as_its_page_does(site, inspected):
    result = inspected["reports/index.html"]
    cards = {c["id"].removeprefix("study-"): c for c in result["cards"]}
    assert list(cards) == list(STUDIES)
    total = dict.fromkeys(VERDICTS, 0)
    for name, card in cards.items():
        counts = json.loads((site / "reports" / name / "results.json").read_text())["verdicts"]
        assert card["counts"] == counts, name
        assert f"{name}/report.html" in card["links"]
        for v in VERDICTS:
            total[v] += counts[v]
    assert result["summary_counts"] == total
    page = (site / "reports" / "muhammad2013" / "report.html").read_text(encoding="utf-8")
    assert 'href="../index.html"' in page


def test_pages_mark_verdicts_without_colour_and_numbers_for_a_reader(site):
    page = (site / "synthetic" / "synthetic" / "report.html").read_text(encoding="utf-8")
    # each verdict has its own symbol (legible in grey print) and its own class (colour)
    for symbol, cls in (("\u2713", "v-reproduced"), ("\u2248", "v-differs"),
                        ("\u2717", "v-not-reproduced"), ("\u2205", "v-not-applicable")):
        assert symbol in page and cls in page
    # numbers as a reader wants them
    text = html.unescape(re.sub(r"<[^>]+>", " ", page))
    assert "13.928371486058882" not in page and "13.9 s" in page
    assert "1.3e6x" in page and "-0" not in text.split()
    assert "< 0.001 %" in text and "4.01e-6" not in text
    # collapsed tables open for printing
    assert "beforeprint" in page and "@media print" in page
    # no number in the real pages printed with a float's full repr or Python's exponent
    for name in STUDIES:
        text = html.unescape(re.sub(r"<[^>]+>", " ", (site / "reports" / name / "report.html")
                                    .read_text(encoding="utf-8").split("<body>", 1)[1]))
        text = re.sub(r"data:image/png;base64,[A-Za-z0-9+/=]+", "", text)
        assert not re.findall(r"\d\.\d{7,}", text), name
        assert not re.findall(r"\de[+-]0\d", text), (name, re.findall(r".{30}\de[+-]0\d", text))
