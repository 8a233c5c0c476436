"""The calibration model: a machine's geometric parameters and what a measurement of a pose predicts.

The parameters ``theta`` of a mechanism's kinematic calibration, in this order:

- the **geometry** its family describes (``MechanismFamily.geometry``: both sets of attachment points,
  for a 6-RSS the crank and rod lengths, for a 6-PUS the rod lengths), element by element
  (``base.points[2].x`` [m], ``rod.lengths[0]`` [m]);
- the **encoders** (``encoders.offset[i]`` [m or rad], ``encoders.scale[i]`` [-]): the actuator
  coordinate is ``offset + scale * reading``;
- optionally the **tracker's frame** in the base frame (``tracker.x, y, z`` [m] and its Gibbs vector
  ``tracker.c_x, c_y, c_z`` [-]); without it the tracker's numbers are in the base frame;
- the **measured frame or targets** on the platform: for 6-D poses the probe's frame in the platform
  frame (``probe.*``, optional, like the tracker's), for 3-D positions each target's point in the
  platform frame (``target1.x`` ... [m]);
- for **self-calibration with a fixture** (no tracker: the readings alone, the platform held by a
  spherical joint whose centre is fixed in the base), the fixture's centre in the base frame
  (``fixture.base.x, y, z`` [m]) and the platform point it holds (``fixture.platform.x, y, z`` [m]).

One measurement of pose ``k`` is the actuators' readings ``r_k`` (m,) and what the tracker saw
``y_k``. The pose itself, ``x_k``, is unknown: it is estimated with the parameters (the implicit-loop
formulation of Wampler and Hollerbach), so every form of measurement is one least-squares problem.
The residual of pose ``k``, each row divided by its noise's standard deviation, is

``[(r_k - reading(x_k; theta)) / s_r,  (y_k - tracker(x_k; theta)) / s_y]``

with ``reading = (q(x; geometry) - offset) / scale`` (``q`` the family's closed-form inverse kinematics,
written once in the family and used by the model too) and ``tracker`` the measured frame's position
and orientation (6-D: position [m], then twice the Gibbs vector of the orientation error, about [rad]),
or the targets' positions [m], in the tracker's frame; with a fixture, ``y_k = 0`` and ``tracker`` the
held platform point's distance vector from the fixture's centre [m] (zero up to the fixture's play). CasADi gives the residual's exact Jacobians in
``x_k`` and ``theta``.
"""

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from ..core.geometry import rodrigues_matrix, rotation_to_gibbs
from ..errors import InputError
from ..mechanisms import get_mechanism

__all__ = ["CalibrationModel", "KINDS", "PRIOR_SCALE"]

KINDS = ("pose", "targets", "fixture")
"""Forms of measurement: ``pose`` (the probe frame's position and orientation, 6 numbers per pose),
``targets`` (the positions of one or more targets on the platform, 3 numbers per target) and ``fixture``
(no tracker: the readings of poses where a fixture holds a platform point at a point of the base)."""

PRIOR_SCALE = {"m": 1e-3, "rad": 1e-3, "-": 1e-3}
"""The size of a parameter's error before calibration [its unit] that scales the Jacobian's columns
(Borm and Menq's scaled Jacobian): a millimetre, a milliradian, a 1e-3 scale error."""


@dataclass(frozen=True)
class Parameter:
    """One calibration parameter.

    Attributes
    ----------
    name : str
        ``base.points[2].x``, ``encoders.offset[0]``, ``tracker.c_z``, ``target1.y``, ...
    group : str
        ``geometry``, ``encoders``, ``tracker``, ``probe`` or ``targets``.
    nominal : float
        Its value in the model file (the drawing) or the starting guess.
    unit : str
        ``m``, ``rad`` or ``-``.
    """

    name: str
    group: str
    nominal: float
    unit: str


def _frame_parameters(prefix, group, position=(0.0, 0.0, 0.0)):
    return ([Parameter(f"{prefix}.{a}", group, float(v), "m") for a, v in zip("xyz", position)]
            + [Parameter(f"{prefix}.c_{a}", group, 0.0, "-") for a in "xyz"])


class CalibrationModel:
    """The parameters of a model's kinematic calibration and the residual of one measured pose.

    Parameters
    ----------
    model : Model
        The nominal model (its geometry and encoders are the parameters' nominal values).
    kind : {"pose", "targets"}
        What the tracker measures (:data:`KINDS`).
    targets : (T, 3) array, optional
        ``targets``: the targets' nominal points in the platform frame [m] (estimated).
    tracker_frame : bool
        Estimate the tracker's frame (else the tracker's numbers are in the base frame).
    probe_frame : bool
        ``pose``: estimate the probe's frame on the platform (else the probe measures the platform frame).
    fixture : (2, 3) array, optional
        ``fixture``: the fixture's nominal centre in the base frame and the platform point it holds (platform
        frame) [m] (both estimated).

    Attributes
    ----------
    parameters : tuple of Parameter
    nominal : (p,) ndarray
    n_obs : int
        Tracker numbers per pose (6, or 3 per target).
    residual : casadi.Function
        ``(x (6), theta (p), reading (m), observed (n_obs), sigma (m + n_obs)) -> (residual, d/dx, d/dtheta)``,
        the weighted residual (m + n_obs,) and its Jacobians.
    prediction : casadi.Function
        ``(x, theta) -> (reading (m), tracker (n_obs) )``: what a pose shows (for 6-D poses the tracker's
        orientation as a Gibbs vector).
    """

    def __init__(self, model, kind="pose", targets=None, tracker_frame=False, probe_frame=False, fixture=None):
        if kind not in KINDS:
            raise InputError(f"expected one of {list(KINDS)}, got {kind!r}", argument="kind")
        family = get_mechanism(model.spec.mechanism)
        self.model, self.kind, self.family = model, kind, family
        try:
            geometry = family.geometry(model.spec)
        except NotImplementedError:
            geometry = {}
        if not geometry:
            raise InputError(f"mechanism {model.spec.mechanism!r} does not describe its geometry for calibration",
                             argument="model")
        self.geometry_keys = tuple(geometry)
        self._shapes = {key: np.shape(value) for key, value in geometry.items()}
        m = model.n_actuators
        params = []
        for key, value in geometry.items():
            value = np.asarray(value, dtype=float)
            for index in np.ndindex(value.shape):
                label = f"{key}[{index[0]}]" + ("" if len(index) == 1 else f".{'xyz'[index[1]]}")
                params.append(Parameter(label, "geometry", float(value[index]), "m"))
        unit = "m" if model.mechanism.actuator_kind == "prismatic" else "rad"
        params += [Parameter(f"encoders.offset[{i}]", "encoders", float(v), unit)
                   for i, v in enumerate(model.encoders.offset)]
        params += [Parameter(f"encoders.scale[{i}]", "encoders", float(v), "-") for i, v in enumerate(model.encoders.scale)]
        if tracker_frame:
            params += _frame_parameters("tracker", "tracker")
        self.fixture = None
        if kind == "fixture":
            if tracker_frame or probe_frame:
                raise InputError("a fixture has no tracker: its frame and a probe's cannot be estimated",
                                 argument="tracker_frame" if tracker_frame else "probe_frame")
            self.fixture = np.asarray(fixture, dtype=float) if fixture is not None else None
            if self.fixture is None or self.fixture.shape != (2, 3):
                raise InputError("self-calibration needs the fixture's nominal centre in the base and the platform "
                                 "point it holds, (2, 3) [m]", argument="fixture")
            params += [Parameter(f"fixture.{where}.{a}", "fixture", float(v), "m")
                       for where, point in zip(("base", "platform"), self.fixture) for a, v in zip("xyz", point)]
            self.targets = np.zeros((0, 3))
        elif kind == "pose":
            if probe_frame:
                params += _frame_parameters("probe", "probe")
            self.targets = np.zeros((0, 3))
        else:
            self.targets = np.atleast_2d(np.asarray(targets, dtype=float)) if targets is not None else None
            if self.targets is None or self.targets.ndim != 2 or self.targets.shape[1] != 3 or not len(self.targets):
                raise InputError("3-D measurements need the targets' nominal points on the platform, (T, 3) [m]",
                                 argument="targets")
            for k, point in enumerate(self.targets):
                params += [Parameter(f"target{k + 1}.{a}", "targets", float(v), "m") for a, v in zip("xyz", point)]
        self.parameters = tuple(params)
        self.names = tuple(p.name for p in params)
        self.nominal = np.array([p.nominal for p in params])
        self.scale = np.array([PRIOR_SCALE[p.unit] for p in params])
        self.n_obs = {"pose": 6, "fixture": 3}.get(kind, 3 * len(self.targets))
        self.m = m
        self._build(tracker_frame, probe_frame)

    def indices(self, group):
        """Indices into ``parameters`` of one group."""
        return np.array([i for i, p in enumerate(self.parameters) if p.group == group], dtype=int)

    def geometry_of(self, theta):
        """The geometry entries of a parameter vector, {model-file key: ndarray in its shape}."""
        out, start = {}, 0
        for key in self.geometry_keys:
            size = int(np.prod(self._shapes[key]))
            out[key] = np.asarray(theta[start:start + size], dtype=float).reshape(self._shapes[key])
            start += size
        return out

    def _build(self, tracker_frame, probe_frame):
        m, p = self.m, len(self.parameters)
        x, theta = ca.SX.sym("x", 6), ca.SX.sym("theta", p)
        reading, observed = ca.SX.sym("reading", m), ca.SX.sym("observed", self.n_obs)
        sigma = ca.SX.sym("sigma", m + self.n_obs)
        index = {name: i for i, name in enumerate(self.names)}
        geometry, start = {}, 0
        for key in self.geometry_keys:
            shape = self._shapes[key]
            size = int(np.prod(shape))
            part = theta[start:start + size]
            geometry[key] = ca.reshape(part, shape[1], shape[0]).T if len(shape) == 2 else part
            start += size
        offset = theta[[index[f"encoders.offset[{i}]"] for i in range(m)]]
        scale = theta[[index[f"encoders.scale[{i}]"] for i in range(m)]]
        predicted_reading = (self.family.actuator_positions(self.model.spec, x, geometry) - offset) / scale

        def frame(prefix, present):
            if not present:
                return ca.DM.zeros(3), ca.DM.eye(3)
            part = theta[[index[f"{prefix}.{a}"] for a in ("x", "y", "z", "c_x", "c_y", "c_z")]]
            return part[0:3], rodrigues_matrix(part[3:6])

        t_tracker, r_tracker = frame("tracker", tracker_frame)
        position, rotation = x[0:3], rodrigues_matrix(x[3:6])
        if self.kind == "fixture":
            centre = theta[[index[f"fixture.base.{a}"] for a in "xyz"]]
            held = theta[[index[f"fixture.platform.{a}"] for a in "xyz"]]
            tracker = position + rotation @ held - centre
            error = observed - tracker
        elif self.kind == "pose":
            t_probe, r_probe = frame("probe", probe_frame)
            seen_position = r_tracker.T @ (position + rotation @ t_probe - t_tracker)
            seen_rotation = r_tracker.T @ rotation @ r_probe
            tracker = ca.vertcat(seen_position, rotation_to_gibbs(seen_rotation))
            error = ca.vertcat(observed[0:3] - seen_position,
                               2 * rotation_to_gibbs(seen_rotation.T @ rodrigues_matrix(observed[3:6])))
        else:
            seen = []
            for k in range(len(self.targets)):
                point = theta[[index[f"target{k + 1}.{a}"] for a in "xyz"]]
                seen.append(r_tracker.T @ (position + rotation @ point - t_tracker))
            tracker = ca.vertcat(*seen)
            error = observed - tracker
        residual = ca.vertcat(reading - predicted_reading, error) / sigma
        self.residual = ca.Function("calibration_residual", [x, theta, reading, observed, sigma],
                                    [residual, ca.jacobian(residual, x), ca.jacobian(residual, theta)],
                                    ["x", "theta", "reading", "observed", "sigma"], ["r", "r_x", "r_theta"])
        self._pose_residual = ca.Function("calibration_pose_residual", [x, theta, reading, observed, sigma],
                                          [residual, ca.jacobian(residual, x)])
        self.prediction = ca.Function("calibration_prediction", [x, theta], [predicted_reading, tracker],
                                      ["x", "theta"], ["reading", "tracker"])
        self._reading_step = ca.Function("calibration_readings", [x, theta],
                                         [predicted_reading, ca.jacobian(predicted_reading, x)])
        self._batch = {}

    def evaluate(self, x, theta, readings, observed, sigma, parameters=True):
        """Residuals and Jacobians of N poses: ``(r (N, k), r_x (N, k, 6), r_theta (N, k, p))``, ``k = m + n_obs``
        (without ``r_theta`` when ``parameters`` is False).

        Parameters
        ----------
        x : (N, 6) ndarray
            The poses [m, Gibbs].
        theta : (p,) ndarray
        readings : (N, m) ndarray
        observed : (N, n_obs) ndarray
        sigma : (m + n_obs,) ndarray
            Each residual row's noise standard deviation.
        """
        n = len(x)
        key = (n, parameters)
        if key not in self._batch:
            self._batch[key] = (self.residual if parameters else self._pose_residual).map(n, "serial")
        out = self._batch[key](np.asarray(x, float).T, np.asarray(theta, float), np.asarray(readings, float).T,
                               np.asarray(observed, float).T, np.asarray(sigma, float))
        k, p = self.m + self.n_obs, len(self.parameters)
        r = out[0].full().T
        rx = out[1].full().reshape(k, n, 6).transpose(1, 0, 2)
        if not parameters:
            return r, rx
        return r, rx, out[2].full().reshape(k, n, p).transpose(1, 0, 2)

    @cached_property
    def pose_margins(self):
        """``x -> pose margins`` of the nominal model (its reach, then each limit's distance to its bounds; the model's
        ``margin_names`` name them)."""
        x = ca.SX.sym("x", 6)
        return ca.Function("calibration_pose_margins", [x], [self.model.pose_margins_expression(x)])

    @cached_property
    def pose_ok(self):
        """``x -> 1`` on a valid pose of the nominal model (reach and every limit)."""
        x = ca.SX.sym("x", 6)
        return ca.Function("calibration_pose_ok", [x], [self.model.pose_ok_expression(x)])

    def readings(self, x, theta):
        """Predicted readings (N, m) of poses ``x`` (N, 6) and their Jacobians in the pose (N, m, 6)."""
        n = len(x)
        key = ("readings", n)
        if key not in self._batch:
            self._batch[key] = self._reading_step.map(n, "serial")
        reading, jac = self._batch[key](np.asarray(x, float).T, np.asarray(theta, float))
        return reading.full().T, jac.full().reshape(self.m, n, 6).transpose(1, 0, 2)

    def predict(self, x, theta):
        """What poses ``x`` (N, 6) show with parameters ``theta``: readings (N, m) and tracker numbers (N, n_obs)."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        fn = self.prediction.map(len(x), "serial")
        reading, tracker = fn(x.T, np.asarray(theta, dtype=float))
        return np.asarray(reading).T, np.asarray(tracker).T
