"""The result of a simulation: time series, a summary, and how the run ended."""

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core.json_values import jsonable
from ..plugins import scenario_kinds

__all__ = ["SimulationResult", "finite_summary", "stop_record", "STATUSES", "RAN_TO_END"]

STATUSES = ("completed", "limits_exceeded", "stopped", "failed")
"""How a run ends: ``completed``; ``limits_exceeded`` (it ran its full length but went beyond a limit of the
machine, the controller or its planned reference: :mod:`~srspm_ctrl.simulation.limits`); ``stopped`` (a stop
the scenario expects, such as an approached singularity or a leg reaching its stroke); ``failed`` (an error
cut the run short)."""

RAN_TO_END = ("completed", "limits_exceeded")
"""The statuses of a run that reached its full duration."""


def stop_record(failure, last_accepted_s, **more):
    """The summary's ``stop`` entry of a run that ended early: one record for every kind of run.

    Parameters
    ----------
    failure : SrspmError
        What stopped the run.
    last_accepted_s : float
        Time of the last sample the run kept [s].
    **more
        Kind-specific entries (a free fall's ``pose_x`` and ``actuators``).

    Returns
    -------
    dict
        ``reason`` (the error's class), ``cause``, ``message``, ``detected_at_s`` (when the error was
        raised, which may lie past ``last_accepted_s``), ``last_accepted_s``, and where the error has
        them ``measure``, ``threshold``, ``residual``, ``limit`` and ``value`` (None otherwise), then ``more``.
    """
    record = {"reason": type(failure).__name__, "cause": getattr(failure, "cause", None), "message": str(failure),
              "detected_at_s": getattr(failure, "time", None), "last_accepted_s": float(last_accepted_s)}
    for key in ("measure", "threshold", "residual", "limit", "value"):
        record[key] = getattr(failure, key, None)
    record.update(more)
    return record


def _non_finite_keys(value, prefix=""):
    """Dotted keys of the non-finite numbers in a nested summary."""
    out = []
    if isinstance(value, dict):
        for k, v in value.items():
            out += _non_finite_keys(v, f"{prefix}.{k}" if prefix else str(k))
    elif isinstance(value, (list, tuple, np.ndarray)):
        arr = np.asarray(value, dtype=object).ravel()
        if any(isinstance(v, (float, np.floating)) and not math.isfinite(v) for v in arr):
            out.append(prefix)
    elif isinstance(value, (float, np.floating)) and not math.isfinite(value):
        out.append(prefix)
    return out


def finite_summary(summary, status, message):
    """A completed run whose summary holds non-finite numbers is a failure that names them.

    Returns
    -------
    summary, status, message
        ``summary["non_finite"]`` lists the keys (they are written as null).
    """
    bad = _non_finite_keys(summary)
    if not bad:
        return summary, status, message
    summary = dict(summary, non_finite=bad)
    if status == "completed":
        status = "failed"
        message = f"non-finite results ({', '.join(bad[:5])}{', ...' if len(bad) > 5 else ''}): the run diverged"
    return summary, status, message


@dataclass
class SimulationResult:
    """Time series and summary of one run.

    Attributes
    ----------
    kind : str
        The scenario kind that draws it: ``free_fall``, ``tracking``, ``inverse_dynamics`` or a plug-in's.
    t : (N,) ndarray
        Sample times [s].
    series : dict of str -> ndarray
        Time series, first axis along ``t`` (e.g. ``x`` (N, 6), ``e1`` (N,)).
    summary : dict
        Scalars for ``summary.json`` (the stable keys of docs/conventions.md and more).
    status : str
        One of :data:`STATUSES`.
    message : str
        Why the run stopped, empty when it completed.
    meta : dict
        Objects the figures need (the model, drawing options); not saved.
    """

    kind: str
    t: np.ndarray
    series: dict
    summary: dict
    status: str = "completed"
    message: str = ""
    meta: dict = field(default_factory=dict)

    @property
    def completed(self):
        """True when the run reached its full duration (status ``completed`` or ``limits_exceeded``)."""
        return self.status in RAN_TO_END

    def __getitem__(self, name):
        return self.t if name == "t" else self.series[name]

    def summary_dict(self):
        """The summary as written to ``summary.json`` (with ``status`` and ``message``), JSON types."""
        return jsonable(dict(self.summary, status=self.status, message=self.message))

    def save(self, out_dir):
        """Write ``summary.json`` and ``result.npz`` (``t`` first) into ``out_dir``.

        Returns
        -------
        list of Path
        """
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        summary_path = out / "summary.json"
        summary_path.write_text(json.dumps(self.summary_dict(), indent=2, allow_nan=False) + "\n")
        npz_path = out / "result.npz"
        np.savez(npz_path, t=self.t, **self.series)
        return [summary_path, npz_path]

    def animate(self, folder, model=None, *, speed=1.0, fmt="auto", viewer=True):
        """Write ``animation.mp4`` (or ``.gif``) and, with ``viewer``, ``viewer.html`` of this run into ``folder``.

        See :func:`srspm_ctrl.viz.animation.write_animation` and :func:`srspm_ctrl.viz.viewer.write_viewer`;
        ``model`` defaults to the run's plant.

        Returns
        -------
        list of Path
        """
        from ..viz.animation import write_animation
        from ..viz.viewer import write_viewer

        Path(folder).mkdir(parents=True, exist_ok=True)
        written = [write_animation(self, folder, model, speed=speed, fmt=fmt)]
        if viewer:
            written.append(write_viewer(self, folder, model, speed=speed))
        return written

    def plot(self, out_dir=None, show=False):
        """Draw this result's figures (matplotlib imported lazily); save PNGs into ``out_dir``.

        The figures are the scenario kind's (``plot`` of the scenario kind).

        Returns
        -------
        list of Path
            The files written (empty when ``out_dir`` is None).
        """
        return scenario_kinds.get(self.kind).plot(self, out_dir=out_dir, show=show)
