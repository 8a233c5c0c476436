"""The documentation site builds offline with warnings as errors and shows what it promises."""

import re
import subprocess
import sys

import pytest
from support import REPO

pytest.importorskip("sphinx")
pytest.importorskip("myst_nb")
pytest.importorskip("numpydoc")

ROOT = REPO


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("docs")
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
                           str(ROOT / "docs"), str(out)], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-4000:]
    return out


def test_the_site_builds_without_warnings_and_holds_every_page(site):
    for page in ("index", "overview", "studies", "extending", "reference/files", "reference/api"):
        assert (site / f"{page}.html").is_file(), page
    notebooks = sorted(p.stem for p in (ROOT / "notebooks").glob("*.ipynb"))
    assert notebooks and all((site / "notebooks" / f"{name}.html").is_file() for name in notebooks)


def test_the_notebook_pages_show_their_figures(site):
    for page in sorted((site / "notebooks").glob("*.html")):
        html = page.read_text(encoding="utf-8")
        assert len(re.findall(r"<img ", html)) >= 1 or "<video" in html, f"{page.name} shows no figure"
    for name in ("02_tracking", "03_rss6_heave"):  # the animations, inline
        assert "<video" in (site / "notebooks" / f"{name}.html").read_text(encoding="utf-8"), name


def test_the_committed_file_reference_is_what_the_schemas_give():
    """docs/reference/files.md is in the repository (a reader needs no build); a changed schema makes it stale."""
    from srspm_ctrl.file_reference import render

    page = ROOT / "docs" / "reference" / "files.md"
    assert page.read_text(encoding="utf-8") == render(), "stale: run python tools/file_reference.py"
    text = page.read_text(encoding="utf-8")
    for key in ("`max_wall_s`", "`controller.natural_frequency`", "`health.effort_factor`", "`grid`"):
        assert key in text, key


def test_the_file_reference_is_generated_from_the_schemas(site):
    from srspm_ctrl.control.mpc import MPCSettings

    html = (site / "reference" / "files.html").read_text(encoding="utf-8")
    for key in ("controller.kp", "controller.horizon", "trajectory.radius", "plant.noise_std", "random.samples",
                "limits.actuator"):
        assert key in html, key
    assert MPCSettings.schema()["horizon"].doc.split(" ")[0] in html


def test_the_api_reference_comes_from_the_docstrings(site):
    html = (site / "reference" / "api.html").read_text(encoding="utf-8")
    for name in ("srspm_ctrl.dynamics.model.Model", "srspm_ctrl.control.mpc.MPC", "srspm_ctrl.studies.sweep.run_sweep",
                 "srspm_ctrl.viz.viewer.write_viewer"):
        assert f'id="{name}"' in html, name


def test_the_plugin_contract_lists_every_function_and_inherited_setting():
    """docs/extending.md's tables cannot drift: every name of task_functions and every PoseFeedback setting."""
    import srspm_ctrl as sc
    from srspm_ctrl.control import PoseFeedbackSettings

    text = (ROOT / "docs" / "extending.md").read_text(encoding="utf-8")
    documented = set(re.findall(r"^\| `(\w+)` \| `\(", text, flags=re.M))
    assert documented == set(sc.load_model("srspm").task_functions)
    settings = set(re.findall(r"^\| `(\w+)` \| [^`|]*\| ", text, flags=re.M)) - documented
    assert {f.name for f in __import__("dataclasses").fields(PoseFeedbackSettings)} <= settings


def test_markdown_outputs_of_the_notebooks_render_as_tables(site):
    html = (site / "notebooks" / "06_mpc.html").read_text(encoding="utf-8")
    assert html.count("<table") >= 2 and "<p>| " not in html  # the comparison tables, not a paragraph of pipes
