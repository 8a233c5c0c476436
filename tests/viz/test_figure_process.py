"""The figure process: the same figures, byte for byte, as drawn in this process; its failures draw them here.

Each case runs in a fresh interpreter: a process with other threads (a test session's) never forks one.
"""

import json
import os
import pickle
import subprocess
import sys

import numpy as np
import pytest

import srspm_ctrl as sc
from support import REPO

forks = pytest.mark.skipif(not hasattr(os, "fork") or (os.cpu_count() or 1) < 2, reason="needs fork and two cores")

_CASES = r"""
import dataclasses, json, os, sys
from pathlib import Path
import srspm_ctrl as sc
from srspm_ctrl.viz.figure_process import FigureProcess

out = Path(sys.argv[1])
run = sc.run_scenario("circle_electric", progress=False)  # its figures include the drives: they read the plant


def pictures(folder):
    return {p.name: p.read_bytes().hex() for p in sorted(folder.iterdir()) if p.suffix == ".png"}


report = {}
for name in ("here", "there", "unsendable", "dead"):
    (out / name).mkdir()
report["here"] = [p.name for p in run.plot(out / "here")]
with FigureProcess() as figures:
    report["forked"] = figures.forked
    report["there"] = [p.name for p in figures.plot(run, out / "there")]
    report["still_forked"] = figures.forked
report["same_bytes"] = pictures(out / "here") == pictures(out / "there")
with FigureProcess() as figures:
    unsendable = dataclasses.replace(run, meta={**run.meta, "handle": lambda: None})
    report["unsendable"] = [p.name for p in figures.plot(unsendable, out / "unsendable")]
    report["closed_after_unsendable"] = not figures.forked
figures = FigureProcess()
os.kill(figures._pid, 9)
report["dead"] = [p.name for p in figures.plot(run, out / "dead")]
report["closed_after_dead"] = not figures.forked
figures.close()
print(json.dumps(report))
"""


@forks
def test_the_figure_process_draws_what_this_process_draws_and_falls_back_here(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(REPO))
    done = subprocess.run([sys.executable, "-c", _CASES, str(tmp_path)], env=env, capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["forked"] and report["still_forked"]  # it drew them: no fallback
    assert report["there"] == report["here"] and "drives.png" in report["there"]  # the plant rebuilt from its spec
    assert report["same_bytes"]
    # a result that cannot be pickled, and a child that died: this process draws them, and no child is left
    assert report["unsendable"] == report["here"] and report["closed_after_unsendable"]
    assert report["dead"] == report["here"] and report["closed_after_dead"]


def test_a_model_pickles_by_its_spec():
    model = sc.load_model("srspm_electric")
    again = pickle.loads(pickle.dumps(model))
    assert again.spec == model.spec and again.spec.digest() == model.spec.digest()
    x, xd, tau = np.array(model.mechanism.home), np.full(6, 0.1), np.full(6, 50.0)
    assert np.array_equal(again.forward_dynamics(x, xd, tau), model.forward_dynamics(x, xd, tau))
    parametric = sc.load_model("rss6", parameters=["platform.mass"])
    assert pickle.loads(pickle.dumps(parametric)).parameter_keys == parametric.parameter_keys
