"""Kinematic calibration: the parameters that explain measured poses, with their uncertainty.

:func:`calibrate` estimates the :class:`~srspm_ctrl.calibration.model.CalibrationModel` parameters and
every measured pose together (the implicit-loop least squares), by Levenberg-Marquardt on the exact
Jacobians, the poses eliminated block by block (a Schur complement: the cost grows linearly with the
number of poses). A Huber loss (iteratively reweighted) keeps an outlier from pulling the estimate.

**What can be identified** is decided from the data: the Jacobian of the residuals in the parameters,
with the poses' own directions projected out and each column scaled by its prior error
(:data:`~srspm_ctrl.calibration.model.PRIOR_SCALE`) and each row by its noise, is reduced column by column
in a fixed order of preference (encoders, tracker, probe or targets, then the geometry); a column that
adds less than :data:`IDENTIFIABLE` of its norm to the span of those before it cannot be told apart
from them and is kept at its drawing value. Each such parameter is reported with the identified ones it
is confounded with.

**Uncertainty**: the covariance of the identified parameters is the inverse of the Schur complement
times the residuals' variance factor (weighted sum of squares over the degrees of freedom), so a noise
model that is too optimistic widens the intervals instead of hiding behind them. Parameters kept at
their drawing value have no standard deviation (``None``): nothing in the data pins them down.

**Held-out error**: some poses are kept out of the fit; at each, the pose is solved from its readings
alone with the calibrated model (the forward kinematics a controller would do) and compared with what
the tracker saw.
"""

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from ..core.geometry import orientation_error, rotation_to_gibbs
from ..core.json_values import jsonable
from ..core.output import MARKERS, write_run
from ..dynamics.model import load_model
from ..errors import InputError, KinematicsError
from .measurements import Measurements, held_poses, read_measurements
from ..spec.model_spec import ModelSpec
from .model import CalibrationModel

__all__ = ["CalibrationSettings", "CalibrationResult", "calibrate", "write_calibration", "IDENTIFIABLE",
           "identifiable_set", "structurally_identifiable", "pose_from_readings", "reduced_jacobian", "calibrated_spec"]

IDENTIFIABLE = 1e-4
"""A parameter's scaled Jacobian column is identifiable when at least this fraction of its norm lies outside
the span of the identified columns before it (a standard deviation at most about 1e4 times its share of
the noise)."""

HUBER = 1.345
"""Huber's threshold [standard deviations]: 95 % efficiency under Gaussian noise."""


@dataclass(frozen=True)
class CalibrationSettings:
    """How a calibration runs.

    Attributes
    ----------
    tracker_frame : bool
        Estimate the tracker's frame in the base frame (else the measurements are in the base frame).
    probe_frame : bool
        6-D poses: estimate the probe's frame on the platform (else it is the platform frame).
    loss : {"huber", "squared"}
    held_out : float
        Fraction of the poses kept out of the fit to measure the calibrated model's error (0: none).
    max_iterations : int
    seed : int
        Which poses are held out.
    """

    tracker_frame: bool = False
    probe_frame: bool = False
    loss: str = "huber"
    held_out: float = 0.2
    max_iterations: int = 50
    seed: int = 0

    def __post_init__(self):
        if self.loss not in ("huber", "squared"):
            raise InputError(f"expected 'huber' or 'squared', got {self.loss!r}", argument="loss")
        if not 0.0 <= self.held_out < 1.0:
            raise InputError(f"expected a fraction in [0, 1), got {self.held_out}", argument="held_out")
        if self.max_iterations < 1:
            raise InputError(f"expected at least 1, got {self.max_iterations}", argument="max_iterations")


@dataclass
class CalibrationResult:
    """A calibration's estimate.

    Attributes
    ----------
    model : CalibrationModel
    theta : (p,) ndarray
        All parameters; the ones not identified keep their drawing value.
    std : (p,) ndarray
        Standard deviation of each identified parameter, NaN for the others.
    identified : (r,) int ndarray
        Indices of the identified parameters.
    confounded : dict
        Name of each parameter kept at its drawing value -> the identified parameters it cannot be told apart
        from (largest share first).
    poses : (N_fit, 6) ndarray
        The fitted poses [m, Gibbs].
    residuals_before, residuals_after : (N_fit, m + n_obs) ndarray
        Residuals of the fitted poses with the drawing's parameters (the poses fitted alone) and the estimate,
        in their units.
    held_out_rows : (N_held,) int ndarray
    held_out_error_m, held_out_error_before_m : float or None
        RMS position error [m] of the held-out poses solved from their readings, calibrated and with the
        drawing's parameters (None without held-out poses).
    observability : dict
        ``O1`` (smallest singular value of the scaled, pose-reduced Jacobian of the identified parameters),
        ``O4`` (their product to the power 1/r), ``condition``.
    variance_factor : float
        Weighted residual sum of squares over the degrees of freedom (about 1 when the noise model is right).
    iterations : int
    seconds : float
    """

    model: CalibrationModel
    theta: np.ndarray
    std: np.ndarray
    identified: np.ndarray
    confounded: dict
    poses: np.ndarray
    residuals_before: np.ndarray
    residuals_after: np.ndarray
    held_out_rows: np.ndarray
    held_out_error_m: float
    held_out_error_before_m: float
    held_out_angle_rad: float
    observability: dict
    variance_factor: float
    iterations: int
    seconds: float
    measurements: Measurements = None

    @property
    def parameters(self):
        """{name: value} of every parameter."""
        return dict(zip(self.model.names, self.theta.tolist()))

    def summary(self):
        """The ``calibration.json`` content (plain data)."""
        names = self.model.names
        std = {n: (None if not np.isfinite(s) else float(s)) for n, s in zip(names, self.std)}
        m = self.model.m
        tracker_rows = self.residuals_after[:, m:]
        return jsonable({
            "model": self.model.model.spec.name,
            "kind": self.model.kind,
            "parameters": self.parameters,
            "nominal": dict(zip(names, self.model.nominal.tolist())),
            "std": std,
            "identified": [names[i] for i in self.identified],
            "not_identifiable": {n: {"kept_at": float(self.theta[names.index(n)]), "confounded_with": c,
                                     "reason": _words(n, c)} for n, c in self.confounded.items()},
            "observability": self.observability,
            "variance_factor": self.variance_factor,
            "poses_fitted": int(len(self.poses)),
            "poses_held_out": int(len(self.held_out_rows)),
            "held_out_error_m": self.held_out_error_m,
            "held_out_error_before_m": self.held_out_error_before_m,
            "held_out_angle_rad": self.held_out_angle_rad,
            "residuals": {
                "rms_before": _rms_parts(self.residuals_before, m, self.model.kind),
                "rms_after": _rms_parts(self.residuals_after, m, self.model.kind),
                "per_pose_tracker_m": np.linalg.norm(_positions(tracker_rows, self.model.kind), axis=1).tolist(),
                "per_leg_rms_after": np.sqrt(np.mean(self.residuals_after[:, :m] ** 2, axis=0)).tolist(),
            },
            "iterations": self.iterations,
            "seconds": self.seconds,
        })

    def plot(self, path=None):
        """Residuals before and after, per pose: tracker position error [um] and the readings' RMS."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        m, kind = self.model.m, self.model.kind
        fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        for res, label in ((self.residuals_before, "drawing"), (self.residuals_after, "calibrated")):
            axes[0].semilogy(np.linalg.norm(_positions(res[:, m:], kind), axis=1) * 1e6, "o-", ms=3, label=label)
            axes[1].semilogy(np.sqrt(np.mean(res[:, :m] ** 2, axis=1)) * 1e6, "o-", ms=3, label=label)
        axes[0].set_ylabel("tracker position residual [um]")
        axes[1].set_ylabel("readings' RMS residual [um or urad]")
        axes[1].set_xlabel("measured pose")
        for ax in axes:
            ax.grid(True, which="both", alpha=0.3)
            ax.legend()
        fig.suptitle(f"calibration of {self.model.model.spec.name}: residuals per pose")
        fig.tight_layout()
        if path is not None:
            fig.savefig(path, dpi=110)
            plt.close(fig)
        return fig


def _positions(tracker_rows, kind):
    """(N, 3 or 3T) position parts of tracker residual rows, as (N * T, 3) blocks per pose joined: (N, 3T)."""
    return tracker_rows[:, :3] if kind == "pose" else tracker_rows


def _rms_parts(res, m, kind):
    out = {"readings": float(np.sqrt(np.mean(res[:, :m] ** 2)))}
    if kind == "pose":
        out["position_m"] = float(np.sqrt(np.mean(np.sum(res[:, m:m + 3] ** 2, axis=1))))
        out["angle_rad"] = float(np.sqrt(np.mean(np.sum(res[:, m + 3:] ** 2, axis=1))))
    else:
        t = (res.shape[1] - m) // 3
        out["position_m"] = float(np.sqrt(np.mean(np.sum(res[:, m:].reshape(-1, t, 3) ** 2, axis=2))))
    return out


def _words(name, partners):
    if not partners:
        return f"{name} does not change what the measurements show: kept at its drawing value"
    return (f"{name} cannot be told apart from {', '.join(partners)} (together they change the measurements "
            "the same way): kept at its drawing value")


_PREFERENCE = ("encoders", "tracker", "probe", "targets", "fixture", "geometry")


def reduced_jacobian(rx, rt, scale):
    """The parameters' Jacobian with each pose's own directions projected out, columns scaled: (N k, p).

    Parameters
    ----------
    rx : (N, k, 6) ndarray
        Each pose's residual Jacobian in its pose (rows already divided by their noise).
    rt : (N, k, p) ndarray
        In the parameters.
    scale : (p,) ndarray
        Each parameter's prior error [its unit].
    """
    blocks = []
    for jx, jt in zip(rx, rt):
        q, _ = np.linalg.qr(jx)
        blocks.append((jt - q @ (q.T @ jt)) * scale)
    return np.vstack(blocks)


def identifiable_set(cal, reduced):
    """Which parameters the data identify, and what each of the others is confounded with.

    Parameters
    ----------
    cal : CalibrationModel
    reduced : (rows, p) ndarray
        The scaled, pose-reduced Jacobian (each pose's own directions projected out, columns scaled by their prior error).

    Returns
    -------
    identified : (r,) int ndarray
        In parameter order.
    confounded : dict
        Name -> list of up to four identified parameters' names (the largest shares of its column).
    """
    order = [i for group in _PREFERENCE for i in cal.indices(group)]
    norms = np.linalg.norm(reduced, axis=0)
    basis, accepted, confounded = [], [], {}
    for i in order:
        column = reduced[:, i]
        if norms[i] <= 1e-12 * max(norms.max(), 1e-300):
            confounded[cal.names[i]] = []
            continue
        rest = column / norms[i]
        for b in basis:
            rest = rest - (b @ rest) * b
        for b in basis:  # twice is enough (Kahan)
            rest = rest - (b @ rest) * b
        size = np.linalg.norm(rest)
        if size > IDENTIFIABLE:
            basis.append(rest / size)
            accepted.append(i)
        else:
            coef, *_ = np.linalg.lstsq(reduced[:, accepted], column, rcond=None)
            share = np.abs(coef) * np.linalg.norm(reduced[:, accepted], axis=0)
            top = np.argsort(-share)[:4]
            confounded[cal.names[i]] = [cal.names[accepted[j]] for j in top if share[j] > 1e-3 * share.max()]
    return np.array(sorted(accepted), dtype=int), confounded


def structurally_identifiable(cal, sigma, count=120, seed=0):
    """The parameters that varied enough poses would identify: :func:`~srspm_ctrl.calibration.estimation.identifiable_set` at ``count`` valid poses
    drawn from the model's workspace box (noise-free measurements), whatever the data at hand."""
    centre, half = cal.model.mechanism.workspace
    draws = centre + half * np.random.default_rng(seed).uniform(-1.0, 1.0, (8 * count, 6))
    if cal.fixture is not None:  # poses the fixture can hold
        draws = held_poses(draws, cal.fixture)
    ok = np.asarray(cal.pose_ok.map(len(draws))(draws.T)).ravel() > 0
    poses = draws[ok][:count]
    reading, tracker = cal.predict(poses, cal.nominal)
    _, rx, rt = cal.evaluate(poses, cal.nominal, reading, tracker, sigma)
    return identifiable_set(cal, reduced_jacobian(rx, rt, cal.scale))[0]


def _huber_weights(r):
    a = np.abs(r)
    return np.where(a <= HUBER, 1.0, HUBER / np.maximum(a, 1e-300))


def _solve(cal, meas, x, theta, free, settings, progress=None):
    """Least squares, then (Huber loss) reweighted from its solution: ``(x, theta, iterations, r, r_x, r_theta)``
    (the weighted residuals and their Jacobians at the estimate, all parameters' columns)."""
    x, theta, iterations, r, rx, rt = _levenberg_marquardt(cal, meas, x, theta, free, settings, False, progress)
    if settings.loss == "huber":
        x, theta, more, r, rx, rt = _levenberg_marquardt(cal, meas, x, theta, free, settings, True, progress,
                                                         iterations)
        iterations += more
    return x, theta, iterations, r, rx, rt


def _levenberg_marquardt(cal, meas, x, theta, free, settings, huber, progress=None, done=0):
    """Levenberg-Marquardt on the poses and the free parameters (Huber weights when ``huber``)."""
    sigma = meas.sigma()
    lam = 1e-6
    weights = np.ones((len(x), cal.m + cal.n_obs))

    def cost(r, w):
        return float(np.sum(w * r * r))

    r, rx, rt = cal.evaluate(x, theta, meas.readings, meas.observed, sigma)
    iterations = 0
    for iterations in range(1, settings.max_iterations - done + 1):
        if huber:
            weights = _huber_weights(r)
        sw = np.sqrt(weights)
        jx, jt, rr = rx * sw[:, :, None], rt[:, :, free] * sw[:, :, None], r * sw
        p = jt.shape[2]
        a = jx.transpose(0, 2, 1) @ jx
        b = jx.transpose(0, 2, 1) @ jt
        flat = jt.reshape(-1, p)
        c = flat.T @ flat
        gx, gt = (jx.transpose(0, 2, 1) @ rr[:, :, None])[:, :, 0], flat.T @ rr.ravel()
        current = cost(r, weights)
        improved = False
        for _ in range(30):
            ad = a + lam * np.einsum("nii->ni", a)[:, :, None] * np.eye(6) + 1e-30 * np.eye(6)
            ainv = np.linalg.inv(ad)
            b_flat = b.reshape(-1, p)
            schur = c + lam * np.diag(np.diag(c)) - b_flat.T @ (ainv @ b).reshape(-1, p)
            rhs = -gt + b_flat.T @ (ainv @ gx[:, :, None]).ravel()
            try:
                dt = np.linalg.solve(schur, rhs)
            except np.linalg.LinAlgError:
                lam *= 10
                continue
            dx = -(ainv @ (gx + b @ dt)[:, :, None])[:, :, 0]
            theta_new = theta.copy()
            theta_new[free] += dt
            x_new = x + dx
            r_new, rx_new, rt_new = cal.evaluate(x_new, theta_new, meas.readings, meas.observed, sigma)
            if np.all(np.isfinite(r_new)) and cost(r_new, weights) < current:
                step = max(np.max(np.abs(dt) / cal.scale[free]) if dt.size else 0.0, np.max(np.abs(dx)) / 1e-3)
                x, theta, r, rx, rt = x_new, theta_new, r_new, rx_new, rt_new
                lam = max(lam / 10, 1e-12)
                improved = True
                break
            lam *= 10
        if progress is not None:
            progress(done + iterations, cost(r, weights))
        if not improved or step < 1e-6 or (current - cost(r, weights)) < 1e-6 * current:
            break
    return x, theta, iterations, r, rx, rt


def _schur(rx, rt):
    """The information of the parameters with the poses eliminated: ``C - sum_k B_k' A_k^-1 B_k``."""
    p = rt.shape[2]
    a = rx.transpose(0, 2, 1) @ rx
    b = rx.transpose(0, 2, 1) @ rt
    flat = rt.reshape(-1, p)
    return flat.T @ flat - b.reshape(-1, p).T @ (np.linalg.inv(a) @ b).reshape(-1, p)


def _covariance(r, rx, rt, n_free, huber):
    """Covariance of the free parameters and the variance factor (Huber's M-estimator covariance
    ``sum psi^2 / dof / mean(psi')^2 (J'J)^-1``; ``psi(r) = r`` for least squares, the factor then ``SSR / dof``)."""
    psi = np.clip(r, -HUBER, HUBER) if huber else r
    slope = float(np.mean(np.abs(r) <= HUBER)) if huber else 1.0
    dof = max(r.size - 6 * len(r) - n_free, 1)
    variance = float(np.sum(psi * psi) / dof) / max(slope, 1e-12) ** 2
    return np.linalg.pinv(_schur(rx, rt)) * variance, variance


def _gauss_newton(evaluate, x0, tol=1e-12, iterations=40):
    """Poses (N, 6) minimising each pose's ``|r|`` by Gauss-Newton from ``x0``, each step halved until ``|r|``
    decreases (an iterate where the inverse kinematics is undefined is never taken).

    ``evaluate(x) -> (r (N, k), dr/dx (N, k, 6))``. Poses that do not converge stay at their best iterate.
    """
    x = np.array(x0, dtype=float)
    r, jac = evaluate(x)

    def size(res):
        return np.where(np.all(np.isfinite(res), axis=1), np.linalg.norm(res, axis=1), np.inf)

    current = size(r)
    active = np.isfinite(current) & (current > tol)
    for _ in range(iterations):
        active &= np.all(np.isfinite(jac), axis=(1, 2))
        if not active.any():
            break
        dx = np.zeros_like(x)
        dx[active] = -np.einsum("nij,nj->ni", np.linalg.pinv(jac[active]), r[active])
        step = np.ones(len(x))
        for _ in range(12):
            trial = x + step[:, None] * dx
            r_t, jac_t = evaluate(trial)
            size_t = size(r_t)
            better = active & (size_t < current)
            if not (active & ~better).any():
                break
            step[active & ~better] *= 0.5
        gain = np.where(better, current - size_t, 0.0)
        x[better], r[better], jac[better], current[better] = trial[better], r_t[better], jac_t[better], size_t[better]
        active &= (gain > 1e-10 * current) & (current > tol)
    return x


def _fit_poses(cal, meas, theta, x0):
    """The poses alone (parameters fixed) from ``x0``: (x, residuals in their units)."""
    sigma = meas.sigma()

    def evaluate(x):
        return cal.evaluate(x, theta, meas.readings, meas.observed, sigma, parameters=False)

    x = _gauss_newton(evaluate, x0, tol=0.0)
    r, _, _ = cal.evaluate(x, theta, meas.readings, meas.observed, sigma)
    return x, r * sigma


def _start_poses(cal, meas):
    """A first guess of each pose: the 6-D measurement itself, the targets' best rigid fit (Kabsch), or (a fixture,
    no tracker) the forward kinematics of the readings with the drawing's numbers from the home pose."""
    if cal.kind == "pose":
        return meas.observed.copy()
    if cal.kind == "fixture":
        home = np.tile(cal.model.mechanism.home, (len(meas), 1))
        return pose_from_readings(cal, cal.nominal, meas.readings, home)
    out = []
    local = cal.targets
    for row in meas.observed:
        seen = row.reshape(-1, 3)
        if len(seen) < 3:
            out.append(np.concatenate([seen.mean(axis=0) - local.mean(axis=0), np.zeros(3)]))
            continue
        a, b = local - local.mean(axis=0), seen - seen.mean(axis=0)
        u, _, vt = np.linalg.svd(b.T @ a)
        d = np.sign(np.linalg.det(u @ vt))
        rot = u @ np.diag([1, 1, d]) @ vt
        out.append(np.concatenate([seen.mean(axis=0) - rot @ local.mean(axis=0), rotation_to_gibbs(rot)]))
    return np.array(out)


def pose_from_readings(cal, theta, readings, x0):
    """The poses (N, 6) whose predicted readings are ``readings`` (N, m): Gauss-Newton from ``x0`` (the forward
    kinematics a controller does), each step halved until the readings' error decreases.

    Poses where it does not reach the readings stay at their best iterate.
    """
    def evaluate(x):
        pred, jac = cal.readings(x, theta)
        return pred - readings, jac

    return _gauss_newton(evaluate, x0)


def _held_out_error(cal, theta, meas):
    """RMS position error [m] and orientation error [rad] of poses solved from their readings alone."""
    if not len(meas):
        return None, None
    x = pose_from_readings(cal, theta, meas.readings, _start_poses(cal, meas))
    _, tracker = cal.predict(x, theta)
    if cal.kind == "pose":
        errors = np.linalg.norm(tracker[:, :3] - meas.observed[:, :3], axis=1)
        angle = float(np.sqrt(np.mean(orientation_error(tracker[:, 3:6], meas.observed[:, 3:6]) ** 2)))
    else:
        errors = np.linalg.norm((tracker - meas.observed).reshape(len(meas), -1, 3), axis=2).ravel()
        angle = None
    return float(np.sqrt(np.mean(errors ** 2))), angle


REACH_SLACK = 0.01
"""How far beyond an actuator's stroke a measured pose may lie on the nominal model [m or rad] (the drawing may be
that wrong) before it is refused as outside the machine's reach."""


def _check_reach(cal, meas, x):
    """Refuse a measured pose the nominal machine cannot reach: its inverse kinematics undefined, or an actuator
    beyond its stroke by more than :data:`REACH_SLACK`; the message names the pose (its row in the file) and the
    leg. Joint cones are not checked (the real machine was there)."""
    model = cal.model
    margins = np.asarray(cal.pose_margins.map(len(x))(np.asarray(x).T), dtype=float).T
    kinds = model.limit_kinds
    bad = np.zeros(margins.shape, dtype=bool)
    for j, (what, _) in enumerate(model.margin_names):
        if what == "reach":
            bad[:, j] = ~(margins[:, j] > 0)
        elif kinds[what] == "stroke":
            bad[:, j] = ~(margins[:, j] >= -REACH_SLACK)
    rows = np.flatnonzero(bad.any(axis=1))
    if rows.size:
        row = int(rows[0])
        index = int(np.flatnonzero(bad[row])[0])
        what = ("out of reach" if model.margin_names[index][0] == "reach"
                else f"beyond its stroke by {-margins[row, index]:.4g}")
        raise KinematicsError(f"{meas.source or 'measurements'}: measured pose {meas.rows[row]} is outside the "
                              f"machine's reach ({what}): {model.describe_margin(index)}")


def calibrate(measurements, model, settings=None, progress=None, out_dir=None, **options):
    """Calibrate a model's geometry and encoders from measured poses.

    Parameters
    ----------
    measurements : Measurements or str or Path
        The measured poses, or a measurements table (:func:`~srspm_ctrl.calibration.measurements.read_measurements`).
    model : Model or str
        The nominal model (a shipped name or a model file).
    settings : CalibrationSettings, optional
    progress : callable, optional
        ``progress(iteration, cost)`` after each Levenberg-Marquardt iteration.
    out_dir : str or Path, optional
        Also write ``calibrated.yaml``, ``calibration.json`` and ``calibration.png`` there (:func:`~srspm_ctrl.calibration.estimation.write_calibration`).
    **options
        Fields of :class:`~srspm_ctrl.calibration.estimation.CalibrationSettings` (``tracker_frame=True``, ``held_out=0.3``, ...).

    Returns
    -------
    CalibrationResult

    Raises
    ------
    InputError
        Too few poses for the parameters the data could identify; a target offset the data cannot observe.
    KinematicsError
        A measured pose the machine cannot reach (the pose and the leg named).
    """
    start = time.perf_counter()
    if settings is None:
        settings = CalibrationSettings(**options)
    elif options:
        settings = CalibrationSettings(**{**settings.__dict__, **options})
    if isinstance(model, (str, Path)):
        model = load_model(model)
    if not isinstance(measurements, Measurements):
        measurements = read_measurements(measurements, model.n_actuators)
    meas = measurements
    if meas.readings.shape[1] != model.n_actuators:
        raise InputError(f"{meas.readings.shape[1]} readings per pose, the model has {model.n_actuators} actuators",
                         argument="measurements")
    cal = CalibrationModel(model, meas.kind, meas.targets if meas.kind == "targets" else None,
                           settings.tracker_frame, settings.probe_frame, meas.fixture)
    rng = np.random.default_rng(settings.seed)
    n = len(meas)
    n_held = int(np.floor(settings.held_out * n))
    rows = rng.permutation(n)
    held, fit_rows = np.sort(rows[:n_held]), np.sort(rows[n_held:])
    fit, check = meas.subset(fit_rows), meas.subset(held)
    theta0 = cal.nominal.copy()
    start_poses = _start_poses(cal, fit)
    _check_reach(cal, fit, start_poses)
    x_before, res_before = _fit_poses(cal, fit, theta0, start_poses)
    _check_reach(cal, fit, x_before)
    sigma = fit.sigma()
    _, rx, rt = cal.evaluate(x_before, theta0, fit.readings, fit.observed, sigma)
    identified, confounded = identifiable_set(cal, reduced_jacobian(rx, rt, cal.scale))
    for name, partners in confounded.items():
        group = cal.parameters[cal.names.index(name)].group
        if group in ("targets", "probe", "tracker", "fixture"):
            raise InputError(f"{_words(name, partners)}; the data cannot observe it: measure more varied "
                             "orientations or give it as known", argument="measurements")
    rows_per_pose = cal.m + cal.n_obs
    structural = structurally_identifiable(cal, sigma).size
    needed = int(np.ceil((structural + 1) / (rows_per_pose - 6)))
    if len(fit) < needed:
        raise InputError(f"{len(fit)} poses fitted ({n_held} held out) for {structural} identifiable "
                         f"parameters: at least {needed} are needed (each pose adds {rows_per_pose - 6} equations "
                         "beyond its own 6 unknowns)", argument="measurements")
    x, theta, iterations, r, rx, rt = _solve(cal, fit, x_before, theta0, identified, settings, progress)
    cov, variance = _covariance(r, rx, rt[:, :, identified], identified.size, settings.loss == "huber")
    std = np.full(len(theta), np.nan)
    std[identified] = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    reduced = reduced_jacobian(rx, rt, cal.scale)[:, identified]
    singular = np.linalg.svd(reduced, compute_uv=False)
    observability = {"O1": float(singular[-1]), "O4": float(np.exp(np.mean(np.log(singular)))),
                     "condition": float(singular[0] / singular[-1])}
    error_after, angle_after = _held_out_error(cal, theta, check)
    error_before, _ = _held_out_error(cal, theta0, check)
    result = CalibrationResult(
        model=cal, theta=theta, std=std, identified=identified, confounded=confounded, poses=x,
        residuals_before=res_before, residuals_after=r * sigma, held_out_rows=held, held_out_error_m=error_after,
        held_out_error_before_m=error_before, held_out_angle_rad=angle_after, observability=observability,
        variance_factor=variance, iterations=iterations, seconds=time.perf_counter() - start, measurements=meas)
    if out_dir is not None:
        write_calibration(result, out_dir)
    return result


def calibrated_spec(result):
    """The model file's content (a dict) with the calibrated geometry and encoders."""
    cal = result.model
    data = cal.model.spec.to_dict()
    held = cal.family.geometry_held(cal.model.spec)
    for key, value in {**cal.geometry_of(result.theta), **held}.items():
        section, leaf = key.split(".")
        part = dict(data[section])
        if leaf == "points":
            part.pop("radius", None)
            part.pop("pair_angle", None)
        if leaf == "lengths":
            part.pop("length", None)
        part[leaf] = np.asarray(value).tolist()
        data[section] = part
    names = cal.names
    m = cal.m
    data["encoders"] = {"offset": [float(result.theta[names.index(f"encoders.offset[{i}]")]) for i in range(m)],
                        "scale": [float(result.theta[names.index(f"encoders.scale[{i}]")]) for i in range(m)]}
    data["name"] = f"{cal.model.spec.name}_calibrated"
    data["description"] = (f"{cal.model.spec.name} calibrated from {len(result.poses)} measured poses "
                           f"({result.measurements.source if result.measurements else 'measurements'})")
    return _without_nones(data)


def _without_nones(value):
    if isinstance(value, dict):
        return {k: _without_nones(v) for k, v in value.items() if v is not None and not (isinstance(v, dict) and not
                                                                                         _without_nones(v))}
    return value


def write_calibration(result, out_dir, plots=True):
    """Write ``calibrated.yaml``, ``calibration.json`` and ``calibration.png`` into ``out_dir``.

    The folder must be new, empty or an earlier calibration's (its files are then replaced together).

    Returns
    -------
    list of Path
    """
    data = calibrated_spec(result)
    ModelSpec.from_dict(data, file=Path(out_dir) / "calibrated.yaml")  # what is written loads as a model

    def write(folder):
        (folder / "calibrated.yaml").write_text(
            "# Written by srspm-ctrl calibrate: the nominal model with the calibrated geometry and encoders.\n"
            "# calibration.json gives each parameter's standard deviation and what could not be identified.\n"
            + yaml.safe_dump(data, sort_keys=False, width=110, default_flow_style=None))
        (folder / "calibration.json").write_text(json.dumps(result.summary(), indent=2) + "\n")
        files = [folder / "calibrated.yaml", folder / "calibration.json"]
        if plots:
            result.plot(folder / "calibration.png")
            files.append(folder / "calibration.png")
        return files

    return write_run(Path(out_dir), write, marker=MARKERS["calibrate"])
