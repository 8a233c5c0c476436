"""Sphinx configuration: the documentation site (``python -m sphinx -W -b html docs docs/_build/html``).

Built offline: the notebooks are shown with the outputs they are stored with (``tools/execute_notebooks.py``
refreshes them; nothing executes here), the schema reference is generated from the package's schemas,
the API reference from its numpydoc docstrings.
"""

import shutil
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE / "_ext"))
sys.path.insert(0, str(ROOT))

import srspm_ctrl  # noqa: E402

project = "srspm_ctrl"
author = "the srspm_ctrl developers"
release = version = srspm_ctrl.__version__
extensions = ["myst_nb", "sphinx.ext.autodoc", "numpydoc", "schema_pages"]
source_suffix = {".md": "myst-nb", ".ipynb": "myst-nb"}
exclude_patterns = ["_build", "images/README.md"]
nb_execution_mode = "off"  # the notebooks' stored outputs
myst_enable_extensions = ["dollarmath"]
myst_heading_anchors = 3
html_theme = "furo"
html_title = f"srspm_ctrl {release}"
html_static_path = []
autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "show-inheritance": False}
autodoc_typehints = "none"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_validation_checks = set()
suppress_warnings = ["myst.header"]
# an unresolved cross-reference is a warning, so the -W build fails on a stale module path
nitpicky = True
# the standard library's classes cannot be linked offline (no intersphinx): the one a documented base names
nitpick_ignore = [("py:class", "collections.abc.Mapping")]


def _copy_notebooks(app):
    """The notebooks, from notebooks/ (where they live) into the source tree."""
    target = HERE / "notebooks"
    target.mkdir(exist_ok=True)
    for path in sorted((ROOT / "notebooks").glob("*.ipynb")):
        shutil.copy2(path, target / path.name)


def setup(app):
    app.connect("builder-inited", _copy_notebooks)
