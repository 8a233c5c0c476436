"""The mutation check (tools/mutants.py): each deliberate defect is caught by a test of the default suite.

Slow (each mutant recompiles the code it changes and runs its tests): ``python -m pytest -m slow``; ``.ci/run``
runs the tool itself after the suite.
"""

import json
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


def _mutation_score():
    import importlib.util

    spec = importlib.util.spec_from_file_location("mutation_score", REPO / "tools" / "mutation_score.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.smoke
def test_the_mutation_score_makes_single_edits_that_still_parse():
    import ast

    tool = _mutation_score()
    path = REPO / "srspm_ctrl" / "simulation" / "sensors.py"
    mutants = tool._Mutants(path)
    assert len(mutants.mutations) > 20
    source_lines = mutants.source.splitlines()
    for k in range(0, len(mutants.mutations), 7):
        line, mutated, diff = mutants.render(k)
        ast.parse(mutated)  # a mutant is still Python
        changed = [a != b for a, b in zip(source_lines, mutated.splitlines())]
        assert mutated != mutants.source and 1 <= sum(changed) <= 3 and source_lines[line - 1] != \
            mutated.splitlines()[line - 1], diff
    # every package it scores names sources and tests that exist (a test may be one node of a file)
    for sources, tests in tool.PACKAGES.values():
        assert all((REPO / s.partition("::")[0]).exists() for s in sources + tests)


@pytest.mark.slow
def test_the_mutation_score_of_a_sampled_package_runs_end_to_end(tmp_path):
    # scoring the planning package on a sample of its mutants runs end to end and writes its report
    out = tmp_path / "score.json"
    proc = subprocess.run([sys.executable, str(REPO / "tools" / "mutation_score.py"), "planning", "--sample", "3",
                           "--json", str(out)], capture_output=True, text=True, timeout=3600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    import json

    report = json.loads(out.read_text())["planning"]
    assert report["sampled"] == 3 and report["sample"] and 0 <= report["killed_or_equivalent"] <= 3


@pytest.mark.smoke
def test_every_mutant_recorded_as_equivalent_names_a_line_its_file_still_has():
    """tools/mutation_equivalent.json's entries are ``file:line: - old / + new``: the old text is still a line of
    the file (at any place: the score matches an entry by file and edit), and each says why it is equivalent."""
    recorded = json.loads((REPO / "tools" / "mutation_equivalent.json").read_text())
    assert recorded
    for key, why in recorded.items():
        rel, _, rest = key.partition(":")
        edit = rest.partition(": ")[2]
        olds = [part.removeprefix("- ").strip() for part in edit.partition(" / + ")[0].split(" / - ")]
        lines = [line.strip() for line in (REPO / rel).read_text().splitlines()]
        assert all(old in lines for old in olds), f"{key}: no such line in {rel} any more"  # an edit over lines too
        assert len(why) > 30, key
