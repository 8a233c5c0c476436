"""Closed-loop estimators: the identified model simulated in the loop that made the log.

A log taken in closed loop carries the positions' noise twice: in the regressor (through the filtered rates
and accelerations) and in the efforts (the controller answers the noise it measures), so least squares is
biased even where the noise's own contribution to the normal matrix is removed. Both estimators here run the
same loop again (the same reference, the same controller with its own model, no noise) with the current
estimate as its plant, and take the regressor ``Z`` of that simulated motion, which follows the reference as
the measured one ``Y`` does but carries none of the noise:

- **IDIM-IV**, the inverse-dynamics identification model with instrumental variables (Janot, Vandanjon and
  Gautier, "A generic instrumental variable approach for industrial robot identification", IEEE TCST 22(1),
  2014): ``Z`` as instruments, ``beta = (Z'W Y)^-1 Z'W tau``;
- **DIDIM**, the direct and inverse dynamic identification model (Gautier, Janot and Vandanjon, "A new
  closed-loop output error method for parameter identification of robot dynamics", IEEE TCST 21(2), 2013):
  the measured efforts against the simulated loop's, an output error minimised by Gauss-Newton whose
  Jacobian is the inverse-dynamics regressor along the simulated motion, so each step is
  ``beta = (Z'W Z)^-1 Z'W tau`` (the simulated efforts are ``Z beta`` exactly: the plant obeys its own
  inverse dynamics).

Each estimate is made physical, simulated again, and the steps repeated until the predicted efforts stop
moving (``IV_TOLERANCE``, at most ``IV_ITERATIONS`` simulations). Their covariance is the sandwich of their
own normal equations with Newey-West over the samples.

What the simulations need is the scenario the log was taken with (its trajectory, controller and initial
offset): the ``scenario`` setting, or a run folder's own ``scenario_file``.
"""

import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import LogError, SrspmError

__all__ = ["CLOSED_LOOP_ESTIMATORS", "IV_ITERATIONS", "IV_TOLERANCE", "Instrumented", "closed_loop_estimate",
           "scenario_of"]


CLOSED_LOOP_ESTIMATORS = ("idim_iv", "didim")
"""The estimators that simulate the log's loop (module docstring)."""

IV_ITERATIONS = 6
"""Simulations at most (each one of the whole log's duration)."""

IV_TOLERANCE = 1e-4
"""Converged when an iteration moves the predicted efforts by less than this fraction of their RMS."""


@dataclass
class Instrumented:
    """A closed-loop estimate (:func:`closed_loop_estimate`).

    Attributes
    ----------
    beta : (r,) ndarray
        The base parameters.
    std : (r,) ndarray
        Their standard deviations (the sandwich of the estimator's normal equations, Newey-West over the samples).
    parameters : (n_p,) ndarray
        The physically consistent standard parameters of the last iteration (the plant simulated next).
    changes : list of float
        Per iteration, how far it moved the predicted efforts (fraction of their RMS).
    converged : bool
    simulation_s : float
        Wall time of the simulations [s].
    """

    beta: np.ndarray
    std: np.ndarray
    parameters: np.ndarray
    changes: list = field(default_factory=list)
    converged: bool = False
    simulation_s: float = 0.0

    def report(self, scenario):
        return {"scenario": scenario, "iterations": len(self.changes), "converged": self.converged,
                "changes": [float(c) for c in self.changes], "tolerance": IV_TOLERANCE,
                "simulation_s": float(self.simulation_s)}


def scenario_of(log, given):
    """The scenario a log was taken with: ``given`` (a name or path), else a run folder's ``scenario_file``.

    Raises
    ------
    LogError
        Neither: IDIM-IV needs the loop that made the log.
    """
    if given is not None:
        return given
    import json

    summary = Path(log.source) / "summary.json" if log.kind == "run" else None
    if summary is not None and summary.is_file():
        file = json.loads(summary.read_text()).get("scenario_file")
        if file and Path(file).is_file():
            return file
    raise LogError("the idim_iv and didim estimators simulate the loop that made the log: give the scenario it was "
                   "taken with (scenario=..., --scenario FILE)", file=log.source)


def _simulated_positions(scenario, spec, t, source):
    """The positions (N, m) of ``scenario`` run noise-free with ``spec`` as its plant, at the log's times ``t``."""
    import yaml

    from ..scenarios.base import load_scenario, run_scenario

    base = load_scenario(scenario)
    with tempfile.TemporaryDirectory(prefix="srspm_iv_") as folder:
        plant = Path(folder) / "plant.yaml"
        plant.write_text(yaml.safe_dump(spec.to_dict(), sort_keys=False))
        changes = {"plant.model": str(plant), "plant.model_overrides": None, "plant.noise_std": 0.0,
                   "sensors": None, "outputs.plots": False}
        run = run_scenario(base.with_changes({k: v for k, v in changes.items()
                                              if k.split(".")[0] in base.data or v is not None}), progress=False)
    if not run.completed:
        raise SrspmError(f"the identified model, simulated in {scenario}'s loop, did not complete ({run.message}): "
                         "no instruments; try estimator wls")
    sim_t, theta = np.asarray(run.t, dtype=float), np.asarray(run.series["theta"], dtype=float)
    if t[-1] > sim_t[-1] + 1e-9:
        raise LogError(f"the log lasts {t[-1]:.4g} s, the scenario {scenario} {sim_t[-1]:.4g} s: is it the scenario "
                       "the log was taken with?", file=source, column="t")
    return np.column_stack([np.interp(t, sim_t, theta[:, i]) for i in range(theta.shape[1])])


def closed_loop_estimate(estimator, scenario, log, model, prepared, rows, weights, sample, lags, start, consistent,
                         spec_of, first, progress=None):
    """The IDIM-IV or DIDIM estimate of a log's base parameters (module docstring).

    Parameters
    ----------
    estimator : {"idim_iv", "didim"}
    scenario : str or Path
        The scenario the log was taken with.
    log : Log
    model : Model
    prepared : Prepared
        The log as prepared for the fit (its cutoff and band reused for the simulated positions).
    rows : callable
        ``rows(prepared)`` -> the fitted rows of the base regressor of a preparation (rows, r) (the same
        rows and columns, the Stribeck columns included, as the fit's).
    weights : (rows,) ndarray
        The fit's row weights.
    sample : (rows,) int ndarray
        Each fitted row's sample (for the covariance).
    lags : int
        The covariance's bandwidth.
    start : (n_p,) ndarray
        Physically consistent standard parameters to simulate first.
    consistent : callable
        ``consistent(beta)`` -> physically consistent standard parameters keeping ``beta``.
    spec_of : callable
        ``spec_of(parameters)`` -> the ModelSpec of those parameters (the plant simulated).
    first : (r,) ndarray
        The base parameters ``start`` keeps (the least squares'): the first iteration's change is from them.
    progress : callable, optional

    Returns
    -------
    Instrumented
    """
    from .filtering import prepare
    from .least_squares import _sandwich
    from .logs import Log

    if estimator not in CLOSED_LOOP_ESTIMATORS:
        raise ValueError(f"estimator {estimator!r}: expected one of {CLOSED_LOOP_ESTIMATORS}")
    name = {"idim_iv": "IDIM-IV", "didim": "DIDIM"}[estimator]
    say = progress or (lambda line: None)
    y, tau = rows(prepared)
    x, target = y * weights[:, None], tau * weights
    scale = float(np.sqrt(np.mean(target ** 2))) or 1.0
    parameters, previous, changes, simulated = start, x @ first, [], 0.0
    beta = None
    for iteration in range(IV_ITERATIONS):
        began = time.perf_counter()
        theta = _simulated_positions(scenario, spec_of(parameters), log.t, log.source)
        simulated += time.perf_counter() - began
        again = prepare(Log(log.t, theta, effort=log.effort, current=log.current, source=log.source,
                            kind=log.kind, model=log.model), model, prepared.cutoff_hz, prepared.band_hz)
        z = rows(again)[0] * weights[:, None]
        # the regressor the estimate answers to: the measured one (instruments) or the simulated one (output error)
        answers = x if estimator == "idim_iv" else z
        beta = np.linalg.lstsq(z.T @ answers, z.T @ target, rcond=None)[0]
        predicted = answers @ beta
        change = float(np.sqrt(np.mean((predicted - previous) ** 2)) / scale)
        changes.append(change)
        say(f"{name} iteration {iteration + 1}: the predicted efforts moved {change:.3g} of their RMS "
            f"(simulation {time.perf_counter() - began:.1f} s)")
        previous = predicted
        parameters = consistent(beta)
        if change < IV_TOLERANCE:
            break
    residual = target - answers @ beta
    samples, index = np.unique(sample, return_inverse=True)
    scores = np.zeros((len(samples), z.shape[1]))
    np.add.at(scores, index, z * residual[:, None])
    bread = np.linalg.pinv(z.T @ answers)
    std = np.sqrt(np.maximum(np.diag(_sandwich(bread, scores, lags)), 0.0))
    return Instrumented(beta, std, parameters, changes, bool(changes[-1] < IV_TOLERANCE), simulated)
