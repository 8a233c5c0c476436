"""The result of a simulation: time series, a summary, and how the run ended."""

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["SimulationResult"]


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.bool_,)):
        return bool(value)
    return value


@dataclass
class SimulationResult:
    """Time series and summary of one run.

    Attributes
    ----------
    kind : str
        ``free_fall``, ``tracking`` or ``inverse_dynamics``.
    t : (N,) ndarray
        Sample times [s].
    series : dict of str -> ndarray
        Time series, first axis along ``t`` (e.g. ``x`` (N, 6), ``e1`` (N,)).
    summary : dict
        Scalars for ``summary.json`` (SPEC.md section 6 keys and more).
    status : str
        ``completed``, ``stopped`` (a stop condition the scenario asked for, such as
        an approached singularity) or ``failed`` (an error cut the run short).
    message : str
        Why the run stopped, empty when it completed.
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
        """True when the run reached its full duration."""
        return self.status == "completed"

    def __getitem__(self, name):
        return self.t if name == "t" else self.series[name]

    def save(self, out_dir):
        """Write ``summary.json`` and ``result.npz`` (``t`` first) into ``out_dir``.

        Returns
        -------
        list of Path
        """
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        summary = dict(self.summary, status=self.status, message=self.message)
        summary_path = out / "summary.json"
        summary_path.write_text(json.dumps(_jsonable(summary), indent=2) + "\n")
        npz_path = out / "result.npz"
        np.savez(npz_path, t=self.t, **self.series)
        return [summary_path, npz_path]

    def plot(self, out_dir=None, show=False):
        """Draw this result's figures (matplotlib imported lazily); save PNGs into ``out_dir``.

        Returns
        -------
        list of Path
            The files written (empty when ``out_dir`` is None).
        """
        from . import plotting

        return plotting.plot_result(self, out_dir=out_dir, show=show)
