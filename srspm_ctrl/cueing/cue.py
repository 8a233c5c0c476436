"""One cueing run: a telemetry through an algorithm, the platform motion and how it is perceived.

:func:`cue` resamples the telemetry at the cueing rate, runs the algorithm
(:data:`~srspm_ctrl.cueing.algorithms.ALGORITHMS`) about a neutral position, and compares the perceived
motion of the platform (at the head, through the exact kinematics of the motion as handed on) with the
vehicle's (:mod:`~srspm_ctrl.cueing.metrics`). The motion's waypoint rows are what the ``motion_cueing``
trajectory type hands to the controllers.
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from .manoeuvres import MANOEUVRES, manoeuvre
from .metrics import cueing_metrics, platform_cues
from .telemetry import Telemetry, read_telemetry
from .algorithms import algorithm_from_dict
from .washout import PlatformMotion

__all__ = ["CueingResult", "cue", "telemetry_of", "plot_cueing", "DEFAULT_RATE", "DEFAULT_TAIL", "MAX_HEAD_OFFSET"]

DEFAULT_RATE = 50.0
"""[Hz] the cueing runs at and its motion is sampled at."""
DEFAULT_TAIL = 4.0
"""[s] the vehicle's last sample is held after the telemetry ends, for the platform to wash out to rest."""
MAX_HEAD_OFFSET = 2.0
"""[m]: a head farther than this from the platform frame's origin is not on the platform."""


@dataclass
class CueingResult:
    """A cueing run.

    Attributes
    ----------
    telemetry : Telemetry
        As resampled.
    motion : PlatformMotion
    rows : (N, 7) ndarray
        ``t, x, y, z [m], roll, pitch, yaw [deg]``: the platform's reference about the neutral position.
    metrics : dict
        :func:`~srspm_ctrl.cueing.metrics.cueing_metrics` (its ``perceived`` series included).
    platform_force, platform_rate : (N, 3) ndarray
        At the head [m/s^2, rad/s].
    algorithm : object
        The algorithm with its settings.
    head : (3,) ndarray
    """

    telemetry: Telemetry
    motion: PlatformMotion
    rows: np.ndarray
    metrics: dict
    platform_force: np.ndarray
    platform_rate: np.ndarray
    algorithm: object
    head: np.ndarray

    def summary(self):
        """Plain data: the metrics without their series, the workspace used, the algorithm's settings."""
        import dataclasses

        m = {k: v for k, v in self.metrics.items() if k != "perceived"}
        return {
            "telemetry": self.telemetry.name, "source": self.telemetry.source,
            "duration_s": self.telemetry.duration, "algorithm": self.motion.algorithm,
            "settings": dataclasses.asdict(self.algorithm), "head_m": self.head.tolist(),
            "algorithm_info": self.motion.info,
            **m,
            "workspace_used": {"displacement_m": np.abs(self.motion.position).max(axis=0).tolist(),
                               "angle_rad": np.abs(self.motion.angles).max(axis=0).tolist(),
                               "tilt_rad": np.abs(self.motion.tilt).max(axis=0)[:2].tolist()},
        }


def telemetry_of(source, base=None, topic=None):
    """A shipped manoeuvre by name, or a telemetry file (CSV, Parquet, a ROS 2 bag) relative to ``base``."""
    if isinstance(source, Telemetry):
        return source
    if str(source) in MANOEUVRES:
        return manoeuvre(str(source))
    path = Path(source).expanduser()
    if not path.is_absolute() and base is not None:
        path = Path(base) / path
    return read_telemetry(path) if topic is None else read_telemetry(path, topic)


def cue(telemetry, algorithm=None, *, neutral=None, head=None, rate=DEFAULT_RATE, tail=DEFAULT_TAIL, model=None):
    """Cue a vehicle's motion on a platform.

    Parameters
    ----------
    telemetry : Telemetry or str
        A telemetry, a shipped manoeuvre's name or a telemetry file.
    algorithm : dict or object, optional
        ``{name: classical_washout, setting: value, ...}`` or an algorithm (default classical washout).
    neutral : (3,) array, optional
        The platform's neutral position [m] (level; default the model's home position, else the origin).
    head : (3,) array, optional
        The driver's head in the platform frame [m] (default the model file's ``cueing.head``, else the origin).
    rate : float
        [Hz].
    tail : float
        [s] the vehicle's last sample is held after the telemetry ends (the platform washes out to rest, and the
        motion handed on ends at rest; the metrics cover it too).
    model : Model, optional
        The machine: model-predictive cueing plans within its limits (it needs one).

    Returns
    -------
    CueingResult
    """
    tel = telemetry_of(telemetry)
    if not (np.isfinite(rate) and 1.0 <= rate <= 2000.0):
        raise InputError(f"a rate in [1, 2000] Hz, got {rate!r}", argument="rate")
    if head is None:
        given = (model.spec.params.get("cueing") or {}).get("head") if model is not None else None
        head = (0.0, 0.0, 0.0) if given is None else given
    head = np.asarray(head, dtype=float).ravel()
    if head.shape != (3,) or not np.all(np.isfinite(head)) or np.linalg.norm(head) > MAX_HEAD_OFFSET:
        raise InputError(f"the head must be a point within {MAX_HEAD_OFFSET:g} m of the platform frame's origin, "
                         f"got {head.tolist()}", argument="head")
    if not (np.isfinite(tail) and 0.0 <= tail <= 60.0):
        raise InputError(f"a tail in [0, 60] s, got {tail!r}", argument="tail")
    algo = algorithm if hasattr(algorithm, "run") else algorithm_from_dict(algorithm)
    sampled = tel.resampled(rate).held(tail)
    if neutral is None:
        neutral = model.mechanism.home[:3] if model is not None else np.zeros(3)
    if getattr(algo, "needs_model", False):
        motion = algo.run(sampled, model=model, neutral=neutral)
    else:
        motion = algo.run(sampled)
    rows = motion.rows(neutral)
    t, force, body = platform_cues(rows, head)
    metrics = cueing_metrics(t, sampled.specific_force, sampled.angular_velocity, force, body)
    return CueingResult(sampled, motion, rows, metrics, force, body, algo, head)


def plot_cueing(result, path=None):
    """Perceived specific force and angular velocity, vehicle against platform, per axis; the platform's motion."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    per = result.metrics["perceived"]
    t = result.telemetry.t
    fig, axes = plt.subplots(3, 3, figsize=(13, 8), sharex=True)
    for j, axis in enumerate("xyz"):
        axes[0, j].plot(t, per["vehicle_force"][:, j], label="vehicle")
        axes[0, j].plot(t, per["platform_force"][:, j], label="platform")
        axes[0, j].set_title(f"perceived specific force {axis} [m/s^2]")
        axes[1, j].plot(t, np.degrees(per["vehicle_rate"][:, j]), label="vehicle")
        axes[1, j].plot(t, np.degrees(per["platform_rate"][:, j]), label="platform")
        axes[1, j].set_title(f"perceived angular velocity {axis} [deg/s]")
        axes[2, j].plot(t, 1e3 * result.motion.position[:, j], label="displacement [mm]")
        axes[2, j].plot(t, 10 * np.degrees(result.motion.angles[:, j]), label="angle [0.1 deg]")
        axes[2, j].set_xlabel("t [s]")
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
    axes[0, 0].legend()
    axes[2, 0].legend()
    fig.suptitle(f"{result.motion.algorithm} on {result.telemetry.name}")
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=100)
        plt.close(fig)
    return fig
