"""Finished runs read back from their folders (``summary.json``, ``result.npz``) with the model they ran on."""

import json
from pathlib import Path

import numpy as np

from ..dynamics.model import load_model
from ..errors import OutputError, SpecError, short
from ..simulation.results import SimulationResult
from .base import load_scenario

__all__ = ["load_run", "run_model"]


def run_model(summary, *, file=None):
    """The simulated manipulator of a finished run, from its summary.

    A tracking run records its plant (``plant_model`` and every override applied, in order); other
    runs are rebuilt from their scenario file when it still exists, else from the model's name.

    Raises
    ------
    SpecError
        Neither can be found.
    """
    name = summary.get("plant_model") or summary.get("model")
    scenario = summary.get("scenario_file")
    if "plant_overrides" not in summary and scenario and Path(scenario).is_file():
        spec = load_scenario(scenario)
        return load_model(spec.parts.get("plant_spec") or spec.parts["model_spec"])
    if not name:
        raise SpecError("the summary names no model", file=file, key="model")
    try:
        model = load_model(name)
    except SpecError:
        if scenario and Path(scenario).is_file():  # a model file of the user's: through the scenario that named it
            spec = load_scenario(scenario)
            return load_model(spec.parts.get("plant_spec") or spec.parts["model_spec"])
        raise SpecError(f"cannot find the run's model {short(name)} (nor its scenario file)", file=file,
                        key="model") from None
    for override in summary.get("plant_overrides") or []:
        model = load_model(model.spec.with_overrides(json.loads(override)))
    return model


def load_run(folder):
    """A finished run from its folder (``summary.json`` and ``result.npz``), with its model.

    Raises
    ------
    OutputError
        The folder holds no run (or an unreadable one).
    """
    folder = Path(folder)
    summary_path, npz_path = folder / "summary.json", folder / "result.npz"
    if not summary_path.is_file() or not npz_path.is_file():
        raise OutputError("not a run folder: it needs summary.json and result.npz (srspm-ctrl run writes them)",
                          path=folder)
    try:
        summary = json.loads(summary_path.read_text(encoding="utf-8"))
        with np.load(npz_path) as data:
            series = {k: data[k] for k in data.files}
    except (OSError, ValueError) as exc:
        raise OutputError(f"cannot read the run: {short(str(exc), 160)}", path=folder) from None
    t = series.pop("t", None)
    if t is None or "x" not in series and "q_e" not in series:
        raise OutputError("result.npz holds no t and x series to draw", path=folder)
    model = run_model(summary, file=summary_path)
    return SimulationResult(summary.get("kind", "tracking"), t, series, summary, status=summary.get("status", ""),
                            message=summary.get("message", ""), meta={"model": model, "plant": model})
