"""A closed loop's watch on itself (:class:`LoopHealth`) and the verdict on its stability after it ran.

Efforts that leave every physical scale, an error growing by orders of magnitude, an integrator that
needs thousands of steps a period, the wall clock: each stops a run as unstable, with its numbers.
After a run, :func:`stability_growth_rate` fits the error's growth and :func:`stability_verdict`
reconciles it with the sampled loop's linearised prediction.
"""

import copy
import functools
import time

import casadi as ca
import numpy as np

from ..build.codegen import build_seconds
from ..errors import InstabilityError, WallTimeError

__all__ = ["LoopHealth", "stability_growth_rate", "stability_verdict"]


_ERROR_FLOOR = 0.01  # m: the error growth is measured from at least 1 cm (a start on the reference has none)
_EFFORT_FLOOR = 1.0  # N or N m: the effort bound's statics are at least this (a weightless model has a bound too)


class LoopHealth:
    """A closed loop's watch on itself: efforts, error growth, integration work and the wall clock.

    A loop that has gone unstable shows it long before it ends: its efforts leave every physical
    scale, its error grows by orders of magnitude, or its plant needs thousands of integration
    steps per control period (and the run grinds). Each check raises the named error that stops
    the run as failed, keeping what it computed, with the cause in words.

    Parameters
    ----------
    settings : ClosedLoopSettings
    model : Model
        The plant (its statics at home set the effort scale).
    parameters : (n_params,) array
        The plant's runtime parameters (empty for a numeric model).
    error0 : float
        Position error at the start [m].
    wall0 : float
        ``time.perf_counter()`` at the start of the run. The wall-clock budget counts from it, less the time
        spent compiling libraries on first use meanwhile (:func:`~srspm_ctrl.build.codegen.build_seconds`),
        which is build time, not the loop's.
    """

    def __init__(self, settings, model, parameters, error0, wall0):
        self._model, self._parameters = model, np.asarray(parameters, float)
        self._statics = None
        self.unit = model.mechanism.actuator_unit
        self.error0 = float(error0)
        self.error_bound = settings.error_growth * max(self.error0, _ERROR_FLOOR)
        self.settings = settings
        self.deadline = wall0 + settings.max_wall_s
        self._built0 = build_seconds()
        self.peak_effort = 0.0

    @property
    def statics(self):
        """The largest effort that holds the plant still at its home pose [N or N m] (built on first use)."""
        if self._statics is None:
            self._statics = float(np.max(np.abs(_statics_at_home(self._model)(self._parameters))))
        return self._statics

    @property
    def effort_bound(self):
        """``effort_factor`` times the statics at home, at least ``effort_factor`` times 1 N (or N m)."""
        return self.settings.effort_factor * max(self.statics, _EFFORT_FLOOR)

    def check(self, t, tau, error):
        """Check recorded samples: times (k,), efforts (k, n_actuators), position errors (k,)."""
        if not len(t):
            return
        peaks = np.max(np.abs(tau), axis=1)
        self.peak_effort = max(self.peak_effort, float(np.max(peaks)))
        # below effort_factor x 1 N no bound can be crossed: the statics are not even built (a sane run's case)
        over_floor = self.peak_effort > self.settings.effort_factor * _EFFORT_FLOOR
        bad_effort = np.flatnonzero(peaks > self.effort_bound) if over_floor else np.zeros(0, dtype=int)
        bad_error = np.flatnonzero(error > self.error_bound)
        first = min([b[0] for b in (bad_effort, bad_error) if b.size], default=None)
        if first is None:
            return
        cause = "effort" if bad_effort.size and bad_effort[0] == first else "error"
        what = (f"efforts reached {peaks[first]:.3g} {self.unit}, more than {self.settings.effort_factor:g} times "
                f"the largest static effort at home ({self.statics:.3g} {self.unit})") if cause == "effort" else \
            f"efforts reached {peaks[first]:.3g} {self.unit}"
        raise InstabilityError(f"closed loop unstable: error grew from {self.error0:.2g} m to {error[first]:.2g} m "
                               f"in {t[first]:.3g} s; {what}", time=float(t[first]), cause=cause)

    def check_steps(self, t, steps):
        """A Python-integrated control period that needed ``steps`` (accepted and rejected) integration steps."""
        if steps >= self.settings.max_steps_per_period:
            raise InstabilityError(f"closed loop unstable or too stiff for its control rate: the plant needed more "
                                   f"than {self.settings.max_steps_per_period} integration steps in the control "
                                   f"period at t = {t:.4g} s (efforts reached {self.peak_effort:.3g} {self.unit})",
                                   time=float(t), cause="steps")

    def check_wall(self, t):
        if time.perf_counter() - (build_seconds() - self._built0) > self.deadline:
            raise WallTimeError(f"stopped after max_wall_s = {self.settings.max_wall_s:g} s of wall time, at "
                                f"t = {t:.4g} s of {self.settings.duration:g} s", time=float(t),
                                budget=self.settings.max_wall_s)

    def period_integrator(self, integrator):
        """A copy of ``integrator`` that gives up after the step budget of one control period."""
        capped = copy.copy(integrator)
        capped.max_steps = min(integrator.max_steps, self.settings.max_steps_per_period)
        return capped


@functools.lru_cache(maxsize=32)
def _statics_at_home(model):
    """``p -> tau`` holding the model still at its home pose, for any values of its runtime parameters."""
    x = ca.SX.sym("x", model.n_task)
    zero = ca.DM.zeros(model.n_task)
    params = model.parameters if model.parameter_keys else ca.SX.sym("p", 0)
    statics = ca.Function("statics", [x, params], [model.task_functions["inverse_dynamics"](x, zero, zero)])
    home = model.mechanism.home
    return lambda values: np.asarray(statics(home, values), dtype=float).ravel()


def stability_growth_rate(t, error, windows=8):
    """The error envelope's growth rate [1/s]: the slope of log(max error per window) against time.

    Negative for a loop whose error decays, about zero for a steady tracking error, positive for one
    that grows. None for fewer than three windows with samples.

    Parameters
    ----------
    t : (N,) array
        Sample times [s].
    error : (N,) array
        Position error [m].
    """
    t, error = np.asarray(t, float), np.asarray(error, float)
    if len(t) < 3 or not t[-1] > t[0]:
        return None
    edges = np.linspace(t[0], t[-1], windows + 1)
    centres, peaks = [], []
    for lo, hi in zip(edges[:-1], edges[1:]):
        inside = (t >= lo) & (t <= hi)
        if inside.any() and np.all(np.isfinite(error[inside])):
            centres.append((lo + hi) / 2)
            peaks.append(np.log(max(float(np.max(error[inside])), 1e-15)))
    if len(centres) < 3:
        return None
    return float(np.polyfit(centres, peaks, 1)[0])


def stability_verdict(summary, failure, initial_error):
    """One verdict on a run's stability, with its evidence beside it (summary keys ``stability_verdict`` and
    ``stability_evidence``).

    The run decides, the linearised prediction informs: ``unstable`` when the loop's health stopped it as
    unstable, or when its position error ends above both its start and 1 cm while its envelope
    grows; ``stable`` when the error ends within its start (or the floor); ``undecided`` otherwise (a run cut
    short by something else, or no samples). A positive ``stability_growth_rate`` beside a bounded error is a
    steady tracking error settling from a smaller one, not a divergence; ``predicted_stable`` is the sampled
    loop linearised about the reference with the controller's own model, exact only where the plant is.
    """
    growth, final = summary.get("stability_growth_rate"), summary.get("final_error_m")
    bound = max(initial_error or 0.0, _ERROR_FLOOR)
    if isinstance(failure, InstabilityError):
        verdict = "unstable"
    elif final is None or (failure is not None and not isinstance(failure, InstabilityError)):
        verdict = "undecided"
    elif final <= bound:
        verdict = "stable"
    else:
        verdict = "unstable" if growth is not None and growth > 0 else "undecided"
    parts = []
    if final is not None:
        parts.append(f"the position error ends at {final:.3g} m (it started at {initial_error or 0.0:.3g} m; bounded "
                     f"means within {bound:.3g} m)")
    if growth is not None:
        parts.append(f"its envelope's growth rate is {growth:+.3g}/s" + (
            " (from a smaller error to a steady tracking error, not a divergence)"
            if growth > 0 and verdict == "stable" else ""))
    if summary.get("predicted_stable") is not None:
        parts.append(f"the linearised sampled loop predicts {'stable' if summary['predicted_stable'] else 'unstable'} "
                     f"(spectral radius {summary['predicted_spectral_radius']:.4g}; exact model, no delay)")
    if failure is not None:
        parts.append(f"the run stopped: {type(failure).__name__}")
    return {"stability_verdict": verdict, "stability_evidence": "; ".join(parts)}
