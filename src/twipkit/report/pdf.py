"""A printable PDF of the reproductions, printed by a headless Chromium-family browser.

``twip reproduce ... --pdf`` writes ``OUT/report.pdf``: the dashboard (when more than one
study ran), then each study's page from a new page, every collapsed table opened, with a
document outline (bookmarks) of the headings. The browser prints the same HTML a reader
opens, so the PDF and the pages cannot drift apart.

The browser is ``$TWIP_CHROMIUM`` if set, else the first of ``chromium``,
``chromium-browser``, ``google-chrome``, ``google-chrome-stable`` on ``PATH`` (Debian:
``apt-get install chromium``).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

from twipkit.errors import ConfigError, TwipError

__all__ = ["BROWSERS", "PdfError", "find_browser", "pdf_page_count", "print_to_pdf",
           "require_browser", "write_pdf"]

#: Executables tried, in order, when ``TWIP_CHROMIUM`` is not set.
BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
PDF_NAME = "report.pdf"


class PdfError(TwipError):
    """The browser did not produce the PDF."""


def find_browser() -> str | None:
    """The browser that prints the PDF (module docstring), or None if there is none."""
    env = os.environ.get("TWIP_CHROMIUM")
    if env:
        return env if Path(env).is_file() or shutil.which(env) else None
    for name in BROWSERS:
        path = shutil.which(name)
        if path:
            return path
    return None


def require_browser() -> str:
    """:func:`find_browser`, or a :class:`~twipkit.errors.ConfigError` saying how to get one
    (raised before any work: ``--pdf`` without a browser is bad input)."""
    browser = find_browser()
    if browser is None:
        env = os.environ.get("TWIP_CHROMIUM")
        raise ConfigError(
            "--pdf needs a Chromium-family browser to print the report: "
            + (f"TWIP_CHROMIUM={env!r} is not an executable" if env else
               f"none of {', '.join(BROWSERS)} is on PATH")
            + " (Debian: apt-get install chromium; or set TWIP_CHROMIUM=/path/to/chrome)")
    return browser


def print_to_pdf(html: Path, pdf: Path, *, browser: str | None = None,
                 timeout: float = 300.0) -> Path:
    """Print the page ``html`` to ``pdf`` (A4, no header or footer, with an outline).

    Raises
    ------
    PdfError
        The browser failed, timed out or wrote no PDF.
    """
    browser = browser or require_browser()
    pdf = Path(pdf)
    tmp = pdf.with_name(f".{pdf.name}.partial")
    flags = ["--headless", "--disable-gpu", "--no-first-run", "--disable-sync",
             "--disable-background-networking", "--disable-component-update",
             "--no-pdf-header-footer", "--generate-pdf-document-outline",
             "--virtual-time-budget=20000", f"--print-to-pdf={tmp}"]
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        flags.append("--no-sandbox")       # Chromium refuses to run as root with its sandbox
    with tempfile.TemporaryDirectory() as profile:
        try:
            done = subprocess.run([browser, *flags, f"--user-data-dir={profile}",
                                   Path(html).resolve().as_uri()],
                                  capture_output=True, text=True, timeout=timeout, check=False)
        except (OSError, subprocess.TimeoutExpired) as exc:
            tmp.unlink(missing_ok=True)
            raise PdfError(f"{browser} could not print {html} to PDF: {exc}") from None
    if not (tmp.is_file() and tmp.read_bytes()[:5] == b"%PDF-"):
        tmp.unlink(missing_ok=True)
        last = (done.stderr.strip().splitlines() or ["no message"])[-1]
        raise PdfError(f"{browser} wrote no PDF for {html} (exit {done.returncode}: {last})")
    tmp.replace(pdf)
    return pdf


def pdf_page_count(pdf: Path) -> int:
    """Pages of a PDF as Chromium writes it (uncompressed page objects)."""
    return len(re.findall(rb"/Type\s*/Page(?![s\w])", Path(pdf).read_bytes()))


def write_pdf(folder: Path, names: list[str], *, browser: str | None = None) -> Path:
    """``folder/report.pdf``: the dashboard (more than one study) and the studies ``names``
    (their pages already in ``folder/NAME/report.html``)."""
    from twipkit.report.document import print_document

    folder = Path(folder)
    page = folder / ".report-print.html"     # beside the pages: the thumbnails resolve
    page.write_text(print_document(folder, names), encoding="utf-8")
    try:
        return print_to_pdf(page, folder / PDF_NAME, browser=browser)
    finally:
        page.unlink(missing_ok=True)
