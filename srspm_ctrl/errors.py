"""Exceptions raised by srspm_ctrl.

Every error names what went wrong in the user's terms: the file and key for a bad
specification, the argument for a bad call, the time, pose and residual for a kinematic
failure, the joint and value for a crossed limit. Messages are one line; values echoed
from user input are shortened (:func:`short`).

The families subclass the built-in exceptions a caller would expect, so existing
``except ValueError`` / ``except TypeError`` code keeps working:

- :class:`SpecError` (``ValueError``): a model, scenario or sweep file is malformed;
- :class:`InputError` (``ValueError``) and :class:`InputTypeError` (``TypeError``): a bad
  argument of a Python call;
- :class:`OutputError`: an output folder cannot be used as asked;
- :class:`LogError` (``ValueError``): a machine log (run folder, CSV, Parquet, ROS 2 bag) cannot be
  used: the file, the column and the row are named;
- :class:`KinematicsError`, :class:`SingularityError`, :class:`LimitError`: a pose is out of
  reach, a root tracker failed, a configuration is singular, a joint limit was crossed;
- :class:`NumericalError`: a computation produced non-finite numbers.
"""

__all__ = [
    "SrspmError",
    "SpecError",
    "UnknownKeyError",
    "InputError",
    "InputTypeError",
    "OutputError",
    "LogError",
    "KinematicsError",
    "SingularityError",
    "LimitError",
    "NumericalError",
    "InstabilityError",
    "WallTimeError",
    "PluginError",
    "ClusterError",
    "short",
]

_ECHO = 80  # characters of a user value echoed in a message


def short(value, limit=_ECHO):
    """``repr(value)`` on one line and at most ``limit`` characters (long values end in ``...``)."""
    try:
        text = repr(value)
    except Exception:  # noqa: BLE001 - a hostile object's repr must not hide the real error
        text = f"<{type(value).__name__}>"
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _one_line(message):
    return " ".join(str(message).split())


class SrspmError(Exception):
    """Base class of all errors raised by this package."""

    def __init__(self, message=""):
        super().__init__(_one_line(message))


class SpecError(SrspmError, ValueError):
    """A model, scenario or sweep file is malformed; the message names the file and the key.

    Attributes
    ----------
    file : str or None
        The file, when the specification came from one.
    key : str or None
        Dotted key of the offending value, e.g. ``controller.kp``.
    reason : str
        The message without the file and key.
    """

    def __init__(self, message, *, file=None, key=None):
        self.file = None if file is None else str(file)
        self.key = key
        self.reason = _one_line(message)
        where = []
        if self.file:
            where.append(self.file)
        if key:
            where.append(f"key '{key}'")
        prefix = ": ".join(where)
        super().__init__(f"{prefix}: {self.reason}" if prefix else self.reason)


class UnknownKeyError(SpecError):
    """A key that the file's schema (or the model) does not have: a misspelt or misplaced key, not a bad value."""


class InputError(SrspmError, ValueError):
    """A Python argument has the wrong shape or value; the message names the argument.

    Attributes
    ----------
    argument : str or None
        Name of the argument.
    row : int or None
        Row of a batched argument where the problem is, when it is one row.
    reason : str
        The message without the argument's name.
    """

    def __init__(self, message, *, argument=None, row=None):
        self.argument = argument
        self.row = row
        self.reason = message
        prefix = f"argument '{argument}'" if argument else ""
        if row is not None:
            prefix += f" (row {row})"
        super().__init__(f"{prefix}: {message}" if prefix else message)


class LogError(SrspmError, ValueError):
    """A machine log cannot be used for identification; the message names the file, the column and the row.

    Attributes
    ----------
    file, column : str or None
    row : int or None
    """

    def __init__(self, message, *, file=None, column=None, row=None):
        self.file, self.column, self.row = (None if file is None else str(file)), column, row
        where = [self.file] if self.file else []
        if column:
            where.append(f"column '{column}'" + ("" if row is None else f" row {row}"))
        elif row is not None:
            where.append(f"row {row}")
        super().__init__(f"{': '.join(where)}: {message}" if where else message)


class InputTypeError(InputError, TypeError):
    """A Python argument has the wrong type (a string where numbers are expected, ...)."""


class OutputError(SrspmError):
    """An output folder cannot be used (it is a file, below a file, or holds files of something else).

    Attributes
    ----------
    path : str
    """

    def __init__(self, message, *, path=None):
        self.path = None if path is None else str(path)
        super().__init__(f"{self.path}: {message}" if self.path else message)


class PluginError(SrspmError):
    """A plug-in (mechanism, controller, trajectory or scenario kind) is missing or broken."""


class ClusterError(SrspmError):
    """The Dask cluster of a study could not be started or reached (what ran is kept; resume continues)."""


class KinematicsError(SrspmError):
    """A pose is unreachable or a root tracker did not converge.

    Attributes
    ----------
    time : float or None
        Simulation time [s] at which it happened, when known.
    pose : numpy.ndarray or None
        The pose (task or actuator coordinates) involved.
    residual : float or None
        Max-norm of the loop-closure residual at the last iterate.
    """

    def __init__(self, message, *, time=None, pose=None, residual=None):
        self.time = time
        self.pose = pose
        self.residual = residual
        parts = [_one_line(message)]
        if time is not None:
            parts.append(f"t = {time:.6g} s")
        if pose is not None:
            parts.append("pose = [" + ", ".join(f"{v:.6g}" for v in pose) + "]")
        if residual is not None:
            parts.append(f"residual = {residual:.3e}")
        super().__init__("; ".join(parts))


class SingularityError(KinematicsError):
    """A configuration is (nearly) singular: a conditioning measure crossed its threshold.

    Attributes
    ----------
    measure : float
        Value of the conditioning measure at detection.
    threshold : float
        The threshold it crossed.
    """

    def __init__(self, message, *, measure=None, threshold=None, **kwargs):
        self.measure = measure
        self.threshold = threshold
        if measure is not None:
            message = f"{message} (measure {measure:.3e} < threshold {threshold:.3e})"
        super().__init__(message, **kwargs)


class LimitError(KinematicsError):
    """A joint limit of the model (actuator stroke, joint cone angle) is crossed.

    Attributes
    ----------
    limit : str
        The limit, e.g. ``leg 3 length``.
    value : float
        The joint's value [m or rad].
    bound : float
        The bound it crossed [m or rad].
    """

    def __init__(self, message, *, limit=None, value=None, bound=None, **kwargs):
        self.limit = limit
        self.value = value
        self.bound = bound
        super().__init__(message, **kwargs)


class NumericalError(SrspmError):
    """A computation produced non-finite numbers (an overflow, a singular solve).

    Attributes
    ----------
    quantity : str
        What was not finite, e.g. ``xddot`` or ``tau``.
    time : float or None
        Simulation time [s], when it happened in a run.
    """

    def __init__(self, message, *, quantity=None, time=None):
        self.quantity = quantity
        self.time = time
        if time is not None:
            message = f"{message}; t = {time:.6g} s"
        super().__init__(message)


class InstabilityError(SrspmError):
    """A closed loop that has gone unstable, stopped before it grinds: the cause in words.

    Attributes
    ----------
    time : float
        Simulation time [s] of the sample that showed it.
    cause : str
        ``"effort"`` (efforts beyond the physical bound), ``"error"`` (the tracking error grew by
        orders of magnitude) or ``"steps"`` (the plant needed more integration steps in one control
        period than a sane loop ever does).
    """

    def __init__(self, message, *, time=None, cause=None):
        self.time = time
        self.cause = cause
        if time is not None:
            message = f"{message}; t = {time:.6g} s"
        super().__init__(message)


class WallTimeError(SrspmError):
    """A run reached its wall-clock budget (``max_wall_s``); what it computed is kept.

    Attributes
    ----------
    time : float
        Simulation time [s] reached.
    budget : float
        The budget [s].
    """

    def __init__(self, message, *, time=None, budget=None):
        self.time = time
        self.budget = budget
        super().__init__(message)

