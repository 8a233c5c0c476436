"""Plug-ins: the how-to package of docs/extending.md built outside srspm_ctrl and run through the CLI.

The package is written from the document's code blocks, "installed" as a distribution with entry
points (a ``.dist-info`` folder on ``PYTHONPATH``, which is what ``pip install`` leaves), and driven
by ``srspm-ctrl`` in a subprocess: nothing in ``srspm_ctrl`` is edited or patched.
"""

import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl import plugins
from srspm_ctrl.errors import PluginError
from support import REPO

DOC = REPO / "docs" / "extending.md"


def doc_files():
    """``{relative path: text}`` of the code blocks of docs/extending.md that start with ``# file: PATH``."""
    blocks = re.findall(r"```(?:python|yaml|toml)\n# file: (\S+)\n(.*?)```", DOC.read_text(), flags=re.S)
    return {path: text for path, text in blocks}


def entry_points_txt(pyproject):
    """The ``entry_points.txt`` a wheel would carry for the toml's entry-point tables."""
    out = []
    for group, body in re.findall(r'\[project\.entry-points\."([^"]+)"\]\n(.*?)(?=\n\[|\Z)', pyproject, flags=re.S):
        out.append(f"[{group}]")
        out += [line.replace('"', "").replace(" = ", " = ") for line in body.strip().splitlines()]
    return "\n".join(out) + "\n"


@pytest.fixture(scope="module")
def plugin_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("plugin_pkg")
    files = doc_files()
    assert {"my_plugins/pus_inclined.py", "my_plugins/feedforward_pd.py", "my_plugins/figure_eight.py",
            "pus_tilted.yaml", "tilted_fall.yaml", "tilted_eight.yaml", "pyproject.toml"} <= set(files)
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    (root / "my_plugins" / "__init__.py").write_text("")
    info = root / "my_plugins-0.1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: my-plugins\nVersion: 0.1.0\n")
    (info / "entry_points.txt").write_text(entry_points_txt(files["pyproject.toml"]))
    return root


def cli(plugin_dir, *args):
    env = dict(os.environ, PYTHONPATH=str(plugin_dir) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable, "-m", "srspm_ctrl.cli", *args], cwd=plugin_dir, env=env,
                          capture_output=True, text=True, timeout=600)


def test_installed_plugins_are_seen_by_list_validate_and_run(plugin_dir):
    listing = cli(plugin_dir, "list")
    assert listing.returncode == 0, listing.stderr
    for name in ("pus_inclined", "feedforward_pd", "figure_eight"):
        assert name in listing.stdout
    checked = cli(plugin_dir, "validate", "pus_tilted.yaml", "tilted_fall.yaml", "tilted_eight.yaml")
    assert checked.returncode == 0, checked.stderr
    assert checked.stdout.count("valid") == 3
    info = cli(plugin_dir, "info", "pus_tilted.yaml")
    assert info.returncode == 0 and json.loads(info.stdout)["mechanism"] == "pus_inclined"
    run = cli(plugin_dir, "run", "tilted_fall.yaml", "tilted_eight.yaml", "--out", "out", "--quiet", "--no-plots")
    assert run.returncode == 0, run.stderr
    fall = json.loads((plugin_dir / "out" / "tilted_fall" / "summary.json").read_text())
    eight = json.loads((plugin_dir / "out" / "tilted_eight" / "summary.json").read_text())
    # the engine's promises hold for a mechanism it has never seen: closures at round-off, energy kept
    assert fall["status"] == "completed" and fall["e1_max"] < 1e-13 and fall["energy_drift_pct"] < 1e-8
    assert eight["status"] == "completed" and eight["controller_type"] == "feedforward_pd"
    assert eight["max_error_after_settle_m"] < 3e-5  # measured 8.8e-6 (a PD with feedforward, stiffness 1e5 N/m)
    assert eight["trajectory"] == "figure_eight"


def test_a_bad_value_in_a_plugin_file_is_refused_by_name(plugin_dir):
    bad = plugin_dir / "bad_tilt.yaml"
    bad.write_text((plugin_dir / "pus_tilted.yaml").read_text().replace("rail_tilt: 0.3", "rail_tilt: 2.0"))
    checked = cli(plugin_dir, "validate", "bad_tilt.yaml")
    assert checked.returncode == 2 and "rail_tilt" in checked.stderr and "Traceback" not in checked.stderr
    assert len(checked.stderr.strip().splitlines()) == 1


def test_registration_in_process_and_its_errors(plugin_dir, monkeypatch):
    monkeypatch.syspath_prepend(str(plugin_dir))
    from my_plugins import feedforward_pd, figure_eight

    name = "figure_eight_inproc"
    sc.register_trajectory(name, figure_eight.FIGURE_EIGHT)
    try:
        assert name in plugins.trajectories.names()
        with pytest.raises(PluginError, match="already registered"):
            sc.register_trajectory(name, feedforward_pd.FeedforwardPD)
    finally:
        plugins.trajectories.unregister(name)
    assert name not in plugins.trajectories.names()
    with pytest.raises(PluginError, match="registered at run time"):
        plugins.trajectories.unregister("circle")  # a built-in stays
    with pytest.raises(PluginError, match="lacks"):
        sc.register_controller("not_a_controller", object())
    with pytest.raises(KeyError, match="known"):
        plugins.controllers.get("no_such_controller")
    # a registered controller runs through the same closed loop as the built-ins
    from srspm_ctrl.simulation.closed_loop import simulate_tracking
    from srspm_ctrl.trajectories import circle

    model = sc.load_model("srspm")
    ctrl = feedforward_pd.FeedforwardPD(stiffness=2e5, damping_coefficient=4e3).setup(model, circle())
    r = simulate_tracking(ctrl, model, circle()(0.0)[0], duration=0.3)
    assert r.completed and r.summary["compiled_loop"] and np.isfinite(r.summary["max_error_m"])


def test_broken_plugin_module_is_named(monkeypatch):
    monkeypatch.setenv("SRSPM_CTRL_PLUGINS", "no_such_module_for_srspm")
    monkeypatch.setattr(plugins, "_loaded_modules", set())
    with pytest.raises(PluginError, match="no_such_module_for_srspm"):
        plugins.load_plugin_modules()
