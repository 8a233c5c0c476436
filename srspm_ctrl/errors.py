"""Exceptions raised by srspm_ctrl.

Every error names what went wrong in the user's terms: the file and key for a
bad specification, the time, pose and residual for a kinematic failure.
"""

__all__ = ["SrspmError", "SpecError", "KinematicsError", "SingularityError"]


class SrspmError(Exception):
    """Base class of all errors raised by this package."""


class SpecError(SrspmError, ValueError):
    """A model or scenario file is malformed; the message names the file and the key."""

    def __init__(self, message, *, file=None, key=None):
        self.file = None if file is None else str(file)
        self.key = key
        where = []
        if self.file:
            where.append(self.file)
        if key:
            where.append(f"key '{key}'")
        prefix = ": ".join(where)
        super().__init__(f"{prefix}: {message}" if prefix else message)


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
        parts = [message]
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
