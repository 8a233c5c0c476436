"""Execute the notebooks in place so that they are stored with their outputs (figures, tables, animations).

    python tools/execute_notebooks.py [notebooks/02_tracking.ipynb ...]

Each runs top to bottom in a scratch folder (the files a notebook writes stay out of the clone);
a failing cell (a failed assertion among them) stops with the notebook's name. The documentation
(``docs/``) shows the stored outputs; the tests execute fresh copies.
"""

import argparse
import sys
import tempfile
import time
from pathlib import Path

import nbclient
import nbformat

ROOT = Path(__file__).resolve().parent.parent


def execute(path, timeout=900):
    nb = nbformat.read(path, as_version=4)
    with tempfile.TemporaryDirectory() as scratch:
        nbclient.NotebookClient(nb, timeout=timeout, kernel_name="python3",
                                resources={"metadata": {"path": scratch}}).execute()
    for cell in nb.cells:  # no run-specific noise in the stored file
        cell.get("metadata", {}).pop("execution", None)
    nbformat.write(nb, path)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("notebooks", nargs="*", help="default: every notebook in notebooks/")
    args = parser.parse_args(argv)
    paths = [Path(p) for p in args.notebooks] or sorted((ROOT / "notebooks").glob("*.ipynb"))
    for path in paths:
        start = time.perf_counter()
        try:
            execute(path)
        except nbclient.exceptions.CellExecutionError as exc:
            print(f"{path.name}: a cell failed:\n{str(exc)[-2000:]}", file=sys.stderr)
            return 1
        print(f"{path.name}: executed in {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
