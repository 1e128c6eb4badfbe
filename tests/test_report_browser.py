"""The reports as a reader sees them: generated pages opened in a real headless browser.

Each page is rendered by Debian's chromium (``/usr/bin/chromium``; ``.ci/run`` installs it):
every image must load, the verdict summary must sit in the first screen (1280 x 800), no text
may overflow its box and the page may not scroll sideways. Screenshots are kept as artefacts
in ``artefacts/browser/`` (git-ignored) and in the test's tmp folder.

To stay fast the pages come from one real study run (Muhammad et al. 2013, quick) and a small
synthetic study that carries every verdict, a matrix claim and a headline table; the index
links both.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

from twipkit.report.document import StudyCard, write_index, write_report
from twipkit.studies.claims import (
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

_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
          "--disable-background-networking", "--disable-component-update", "--disable-sync",
          "--hide-scrollbars"]

# Measures the page after load, then opens every <details> and looks for overflow; the
# result goes into a <pre id="check-result"> that --dump-dom prints.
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
  out.viewport_width = innerWidth;
  const pre = document.createElement('pre');
  pre.id = 'check-result';
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>"""


def _chromium(*args: str, timeout: float = 90.0) -> str:
    with tempfile.TemporaryDirectory() as profile:
        done = subprocess.run([str(CHROMIUM), *_FLAGS, f"--user-data-dir={profile}", *args],
                              capture_output=True, text=True, timeout=timeout, check=False)
    return done.stdout


def _inspect(page: Path, shots: Path | None) -> dict:
    """A screenshot of ``page`` (its first screen; ``shots=None``: none) and the in-browser
    checks."""
    w, h = FIRST_SCREEN
    if shots is not None:
        shots.mkdir(parents=True, exist_ok=True)
        target = shots / f"{page.parent.name}-{page.stem}-first-screen.png"
        _chromium(f"--screenshot={target}", f"--window-size={w},{h}", page.as_uri())
        assert target.is_file() and target.stat().st_size > 5000, f"no screenshot of {page}"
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
    return json.loads(match.group(1).replace("&quot;", '"').replace("&amp;", "&")
                      .replace("&lt;", "<").replace("&gt;", ">"))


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
def site(tmp_path_factory):
    """A report folder: one real study (quick), a synthetic one, and the index."""
    from twipkit.studies.base import run_study

    out = tmp_path_factory.mktemp("report")
    outcome, _ = run_study("muhammad2013", out, quick=True)
    claims, findings = _synthetic_study(out / "synthetic")
    write_index(out, [
        StudyCard(name="muhammad2013", title="Muhammad et al. 2013", authors="Muhammad et al. "
                  "2013", counts=tally(outcome.claims), finding=outcome.findings[0],
                  thumbnail="tracking.png", paper="Multiple operating points"),
        StudyCard(name="synthetic", title="A synthetic study", authors="Nobody et al. 2026",
                  counts=tally(claims), finding=findings[0], thumbnail="response.png")])
    return out


def test_the_checks_catch_a_broken_page(tmp_path):
    """The harness itself: a missing image, text wider than its cell and a summary below the
    first screen are all reported (so the passing pages above pass for a reason)."""
    page = tmp_path / "bad" / "report.html"
    page.parent.mkdir()
    page.write_text(
        '<!DOCTYPE html><html><body><div style="height:1200px">spacer</div>'
        '<section id="summary"><span class="badge">x</span></section>'
        '<table style="table-layout:fixed;width:200px"><tr><td style="width:100px">'
        + "x" * 200 + '</td></tr></table><img src="missing.png" alt="missing figure">'
        "</body></html>", encoding="utf-8")
    result = _inspect(page, None)
    assert result["broken"] == ["missing figure"]
    assert result["summary_bottom"] > FIRST_SCREEN[1]
    assert any(o.startswith("TD:") for o in result["overflow"])


@pytest.mark.parametrize("page", ["index.html", "muhammad2013/report.html",
                                  "synthetic/report.html"])
def test_the_page_reads_as_a_reader_needs(site, page, tmp_path):
    path = site / page
    result = _inspect(path, tmp_path / "shots")
    for shot in (tmp_path / "shots").iterdir():        # keep the screenshots as artefacts
        ARTEFACTS.mkdir(parents=True, exist_ok=True)
        shutil.copy(shot, ARTEFACTS / shot.name)
    assert result["images"] >= 1 and result["broken"] == [], result["broken"]
    # the verdict summary (badges and findings) is on the first screen, before any scrolling
    assert result["summary_bottom"] is not None
    assert result["summary_bottom"] <= FIRST_SCREEN[1], result["summary_bottom"]
    assert result["badges_in_summary"] >= 4
    assert result["overflow"] == [], result["overflow"]
    assert result["page_width"] <= result["viewport_width"]


def test_pages_link_both_ways_and_mark_verdicts_without_colour(site):
    index = (site / "index.html").read_text(encoding="utf-8")
    assert 'href="muhammad2013/report.html"' in index and 'src="muhammad2013/tracking.png"' in index
    page = (site / "synthetic" / "report.html").read_text(encoding="utf-8")
    assert 'href="../index.html"' in page
    # each verdict has its own symbol (legible in grey print) and its own class (colour)
    for symbol, cls in (("\u2713", "v-reproduced"), ("\u2248", "v-differs"),
                        ("\u2717", "v-not-reproduced"), ("\u2205", "v-not-applicable")):
        assert symbol in page and cls in page
    # numbers as a reader wants them
    assert "13.928371486058882" not in page and "13.9 s" in page
    assert "1.3e6x" in page and "-0" not in re.sub(r"<[^>]+>", " ", page).split()
    # collapsed tables open for printing
    assert "beforeprint" in page and "@media print" in page
