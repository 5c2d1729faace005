"""Sphinx configuration of coopsym's API reference (``make docs``: warnings are errors)."""
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
os.environ.setdefault("MPLBACKEND", "Agg")

project = "coopsym"
author = "the coopsym authors"
copyright = "2026, the coopsym authors"

extensions = ["sphinx.ext.autodoc", "sphinx.ext.autosummary", "sphinx.ext.napoleon", "sphinx.ext.viewcode",
              "sphinx.ext.mathjax"]
autosummary_generate = True
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
napoleon_numpy_docstring = True
napoleon_google_docstring = False
napoleon_use_ivar = True  # dataclass fields: autodoc documents them already; an Attributes section must not again
nitpicky = False
exclude_patterns = ["_build"]
html_theme = "alabaster"
html_static_path = []
# ref.python: a short attribute name (s, G, qr_dot) that several classes have makes an ambiguous cross-reference
# in autodoc's type descriptions; every one of them still links to a class that has it.
suppress_warnings = ["autosummary.import_cycle", "ref.python"]

# The gallery: one entry per analysis/*.py script, its docstring and the figures it writes, made at every build
# (so a new script appears without editing the docs).
GALLERY_FIGURES = {
    "thesis_arm.py": ["thesis_configuration.png"],
    "closed_chain.py": ["cac_alpha0.png", "cac_compliant_vs_rigid.png"],
    "three_arms.py": ["three_arms.png"],
    "two_ur5.py": ["two_ur5_cac.png", "two_ur5_hic.png"],
}


def _gallery() -> str:
    import ast

    lines = ["Gallery: the analysis scripts", "=============================", "",
             "Each script of ``analysis/`` runs one study with the public API and writes its figures and a report "
             "under ``reports/``. Run them from the checkout: ``.venv/bin/python analysis/NAME.py --help``.", ""]
    for script in sorted((ROOT / "analysis").glob("*.py")):
        doc = ast.get_docstring(ast.parse(script.read_text())) or ""
        lines += [script.name, "-" * len(script.name), ""]
        lines += [line.replace("\\", "\\\\").replace("|", "\\|").replace("*", "\\*") for line in doc.splitlines()]
        lines += ["", f"Source: ``analysis/{script.name}``.", ""]
        for fig in GALLERY_FIGURES.get(script.name, []):
            if (ROOT / "reports" / fig).exists():
                lines += [f".. image:: ../reports/{fig}", "   :width: 80%", ""]
    return "\n".join(lines) + "\n"


_GALLERY = Path(__file__).parent / "gallery.rst"
if not _GALLERY.exists() or _GALLERY.read_text() != _gallery():
    _GALLERY.write_text(_gallery())

autodoc_default_options["ignore-module-all"] = True  # a package page documents what it defines, not re-exports


def _plain_bars(app, what, name, obj, options, lines):
    """coopsym's docstrings write norms and absolute values as |x| (plain text, as the thesis's digest does) and
    use no reStructuredText substitutions: escape the bars so docutils reads them as text."""
    lines[:] = [line.replace("|", "\\|") for line in lines]


def setup(app):
    app.connect("autodoc-process-docstring", _plain_bars)
