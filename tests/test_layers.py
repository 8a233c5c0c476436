"""The house's layers: every import (module- or function-level) of a package goes down the stack, never up.

The order, bottom up, is the one the README's layout shows. A new package takes its place in ``LAYERS``.
"""

import ast

import pytest

from support import REPO

pytestmark = pytest.mark.smoke  # a cross-section of the suite for the inner loop (-m smoke)

PACKAGE = REPO / "srspm_ctrl"
# bottom up; the top-level modules errors.py and plugins.py sit below every package, cli.py above them all
LAYERS = ["core", "spec", "build", "mechanisms", "dynamics", "planning", "cueing", "trajectories", "control", "viz", "simulation",
          "deploy", "analysis", "scenarios", "studies", "identification", "calibration", "testing"]
BOTTOM, TOP = ("errors", "plugins", "_lazy", "notices"), ("cli", "file_reference", "__init__")


def _imports(path):
    """The srspm_ctrl modules ``path`` imports (absolute dotted names), at any depth of the file."""
    module = ".".join(path.relative_to(REPO).with_suffix("").parts)
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            yield target, node.lineno
        elif isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno


def _layer(dotted):
    parts = dotted.split(".")
    if parts[0] != "srspm_ctrl" or len(parts) == 1:
        return None
    name = parts[1].replace("_models", "").replace("_scenarios", "")
    if name in BOTTOM:
        return -1
    if name in TOP:
        return len(LAYERS)
    return LAYERS.index(name) if name in LAYERS else None


def test_every_package_is_placed_in_the_layers():
    packages = {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").is_file() and not p.name.startswith("_")}
    assert packages == set(LAYERS), f"place {sorted(packages - set(LAYERS))} in LAYERS (or drop a stale name)"


def test_imports_only_go_down_the_layers():
    upward = []
    for path in PACKAGE.rglob("*.py"):
        own = _layer(".".join(path.relative_to(REPO).with_suffix("").parts))
        if own is None or path.name == "__init__.py" and path.parent == PACKAGE:
            continue
        for target, line in _imports(path):
            other = _layer(target)
            if other is not None and other > own:
                upward.append(f"{path.relative_to(REPO)}:{line} imports {target}")
    assert not upward, "imports that go up the layers:\n" + "\n".join(upward)


def test_listing_what_is_installed_loads_no_casadi():
    """``srspm-ctrl list`` and ``import srspm_ctrl`` stay light: CasADi, numpy and Dask load on first real use."""
    import subprocess
    import sys

    code = ("import sys, io, contextlib\nimport srspm_ctrl\nfrom srspm_ctrl.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n    assert main(['list']) == 0\n"
            "print(sorted(m for m in ('casadi', 'numpy', 'dask', 'matplotlib') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=REPO)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
    import srspm_ctrl as sc

    assert callable(sc.load_model) and callable(sc.trajectory) and "run_sweep" in dir(sc)
