"""Reference trajectories ``x_d(t)`` of the task pose with exact derivatives, and the trajectory contract.

A trajectory is a CasADi expression of time; ``xdot_d`` and ``xddot_d`` come from algorithmic
differentiation, so they are exact (no finite differences), including piecewise expressions.

New trajectory types extend :class:`TrajectoryType` and register an instance
(:func:`srspm_ctrl.plugins.register_trajectory` or the entry-point group
``srspm_ctrl.trajectories``); scenario files then name them as ``trajectory: {type: NAME, ...}``.

Orientation. The task pose's orientation is a Gibbs vector. Trajectories that hold an
orientation take it as ``orientation`` (Gibbs vector) or ``orientation_rpy_deg`` (roll, pitch,
yaw in degrees, ``R = R_z(yaw) R_y(pitch) R_x(roll)``), converted once when the file is read.
"""

from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from ..core.geometry import rotation_to_gibbs, rpy_matrix, rpy_to_gibbs
from ..errors import SpecError, short
from ..mechanisms.base import POSE_COORDINATES
from ..plugins import trajectories as registry
from ..spec.schema import Field, validate

__all__ = [
    "Trajectory",
    "TrajectoryType",
    "for_task",
    "make_trajectory",
    "trajectory_from_dict",
    "trajectory",
    "ORIENTATION_SCHEMA",
    "constant_orientation",
    "SAMPLES_CHECKED",
]

SAMPLES_CHECKED = 2001  # a trajectory is evaluated this often over its natural length when it is read


@dataclass(frozen=True)
class Trajectory:
    """A task-space reference with exact derivatives.

    Attributes
    ----------
    name : str
    function : casadi.Function
        ``t -> (x_d (6,), xdot_d (6,), xddot_d (6,))`` [m, Gibbs; per s; per s^2].
    duration : float
        Natural length of the trajectory [s].
    extends : bool
        True when the expression means something beyond ``duration`` (it repeats, like a circle,
        or holds its end at rest, like a rest-to-rest motion or waypoints): a run may then be
        longer than the trajectory. False (a plug-in's default): a tracking scenario longer than
        ``duration`` is refused, naming its ``duration``, rather than following an extrapolation.
    info : dict, optional
        What made it, for the summaries of the runs that follow it (a planned trajectory's plan).
    """

    name: str
    function: ca.Function
    duration: float
    extends: bool = False
    info: dict = field(default=None, compare=False)

    def summary(self):
        """The summary entries of the runs that follow it: ``info`` without the objects (JSON types)."""
        return {k: v for k, v in (self.info or {}).items() if not hasattr(v, "__dataclass_fields__")}

    @property
    def size(self):
        """How many pose coordinates it gives: 6, or a selection's (:meth:`select`)."""
        return self.function.size1_out(0)

    def __call__(self, t):
        """``(x_d, xdot_d, xddot_d)`` at time ``t`` [s], numpy (6,) each."""
        return tuple(np.asarray(v).ravel() for v in self.function(t))

    def sample(self, times):
        """Arrays (N, 6) of ``x_d, xdot_d, xddot_d`` at each of ``times`` (N, n_task of a selection)."""
        times = np.asarray(times, dtype=float).reshape(1, -1)
        mapped = self.function.map(times.shape[1])
        return tuple(np.asarray(v).T for v in mapped(times))

    def select(self, indices):
        """This trajectory in the pose coordinates ``indices`` only (a lower-mobility model's task), a Trajectory.

        Parameters
        ----------
        indices : sequence of int
            Positions in the six-coordinate pose, in order.
        """
        t = ca.MX.sym("t")
        rows = [int(i) for i in indices]
        outs = [v[rows] for v in self.function(t)]
        fn = ca.Function(self.function.name(), [t], outs, ["t"], ["x_d", "xdot_d", "xddot_d"])
        return Trajectory(self.name, fn, self.duration, self.extends, self.info)


def make_trajectory(name, pose_of_t, t, duration, extends=False):
    """A :class:`Trajectory` from an SX expression ``pose_of_t`` (6,) of the SX symbol ``t``.

    Parameters
    ----------
    name : str
    pose_of_t : (6,) SX
        The pose [m, Gibbs] as an expression of ``t``; its rates and accelerations come by AD.
    t : SX
        The time symbol [s].
    duration : float
        Natural length [s].
    extends : bool
        Whether the expression is meant beyond ``duration`` (see :class:`Trajectory`).
    """
    xd = ca.jacobian(pose_of_t, t)
    xdd = ca.jacobian(xd, t)
    fn = ca.Function(name, [t], [pose_of_t, xd, xdd], ["t"], ["x_d", "xdot_d", "xddot_d"])
    return Trajectory(name, fn, float(duration), bool(extends))


ORIENTATION_SCHEMA = {
    "orientation": Field("vector", "orientation held along the path, Gibbs vector [-] "
                                   "(or give orientation_rpy_deg)", default=None, length=3),
    "orientation_rpy_deg": Field("vector", "orientation held along the path as roll, pitch, yaw [deg], "
                                           "R = Rz(yaw) Ry(pitch) Rx(roll)", default=None, length=3,
                                 minimum=-360.0, maximum=360.0),
}


def constant_orientation(params, file=None, prefix="trajectory"):
    """The Gibbs vector (3,) of ``ORIENTATION_SCHEMA`` keys (zero when neither is given).

    Raises
    ------
    SpecError
        Both keys given, or a rotation of 180 degrees (no Gibbs vector).
    """
    gibbs, rpy = params.pop("orientation", None), params.pop("orientation_rpy_deg", None)
    if gibbs is not None and rpy is not None:
        raise SpecError("give orientation or orientation_rpy_deg, not both", file=file,
                        key=f"{prefix}.orientation_rpy_deg")
    if rpy is None:
        return np.zeros(3) if gibbs is None else np.asarray(gibbs, dtype=float)
    rot = np.asarray(ca.DM(rpy_matrix(*np.radians(rpy))))
    if 1.0 + np.trace(rot) < 1e-9:
        raise SpecError(f"roll/pitch/yaw {rpy} turn by 180 degrees, which a Gibbs vector cannot describe",
                        file=file, key=f"{prefix}.orientation_rpy_deg")
    return np.asarray(rpy_to_gibbs(*np.radians(rpy)), dtype=float)


class TrajectoryType:
    """Base class of trajectory plug-ins: extend it, then register an instance.

    Notes
    -----
    A plug-in provides:

    name : str
        The registry key, the value of ``trajectory.type``.
    schema : dict
        Its keys other than ``type`` (:class:`~srspm_ctrl.spec.schema.Field` objects; add
        ``ORIENTATION_SCHEMA`` for a held orientation).
    build(params, \\*, file=None, prefix="trajectory", base=None) -> Trajectory
        ``params`` validated by ``schema`` (defaults filled); ``base`` is the folder of the
        scenario file, for paths inside the trajectory. Raise
        :class:`~srspm_ctrl.errors.SpecError` naming ``file`` and ``prefix.key`` for values the
        schema cannot judge alone.

    It may set:

    needs_model : bool
        The trajectory is made for a model (a timing within its limits): ``build`` then also takes
        ``model=``, the scenario's (default False).

    :func:`trajectory_from_dict` then evaluates the result over its natural length and refuses
    it if any value is not finite.
    """

    name = ""
    schema = {}
    needs_model = False

    def build(self, params, *, file=None, prefix="trajectory", base=None):  # pragma: no cover - the contract
        raise NotImplementedError

    def __repr__(self):
        return f"<trajectory type {self.name!r}>"


def trajectory_from_dict(data, *, file=None, prefix="trajectory", base=None, model=None):
    """Build a trajectory from a YAML mapping with a ``type`` key, validated whole.

    Parameters
    ----------
    data : dict
        ``{type: NAME, ...}``.
    file : str or Path, optional
        For messages.
    prefix : str
        Dotted key of ``data`` in the file.
    base : Path, optional
        Folder that file paths inside the trajectory are relative to (default: ``file``'s folder).
    model : Model, optional
        The scenario's model, for a type that needs one (``time_optimal``).

    Returns
    -------
    Trajectory

    Raises
    ------
    SpecError
        Unknown type, invalid parameters, or a reference that is not finite somewhere on its
        natural length.
    """
    if not isinstance(data, dict):
        raise SpecError(f"expected a mapping with a 'type', got {short(data)}", file=file, key=prefix)
    if "type" not in data:
        raise SpecError("missing required key", file=file, key=f"{prefix}.type")
    name = data["type"]
    kind = registry.for_file(name, file=file, key=f"{prefix}.type")
    params = validate({k: v for k, v in data.items() if k != "type"}, kind.schema, file=file, prefix=prefix)
    if base is None and file is not None:
        base = Path(file).parent
    if kind.needs_model:
        if model is None:
            raise SpecError(f"a {name} trajectory is made for a model: give it in a scenario (or pass model=)",
                            file=file, key=f"{prefix}.type")
        traj = kind.build(params, file=file, prefix=prefix, base=base, model=model)
    else:
        traj = kind.build(params, file=file, prefix=prefix, base=base)
    horizon = traj.duration if traj.duration > 0 else 1.0
    x, xd, xdd = traj.sample(np.linspace(0.0, horizon, SAMPLES_CHECKED))
    for label, values in (("pose", x), ("velocity", xd), ("acceleration", xdd)):
        bad = ~np.all(np.isfinite(values), axis=1)
        if bad.any():
            t_bad = np.linspace(0.0, horizon, SAMPLES_CHECKED)[np.flatnonzero(bad)[0]]
            raise SpecError(f"the reference {label} is not finite at t = {t_bad:.6g} s", file=file, key=prefix)
    return traj if model is None else for_task(traj, model, file=file, prefix=prefix, poses=x)


def for_task(traj, model, *, file=None, prefix="trajectory", poses=None):
    """``traj`` in ``model``'s task coordinates: itself when it has them, a selection of a six-coordinate one.

    The pose coordinates the mechanism holds (a planar linkage's ``y``) must be the held value all along:
    a reference elsewhere is refused, naming the coordinate. Those the closures determine (a 3-PRS's
    parasitic ``x, y, c3``) follow the task, and the reference's values for them are not read.

    Parameters
    ----------
    traj : Trajectory
        Six pose coordinates, or the task's own.
    model : Model
    file, prefix : optional
        Where the reference was given, for the error.
    poses : (N, 6) ndarray, optional
        ``traj``'s poses already sampled over its length (default: sampled here).

    Raises
    ------
    SpecError
        The reference has another number of coordinates, or moves a held one (the message names it).
    """
    if traj.size == model.n_task:
        return traj
    task = ", ".join(model.mechanism.task_names)
    if traj.size != 6:
        raise SpecError(f"this reference has {traj.size} coordinates: give the model's {model.n_task} ({task}) or "
                        "a whole pose of six", file=file, key=prefix)
    if poses is None:
        poses = traj.sample(np.linspace(0.0, traj.duration if traj.duration > 0 else 1.0, SAMPLES_CHECKED))[0]
    for i, value in model.mechanism.held_pose.items():
        if np.max(np.abs(poses[:, i] - value)) > 1e-12:
            moved = (f"moves {POSE_COORDINATES[i]} (from {poses[:, i].min():.6g} to {poses[:, i].max():.6g})"
                     if np.ptp(poses[:, i]) > 1e-12 else f"puts {POSE_COORDINATES[i]} at {poses[0, i]:.6g}")
            raise SpecError(f"this reference {moved}, which the model holds at {value:g} (its task: {task}): a path "
                            "of its task coordinates, with the others at the mechanism's", file=file, key=prefix)
    return traj.select(model.mechanism.pose_indices)


def trajectory(name, model=None, **params):
    """Any registered trajectory type from Python, with the keys its file section takes as keywords.

    >>> import srspm_ctrl as sc
    >>> ref = sc.trajectory("circle", radius=0.3, period=2.0)
    >>> eight = sc.trajectory("figure_eight", size=[0.1, 0.06])   # a plug-in's, once registered

    Parameters
    ----------
    name : str
        The registered type (``circle``, ``lissajous``, ``rectangle``, ``rest_to_rest``, ``hold``,
        ``sinusoid``, ``waypoints``, ``fourier``, ``time_optimal`` or a plug-in's).
    model : Model, optional
        For a type made for a model (``time_optimal``).
    **params
        Its keys (the file reference lists them), validated as in a scenario file.

    Returns
    -------
    Trajectory

    Raises
    ------
    InputError
        An unknown type or an invalid value, naming the keyword.
    """
    from ..errors import InputError

    if not isinstance(name, str):
        raise InputError(f"expected the name of a trajectory type, got {short(name)}", argument="name")
    try:
        return trajectory_from_dict({"type": name, **params}, prefix="trajectory", model=model)
    except SpecError as exc:
        key = exc.key or "trajectory"
        argument = "name" if key == "trajectory.type" else key[len("trajectory."):] or "params"
        raise InputError(exc.reason, argument=argument) from None


def rotation_gibbs_expression(roll, pitch, yaw):
    """Gibbs vector (3,) SX of roll/pitch/yaw SX angles [rad] (exact derivatives by AD)."""
    return rotation_to_gibbs(rpy_matrix(roll, pitch, yaw))
