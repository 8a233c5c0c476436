"""Controllers that find the pose by forward kinematics, then apply a law: the shared part.

The pose comes from Newton-Raphson FK of the measured actuators on the closed-form IK
(:class:`~srspm_ctrl.dynamics.kinematics.PoseNewton`), warm-started from the previous update (the
controller's memory). The whole update (FK with at most ``fk_steps`` Newton steps, the law,
clipping) is one compiled Function; an update that needs more Newton steps is finished in
Python by the same tracker (up to ``fk_max_iter`` in all).
"""

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..build.function_store import plugin_fingerprint
from ..core.casadi_tools import named_function
from ..core.layout import Layout
from ..dynamics.kinematics import NEWTON
from ..dynamics.trackers import TRACKERS
from ..spec.schema import setting
from .base import (UPDATE_INPUTS, UPDATE_OUTPUTS, Controller, ControllerSettings, clip_efforts,
                   friction_feedforward, limit_values)
from .pose_estimate import PoseEstimator

__all__ = ["PoseFeedback", "PoseFeedbackSettings"]


@dataclass(frozen=True)
class PoseFeedbackSettings(ControllerSettings):
    """Forward-kinematics settings of a pose-feedback controller."""

    fk_tol: float = setting(NEWTON.tol, "positive", "Newton-Raphson FK tolerance on the actuator coordinates "
                                                   "[m or rad]", maximum=1e-2)
    fk_max_iter: int = setting(NEWTON.max_iter, "int", "Newton-Raphson FK iteration cap, the compiled steps "
                                                       "included (at least 1: with none the pose never updates)",
                               minimum=1, maximum=1000)
    fk_steps: int = setting(NEWTON.warm_steps, "int", "Newton steps inside the compiled update, warm-started "
                                                      "from the previous period's pose (more continue in Python)",
                            minimum=1, maximum=50)
    friction_compensation: bool = setting(True, "bool", "add the friction of the controller's model at the "
                                                         "measured actuator rates to the efforts (a model without "
                                                         "actuator friction adds nothing)")
    tracker: str = setting("newton", "choice", "root tracker of the FK: newton (compiled steps from the last pose), "
                                               "newton_with_fallback (re-seeded from the nearest branch when Newton "
                                               "fails), nearest_neighbour (every branch at every update) or "
                                               "first_order (Euler steps of the first-order closure, drifts)",
                           choices=TRACKERS)


class PoseFeedback(Controller):
    """Base of FK-then-law controllers; subclasses provide :meth:`law` and may extend :meth:`summary`.

    Memory: the pose estimate ``x`` (n_task,), the FK warm start. ``work``: Newton iterations.
    """

    Settings = PoseFeedbackSettings

    def law(self, reference, x, theta, thetadot, params):  # pragma: no cover - the contract
        """Efforts (n_actuators,) SX from the reference ``(x_d, xdot_d, xddot_d)``, the FK pose ``x``, the
        measurements and the parameter symbol ``params`` (n_params,) whose values are :meth:`parameter_values`."""
        raise NotImplementedError

    def parameter_values(self):
        """Numeric values of the law's ``params`` input (n_params,); default none."""
        return np.zeros(0)

    def runtime_parameters(self):
        """``[law parameters, effort limits (n_actuators, inf where none)]``: the update's ``params`` input."""
        law = np.asarray(self.parameter_values(), dtype=float).ravel()
        return Layout([("law", law.size), ("limit", self.model.n_actuators)]).pack(
            law=law, limit=limit_values(self.tau_limit, self.model.n_actuators))

    def _build(self):
        model = self.model
        self.n_memory = model.n_task
        self.tracker = PoseEstimator(model, self.settings.tracker, self.settings.fk_tol, self.settings.fk_max_iter)
        self.fk_steps = int(min(self.settings.fk_steps, self.settings.fk_max_iter))
        n_law = np.asarray(self.parameter_values(), dtype=float).size
        self.parameter_layout = Layout([("law", n_law), ("limit", model.n_actuators)])
        self.parameters = self.runtime_parameters()
        self.law_function = self._law_function(n_law)
        t = ca.MX.sym("t")
        theta = ca.MX.sym("theta", model.n_actuators)
        thetadot = ca.MX.sym("thetadot", model.n_actuators)
        memory = ca.MX.sym("memory", self.n_memory)
        params = ca.MX.sym("params", self.parameters.size)
        x, residual, iterations, converged = self.tracker.unrolled(theta, memory, self.fk_steps)
        x_d, xd_d, xdd_d = self.reference.function(t)
        par = self.parameter_layout.unpack(params)
        tau = self.law_function(x_d, xd_d, xdd_d, x, theta, thetadot, par["law"])
        tau = tau + friction_feedforward(model, self.settings.friction_compensation, x, thetadot)
        clipped_tau, clipped = clip_efforts(tau, par["limit"])  # the limits are inputs too
        theta_d = model.task_functions["actuator_coordinates"](x_d)
        finite = ca.sum1(ca.fabs(ca.vertcat(tau, x)) < np.inf) == model.n_actuators + model.n_task
        ok = ca.logic_and(converged, finite)
        self.update = ca.Function(f"update_{self.law_function.name()}", [t, theta, thetadot, memory, params],
                                  [clipped_tau, x, ok, clipped, x_d, theta_d, iterations],
                                  list(UPDATE_INPUTS), list(UPDATE_OUTPUTS))

    def law_parts(self):
        """What :meth:`law` reads besides the model and the ``params`` input (plain data), or None.

        With a list the law's Function is kept in the model's
        :attr:`~srspm_ctrl.dynamics.model.Model.function_store` under it (a later process loads it);
        None (the default, for a law that may read anything) builds it every time. Only a class that
        defines both :meth:`law` and this method is stored (its subclasses are built every time: they may
        change what the law calls); a plug-in's package source is part of the key.
        """
        return None

    def _law_function(self, n_params):
        """:meth:`law` as an SX Function ``(x_d, xdot_d, xddot_d, x, theta, thetadot, params) -> tau``."""
        parts, cls = self.law_parts(), type(self)
        # stored only for the class that defines both (a subclass may change what an inherited law calls), with
        # a plug-in's package source in the key
        code = plugin_fingerprint(cls) if "law" in vars(cls) and "law_parts" in vars(cls) else None
        if parts is None or code is None:
            return self._build_law_function(n_params)
        return self.model.function_store.function(
            f"{self.name}_law", lambda: self._build_law_function(n_params),
            parts=[cls.__module__, cls.__qualname__, code, int(n_params), *parts])

    def _build_law_function(self, n_params):
        n, m = self.model.n_task, self.model.n_actuators
        syms = [ca.SX.sym(k, n) for k in ("x_d", "xdot_d", "xddot_d", "x")]
        theta, thetadot = ca.SX.sym("theta", m), ca.SX.sym("thetadot", m)
        params = ca.SX.sym("params", n_params)
        tau = self.law(tuple(syms[:3]), syms[3], theta, thetadot, params)
        return named_function(f"{self.name}_law_{self.model.spec.name}", [*syms, theta, thetadot, params],
                              ["x_d", "xdot_d", "xddot_d", "x", "theta", "thetadot", "params"], [tau], ["tau"])

    @property
    def loop_update(self):
        """The compiled update, unless the tracker finds the pose in Python before it (then the loop calls :meth:`step`)."""
        return self.update if self.tracker.prior is None else None

    def initial_memory(self, x_estimate):
        self.tracker.reset()
        return np.asarray(x_estimate, float).reshape(self.model.n_task)

    def step(self, data, t, theta, thetadot):
        """Efforts at ``t`` [s]; an FK that needs more compiled steps is continued by the Python tracker.

        Raises
        ------
        KinematicsError
            The FK did not converge within ``fk_max_iter`` (names the time and the actuators).
        """
        self.require_setup()
        start = time.perf_counter()
        out = self.tracker.update(lambda memory: self.evaluate_update(t, theta, thetadot, memory), theta,
                                  data.memory, t)
        self.record(data, out, time.perf_counter() - start)
        return out["tau"].copy()

    def summary(self, data):
        return self.tracker.summarise(super().summary(data))

