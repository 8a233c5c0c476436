"""The notebooks run top to bottom and check what they show (each ends its key computations with assertions).

A wrong figure fails an assertion inside the notebook, which fails its cell, which fails this test.
"""


import pytest
from conftest import REPO

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = sorted((REPO / "notebooks").glob("*.ipynb"))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_executes_and_checks_itself(path, tmp_path):
    nb = nbformat.read(path, as_version=4)
    code = [c.source for c in nb.cells if c.cell_type == "code"]
    assert any("assert " in source for source in code), f"{path.name} asserts nothing it computes"
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()  # raises CellExecutionError on a failing cell (a failed assertion among them)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_is_stored_with_its_outputs(path):
    """What a reader browsing the project (or the documentation) sees: every code cell ran (tools/execute_notebooks.py)."""
    nb = nbformat.read(path, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(c.get("execution_count") for c in code), f"{path.name}: run tools/execute_notebooks.py"
    assert any(o.get("output_type") in ("display_data", "execute_result") for c in code for o in c.outputs)
