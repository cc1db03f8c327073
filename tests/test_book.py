"""The book's structure: Sphinx builds with warnings as errors, without
executing notebooks (they are executed by test_notebooks and by `make book`)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from locsafe_core.paths import REPO_ROOT
from locsafe_core.repro.notebooks import list_notebooks

BOOK = REPO_ROOT / "book"


@pytest.fixture(scope="module")
def built_book(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("book")
    env = os.environ | {"LOCSAFE_NB_EXECUTION": "off"}
    proc = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-b", "html", "-q",
         "-d", str(out / "doctrees"), str(BOOK), str(out / "html")],
        capture_output=True, text=True, env=env, timeout=600,
    )
    assert proc.returncode == 0, f"sphinx-build failed:\n{proc.stdout}\n{proc.stderr}"
    return out / "html"


def test_landing_page_scoreboard_and_every_notebook_are_pages(built_book):
    assert (built_book / "index.html").is_file()
    assert "Reproduction scoreboard" in (built_book / "scoreboard.html").read_text()
    for nb in list_notebooks():
        page = built_book / nb.relative_to(REPO_ROOT).with_suffix(".html")
        assert page.is_file(), f"{nb} is not in the book"


def test_parts_in_reading_order(built_book):
    index = (built_book / "index.html").read_text()
    positions = [index.find(f"Chapter {n}") for n in (3, 4, 5, 6)]
    assert all(p >= 0 for p in positions) and positions == sorted(positions)


def test_built_html_reads_offline(built_book):
    external = re.compile(r"""(?:src|href)=["'](?:https?:)?//""")
    offenders = [str(p.relative_to(built_book)) for p in built_book.rglob("*.html")
                 if external.search(p.read_text(errors="replace"))]
    assert not offenders, f"pages that load external resources: {offenders}"
    assert (built_book / "_static" / "mathjax" / "tex-chtml.js").is_file()
