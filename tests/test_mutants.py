"""The mutation check (tools/mutants.py): each deliberate defect is caught by at least one test.

Slow (each mutant recompiles the code it changes and runs its tests twice): ``python -m pytest -m slow``.
"""

import subprocess
import sys

import pytest
from conftest import REPO

TOOL = REPO / "tools" / "mutants.py"


@pytest.mark.slow
def test_every_mutant_is_killed_by_a_test():
    proc = subprocess.run([sys.executable, str(TOOL)], capture_output=True, text=True, timeout=3600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.count("killed") == 6
