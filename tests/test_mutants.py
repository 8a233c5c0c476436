"""The mutation check (tools/mutants.py): each deliberate defect is caught by a test of the default suite.

Slow (each mutant recompiles the code it changes and runs its tests): ``python -m pytest -m slow``; ``.ci/run``
runs the tool itself after the suite.
"""

import subprocess
import sys

import pytest
from support import REPO

TOOL = REPO / "tools" / "mutants.py"


@pytest.mark.slow
def test_every_mutant_is_killed_by_a_test():
    import importlib.util

    spec = importlib.util.spec_from_file_location("mutants", TOOL)
    mutants = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mutants)
    proc = subprocess.run([sys.executable, str(TOOL)], capture_output=True, text=True, timeout=3600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert f"{len(mutants.MUTANTS)} of {len(mutants.MUTANTS)} mutants killed" in proc.stdout
