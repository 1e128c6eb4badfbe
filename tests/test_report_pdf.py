"""``twip reproduce ... --pdf``: the printed report (twipkit.report.pdf)."""

from __future__ import annotations

import importlib
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from twipkit.report.pdf import PDF_NAME, find_browser, pdf_page_count, write_pdf
from twipkit.studies.base import STUDIES


def _outline(pdf: Path) -> list[str]:
    """The PDF's bookmark titles (Chromium writes one per heading, each with a /Dest; the
    document's own /Title has none), spaces removed (a heading wrapped over two lines loses
    the space at the break). In file order, which is not the document's."""
    titles = []
    for raw in re.findall(rb"/Title\s*(\((?:[^()\\]|\\.)*\)|<[0-9A-Fa-f]+>)\s*/Dest",
                          pdf.read_bytes()):
        if raw.startswith(b"<"):
            data = bytes.fromhex(raw[1:-1].decode())
            text = data[2:].decode("utf-16-be") if data[:2] == b"\xfe\xff" else data.decode(
                "latin-1")
        else:
            text = re.sub(rb"\\(.)", rb"\1", raw[1:-1]).decode("latin-1")
        titles.append(re.sub(r"\s+", "", text))
    return titles


def test_pdf_without_a_browser_is_bad_input_before_any_work(tmp_path):
    out = tmp_path / "report"
    env = {"TWIP_CHROMIUM": str(tmp_path / "no-such-browser"), "PATH": "/usr/bin:/bin",
           "PYTHONPATH": str(Path(__file__).resolve().parent.parent / "src")}
    done = subprocess.run([sys.executable, "-m", "twipkit.cli", "reproduce", "all", "--out",
                           str(out), "--pdf"], capture_output=True, text=True, env=env,
                          timeout=120, check=False)
    assert done.returncode == 2, done.stderr
    lines = [ln for ln in done.stderr.splitlines() if ln.strip()]
    assert done.stdout == "" and len(lines) == 1
    assert "--pdf needs a Chromium-family browser" in lines[0]
    assert "no-such-browser" in lines[0]
    assert not out.exists()


@pytest.mark.skipif(find_browser() is None,
                    reason="needs a Chromium-family browser to print the PDF "
                           "(apt-get install -y chromium; .ci/run installs it)")
def test_the_pdf_holds_the_dashboard_and_every_study(quick_reports, tmp_path):
    site = tmp_path / "reports"
    shutil.copytree(quick_reports[0], site)
    pdf = write_pdf(site, list(STUDIES))
    assert pdf == site / PDF_NAME and pdf.read_bytes()[:5] == b"%PDF-"
    assert not list(site.glob(".*"))            # the print page and partial file are gone
    outline = _outline(pdf)
    titles = [re.sub(r"\s+", "", importlib.import_module(module).TITLE)
              for module, _ in STUDIES.values()]
    # the dashboard's heading and each study's page with its sections
    assert "twipkitpaperreproductions" in outline
    for title in titles:
        assert sum(t.startswith(title[:40]) for t in outline) == 1, title
    assert outline.count("Everyclaim") == len(STUDIES)
    # every study starts on a new page and its collapsed tables are printed open: far more
    # pages than one per study (the full quick report prints to about 40 A4 pages)
    assert pdf_page_count(pdf) >= 5 * len(STUDIES)
    # one study alone: no dashboard
    one = tmp_path / "one"
    shutil.copytree(quick_reports[0] / "lee_kaist", one / "lee_kaist")
    single = write_pdf(one, ["lee_kaist"])
    alone = _outline(single)
    assert "twipkitpaperreproductions" not in alone and alone.count("Everyclaim") == 1
    assert any(t.startswith(titles[list(STUDIES).index("lee_kaist")][:40]) for t in alone)
    assert pdf_page_count(single) < pdf_page_count(pdf)
