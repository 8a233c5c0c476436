"""The figure process: the same figures, byte for byte, as drawn in this process; its failures draw them here."""

import os
import pickle

import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.viz.figure_process import FigureProcess

forks = pytest.mark.skipif(not hasattr(os, "fork") or (os.cpu_count() or 1) < 2, reason="needs fork and two cores")


@pytest.fixture(scope="module")
def electric_run():
    """A short tracking run of an electric machine: its figures include the drives, which read the plant model."""
    return sc.run_scenario("circle_electric", progress=False)


def _pictures(folder):
    return {path.name: path.read_bytes() for path in sorted(folder.iterdir()) if path.suffix == ".png"}


@forks
def test_the_figure_process_draws_what_this_process_draws(electric_run, tmp_path):
    here, there = tmp_path / "here", tmp_path / "there"
    here.mkdir()
    there.mkdir()
    drawn_here = electric_run.plot(here)
    with FigureProcess() as figures:
        assert figures.forked
        drawn_there = figures.plot(electric_run, there)
        assert figures.forked  # it drew them: no fallback
    assert [p.name for p in drawn_there] == [p.name for p in drawn_here]
    assert "drives.png" in _pictures(there)  # the drive figure read the plant model, rebuilt from its spec
    assert _pictures(there) == _pictures(here)


@forks
def test_a_result_that_cannot_be_sent_is_drawn_here(electric_run, tmp_path):
    import dataclasses

    unpicklable = dataclasses.replace(electric_run, meta={**electric_run.meta, "handle": lambda: None})
    with FigureProcess() as figures:
        drawn = figures.plot(unpicklable, tmp_path)
        assert not figures.forked  # the child is closed; this process drew them
    assert {p.name for p in drawn} >= {"path.png", "error.png", "efforts.png", "drives.png"}


@forks
def test_a_child_that_died_leaves_its_figures_to_this_process(electric_run, tmp_path):
    figures = FigureProcess()
    os.kill(figures._pid, 9)
    try:
        drawn = figures.plot(electric_run, tmp_path)
    finally:
        figures.close()
    assert {p.name for p in drawn} >= {"path.png", "error.png", "efforts.png"}


def test_a_model_pickles_by_its_spec():
    model = sc.load_model("srspm_electric")
    again = pickle.loads(pickle.dumps(model))
    assert again.spec == model.spec and again.spec.digest() == model.spec.digest()
    x, xd, tau = np.array(model.mechanism.home), np.full(6, 0.1), np.full(6, 50.0)
    assert np.array_equal(again.forward_dynamics(x, xd, tau), model.forward_dynamics(x, xd, tau))
    parametric = sc.load_model("rss6", parameters=["platform.mass"])
    assert pickle.loads(pickle.dumps(parametric)).parameter_keys == parametric.parameter_keys
