"""Sphinx configuration of the locsafe book (Sphinx + MyST-NB + sphinx-book-theme).

Builds offline: MathJax is bundled by sphinx-mathjax-offline, the theme ships
its assets. ``book/chapters`` is a symlink to the repository's ``chapters/``,
so the notebooks are read where they live.

Execution is controlled by ``LOCSAFE_NB_EXECUTION``: ``force`` (default;
every notebook runs on every build, so a library change can never leave a
stale output; ``make book`` also passes ``-E`` so Sphinx re-reads every page
rather than only the changed ones), ``off`` (``make test`` checks the book's structure without
executing twice) or ``scoreboard`` (only the scoreboard page runs, from the
records already written: ``make test`` renders it through Sphinx this way). A
cell error fails the build.
"""

import os
import sys
from pathlib import Path

BOOK_DIR = Path(__file__).resolve().parent
sys.path.insert(0, str(BOOK_DIR.parent))
# Kernels inherit this: training progress bars are for terminals and Jupyter,
# not for pages (a text bar becomes hundreds of lines of output).
os.environ.setdefault("LOCSAFE_PROGRESS", "0")

project = "locsafe"
author = "the locsafe authors"
copyright = "2026, the locsafe authors"
html_title = "locsafe: localisation-safe RL navigation, reproduced"

extensions = ["myst_nb", "sphinx-mathjax-offline"]
root_doc = "index"
exclude_patterns = ["_build", "jupyter_execute", "**/.ipynb_checkpoints", "**/README.md"]
source_suffix = {".md": "myst-nb", ".ipynb": "myst-nb"}

myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

_EXECUTION = os.environ.get("LOCSAFE_NB_EXECUTION", "force")
if _EXECUTION not in ("force", "off", "scoreboard"):
    raise ValueError(f"LOCSAFE_NB_EXECUTION must be force, off or scoreboard, got {_EXECUTION!r}")
nb_execution_mode = "off" if _EXECUTION == "off" else "force"
nb_execution_raise_on_error = True
nb_execution_show_tb = True
nb_execution_timeout = int(os.environ.get("LOCSAFE_NB_TIMEOUT", "1800"))
nb_merge_streams = True
nb_render_markdown_format = "myst"
nb_execution_excludepatterns = ["chapters/*/*"] if _EXECUTION == "scoreboard" else []

html_theme = "sphinx_book_theme"
html_theme_options = {
    "show_toc_level": 2,
    "use_download_button": False,
    "use_fullscreen_button": False,
    "use_repository_button": False,
}
html_static_path = []
html_last_updated_fmt = None
html_show_sourcelink = False

# The scoreboard reads the records that every other page writes while it
# executes, so it must be read (and executed) last.
SCOREBOARD = "scoreboard"


def _scoreboard_last(app, env, docnames):
    if SCOREBOARD in docnames:
        docnames.remove(SCOREBOARD)
        docnames.append(SCOREBOARD)


def setup(app):
    app.connect("env-before-read-docs", _scoreboard_last)
