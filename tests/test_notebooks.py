"""The notebooks run top to bottom and check what they show (each ends its key computations with assertions).

A wrong figure fails an assertion inside the notebook, which fails its cell, which fails this test. Run
fresh, every cell reproduces the text it is stored with (numbers to a relative 1e-6), except the cells
tagged ``varies`` (their text holds wall times).
"""

import re

import pytest
from support import REPO

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = sorted((REPO / "notebooks").glob("*.ipynb"))

LONG = {"02_tracking.ipynb", "04_formulations.ipynb", "07_real_machine.ipynb", "08_identification.ipynb",
        "09_workspace.ipynb", "14_motion_cueing.ipynb"}
"""The notebooks whose fresh run takes a minute or more from an empty compile cache (measured 33 to 200 s): run by
``-m slow``, the default suite executes the others (every notebook's stored outputs and names are still checked)."""


@pytest.mark.parametrize("path", [pytest.param(p, marks=pytest.mark.slow) if p.name in LONG else p
                                  for p in NOTEBOOKS], ids=[p.name for p in NOTEBOOKS])
def test_notebook_executes_and_checks_itself(path, tmp_path):
    nb = nbformat.read(path, as_version=4)
    code = [c.source for c in nb.cells if c.cell_type == "code"]
    assert any("assert " in source for source in code), f"{path.name} asserts nothing it computes"
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    stored = nbformat.read(path, as_version=4)
    client.execute()  # raises CellExecutionError on a failing cell (a failed assertion among them)
    for index, (fresh, kept) in enumerate(zip(nb.cells, stored.cells)):
        if kept.cell_type != "code" or "varies" in kept.get("metadata", {}).get("tags", []):
            continue
        mismatch = _text_mismatch(_text(kept), _text(fresh))
        assert mismatch is None, f"{path.name} cell {index}: the stored text is not what it computes: {mismatch}"


_NUMBER = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")


def _text(cell):
    """The text a code cell shows: its printed streams and the plain text of its results."""
    parts = []
    for out in cell.get("outputs", []):
        if out.get("output_type") == "stream":
            parts.append(out.get("text", ""))
        elif out.get("output_type") in ("execute_result", "display_data"):
            parts.append(out.get("data", {}).get("text/plain", "") if "image/png" not in out.get("data", {}) else "")
    return "".join(parts)


def _text_mismatch(stored, fresh, rel=1e-6):
    """None when the words match exactly and the numbers to ``rel``; else the first difference."""
    words_a, words_b = _NUMBER.split(stored), _NUMBER.split(fresh)
    if words_a != words_b:
        first = next(i for i, (a, b) in enumerate(zip(words_a + [""], words_b + [""])) if a != b)
        return f"text {(words_a + [''])[first]!r} became {(words_b + [''])[first]!r}"
    for a, b in zip(_NUMBER.findall(stored), _NUMBER.findall(fresh)):
        x, y = float(a), float(b)
        if abs(x - y) > rel * max(abs(x), abs(y)) and abs(x - y) > 1e-12:
            return f"{a} became {b}"
    return None


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_is_stored_with_its_outputs(path):
    """What a reader browsing the project (or the documentation) sees: every code cell ran (tools/execute_notebooks.py)."""
    nb = nbformat.read(path, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(c.get("execution_count") for c in code), f"{path.name}: run tools/execute_notebooks.py"
    assert any(o.get("output_type") in ("display_data", "execute_result") for c in code for o in c.outputs)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_uses_public_names_only(path):
    """What a notebook needs is public API: imports from ``srspm_ctrl`` or one of its packages, of names the
    package exports (its ``__all__``) or of its modules; nothing private."""
    import importlib

    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        if cell.cell_type != "code":
            continue
        for module, names in re.findall(r"^from (srspm_ctrl[\w.]*) import ([\w, ]+)$", cell.source, flags=re.M):
            package = importlib.import_module(module)
            assert module.count(".") <= 1 and hasattr(package, "__path__"), f"{path.name}: {module} is not a package"
            for name in (n.strip() for n in names.split(",")):
                public = name in getattr(package, "__all__", ()) or hasattr(importlib.import_module(module), name) \
                    and isinstance(getattr(package, name), type(package))
                assert public and not name.startswith("_"), f"{path.name}: {module}.{name} is not public"
