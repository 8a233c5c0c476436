"""Computed-torque control: feedback linearisation plus PD (report chapter 7).

Two variants share one controller type (``controller: {type: computed_torque}``):

- ``space: actuator`` (the report's): PD on the actuator error, ``theta_d`` from IK of
  ``x_d``, ``thetadot_d`` and ``thetaddot_d`` from the exact IK derivatives;
- ``space: task`` (operational space): PD on the task error.

Both find the pose by Newton-Raphson FK of the measured actuators
(:class:`~srspm_ctrl.control.pose_feedback.PoseFeedback`), get ``xdot`` from ``J xdot = thetadot``
and the efforts from the extended model mapped to task space (the same efforts the actuator-space
mapping gives: the mappings are exact). With an exact model the closed loop obeys
``e'' + K_d e' + K_p e = 0`` in the chosen space.
"""

from dataclasses import dataclass

from functools import cached_property

import casadi as ca

from ..core.casadi_tools import named_function
from ..dynamics.kinematics import NEWTON, PoseNewton
from ..errors import SpecError
from ..spec.schema import setting
from .gains import Gains, gain_layout, spectral_radius
from .pose_feedback import PoseFeedback, PoseFeedbackSettings

__all__ = ["ComputedTorque", "ComputedTorqueSettings", "CONTROL_SPACES", "computed_torque_law", "law_function", "pd_size",
           "embedded_update"]

CONTROL_SPACES = ("actuator", "task")
_GAIN_MAX = 1e8  # K_p up to 1e8 1/s^2 (omega_n = 1e4 rad/s): beyond, the arithmetic, not the loop, decides


@dataclass(frozen=True)
class ComputedTorqueSettings(PoseFeedbackSettings):
    """Settings of :class:`ComputedTorque` (YAML: the ``controller`` section of a tracking scenario)."""

    space: str = setting("actuator", "choice", "where the PD acts: actuator (report) or task (operational space)",
                         choices=CONTROL_SPACES)
    kp: object = setting(None, "gain", "acceleration gain K_p [1/s^2] (not a stiffness), one value or one per "
                                       "axis of the PD (actuator or task coordinate); default 2000 (or from "
                                       "natural_frequency)", per="pd", maximum=_GAIN_MAX)
    kd: object = setting(None, "gain", "rate gain K_d [1/s] (not a damping coefficient), one value or one per "
                                       "axis of the PD; default 2 sqrt(K_p)", per="pd", maximum=_GAIN_MAX)
    natural_frequency: object = setting(None, "gain", "alternative to kp/kd: omega_n [rad/s], one value or one per "
                                                      "axis of the PD", per="pd", maximum=1e4)
    damping: object = setting(None, "gain", "with natural_frequency: damping ratio zeta [-] (default 1)",
                              per="pd", maximum=1e3)

    def check(self, file=None, prefix=""):
        if self.natural_frequency is not None and (self.kp is not None or self.kd is not None):
            raise SpecError("give kp/kd or natural_frequency/damping, not both", file=file,
                            key=self.key_of("natural_frequency", prefix))
        if self.damping is not None and self.natural_frequency is None:
            raise SpecError("damping needs natural_frequency (with kp, give kd)", file=file,
                            key=self.key_of("damping", prefix))

    def axis_count(self, per, model):
        """``"pd"``: the PD's axes, the actuators in actuator space and the task coordinates in task space
        (:func:`pd_size`)."""
        if per == "pd":
            return self.axis_count(self.space, model)
        return super().axis_count(per, model)

    def gains(self, n=6):
        """The :class:`~srspm_ctrl.control.gains.Gains` these settings describe, for ``n`` task coordinates."""
        return Gains.from_values(kp=self.kp, kd=self.kd, natural_frequency=self.natural_frequency,
                                 damping=self.damping, n=n)


def computed_torque_law(model, space, reference, kp, kd, x, theta, thetadot):
    """Computed-torque efforts as SX expressions (feedback linearisation plus PD).

    Both spaces use the task-space inverse dynamics; actuator rates and accelerations map
    through the closed-form IK: ``thetadot = J xdot``, ``thetaddot = J xddot + Jdot xdot``,
    with ``J`` solved by the model's static-pivot LU (:meth:`~srspm_ctrl.dynamics.model.Model.actuator_solver`).

    Parameters
    ----------
    model : Model
    space : {"actuator", "task"}
        Where the PD acts.
    reference : tuple of (6,) SX
        ``(x_d, xdot_d, xddot_d)``.
    kp, kd : SX or DM
        Gains [1/s^2], [1/s]: (n_task,) in task space, (n_actuators,) in actuator space (:func:`pd_size`).
    x : (6,) SX
        Pose from the FK of the measured actuators.
    theta, thetadot : (6,) SX
        Measured actuator positions and rates.

    Returns
    -------
    tau : (6,) SX
        [N or N m].
    theta_d : (6,) SX
        Desired actuator positions.
    """
    tf = model.task_functions
    x_d, xd_d, xdd_d = reference
    # a redundant model's tall J: the rates and the actuator-space PD's accelerations by least squares, the
    # efforts by the model's distribution (inside the inverse dynamics)
    solver = model.actuator_solver(tf["actuator_jacobian"](x))
    xd = solver.solve(thetadot)
    th_d = tf["actuator_coordinates"](x_d)
    if space == "actuator":
        jac_d = tf["actuator_jacobian"](x_d)
        v = (jac_d @ xdd_d + tf["actuator_bias"](x_d, xd_d)) + kd * (jac_d @ xd_d - thetadot) + kp * (th_d - theta)
        xdd = solver.solve(v - tf["actuator_bias"](x, xd))
    else:
        xdd = xdd_d + kd * (xd_d - xd) + kp * (x_d - x)
    return tf["inverse_dynamics"](x, xd, xdd), th_d


_LAW_INPUTS = ("x_d", "xdot_d", "xddot_d", "kp", "kd", "x", "theta", "thetadot")


def pd_size(model, space):
    """How many gains the PD of ``space`` takes: one per task coordinate, or one per actuator in actuator space
    (the same number unless the model is redundantly actuated)."""
    return model.n_actuators if space == "actuator" else model.n_task


def law_function(model, space="actuator"):
    """The computed-torque law as an SX Function of the reference, the gains and the measurements.

    ``(x_d, xdot_d, xddot_d, kp, kd, x, theta, thetadot) -> (tau, theta_d)``: the form exported
    as C (gains as inputs) and counted by ``srspm-ctrl info``.
    """
    def build():
        sizes = (dict.fromkeys(_LAW_INPUTS, model.n_task) | {"theta": model.n_actuators, "thetadot": model.n_actuators}
                 | dict.fromkeys(("kp", "kd"), pd_size(model, space)))
        syms = {name: ca.SX.sym(name, sizes[name]) for name in _LAW_INPUTS}
        tau, th_d = computed_torque_law(model, space, (syms["x_d"], syms["xdot_d"], syms["xddot_d"]), syms["kp"],
                                        syms["kd"], syms["x"], syms["theta"], syms["thetadot"])
        return named_function(f"computed_torque_{space}", list(syms.values()), list(syms), [tau, th_d],
                              ["tau", "theta_d"])

    return model.function_store.function(f"computed_torque_{space}", build)


def embedded_update(model, space="actuator", fk_tol=NEWTON.tol, fk_steps=NEWTON.warm_steps, name="srspm_update",
                    law=None):
    """The controller update with the reference and gains as inputs (MX Function), for embedding.

    ``(x_d, xdot_d, xddot_d, kp, kd, theta, thetadot, x_guess) -> (tau, x, residual, iterations)``:
    pose Newton FK from ``x_guess`` (at most ``fk_steps`` steps; ``residual > fk_tol`` means not
    converged), then the law. A real-time loop feeds ``x`` back as the next ``x_guess``.
    Exported by ``srspm-ctrl codegen``. ``law`` is :func:`law_function`'s result when already built.
    """
    law = law or law_function(model, space)
    ins = {name: ca.MX.sym(name, law.size1_in(law.index_in(name))) for name in _LAW_INPUTS if name != "x"}
    ins["x_guess"] = ca.MX.sym("x_guess", model.n_task)
    x, residual, iterations = PoseNewton(model, fk_tol).unrolled(ins["theta"], ins["x_guess"], fk_steps)
    tau, _ = law(ins["x_d"], ins["xdot_d"], ins["xddot_d"], ins["kp"], ins["kd"], x, ins["theta"], ins["thetadot"])
    return ca.Function(name, list(ins.values()), [tau, x, residual, iterations], list(ins),
                       ["tau", "x", "residual", "iterations"])


class ComputedTorque(PoseFeedback):
    """Computed-torque PD controller (feedback linearisation on the controller's model).

    Parameters
    ----------
    settings : ComputedTorqueSettings, optional
    **options
        Any field of :class:`ComputedTorqueSettings` (``space``, ``kp``, ``kd``,
        ``natural_frequency``, ``damping``, ``rate``, ``tau_limit``, ``fk_tol``, ``fk_max_iter``,
        ``fk_steps``).

    Examples
    --------
    >>> ctrl = ComputedTorque(kp=2000.0, space="actuator").setup(model, circle(), period=1e-3)
    >>> data = ctrl.create_data()
    >>> tau = ctrl.step(data, 0.0, theta, thetadot)
    """

    name = "computed_torque"
    label = "computed torque"
    Settings = ComputedTorqueSettings
    EXTRA_METRICS = ("final_error_m", "predicted_stable", "predicted_spectral_radius")  # prediction, and what it predicts
    RUNTIME_SETTINGS = ("rate", "tau_limit", "kp", "kd", "natural_frequency", "damping")

    @property
    def gains(self):
        """The controller's :class:`~srspm_ctrl.control.gains.Gains` (after
        :meth:`~srspm_ctrl.control.base.Controller.setup`)."""
        self.require_setup()
        return self.settings.gains(pd_size(self.model, self.settings.space))

    @property
    def space(self):
        return self.settings.space

    def parameter_values(self):
        """``[K_p, K_d]`` (:func:`pd_size` each): the gains enter the compiled update as inputs."""
        gains = self.gains
        return gain_layout(pd_size(self.model, self.settings.space)).pack(kp=gains.kp, kd=gains.kd)

    @cached_property
    def law_with_gains(self):
        """The law with the gains as inputs (:func:`law_function`): the same Function ``srspm-ctrl codegen`` exports."""
        return law_function(self.model, self.settings.space)

    def law_parts(self):
        return [self.settings.space]

    def law(self, reference, x, theta, thetadot, params):
        gains = gain_layout(pd_size(self.model, self.settings.space))
        tau, _ = self.law_with_gains(*reference, gains.get(params, "kp"), gains.get(params, "kd"), x, theta, thetadot)
        return tau

    def describe(self):
        return f"{self.settings.space}-space {self.label}"

    @classmethod
    def predicted_spectral_radius(cls, settings, model, rate, delay=0):
        """Largest spectral radius over the axes of the ZOH-sampled error loop with ``settings``' gains."""
        gains = settings.gains(pd_size(model, settings.space))
        return max(spectral_radius(kp, kd, float(rate), delay) for kp, kd in set(zip(gains.kp.tolist(),
                                                                                   gains.kd.tolist())))

    def summary(self, data):
        out = super().summary(data)
        report = self.gains.report()
        out["controller_space"] = self.settings.space
        out["controller"] = {
            "type": self.name,
            "kp": report["kp"],
            "kd": report["kd"],
            "poles": [list(p) for p in report["poles"]],
            "damping": min(a["damping"] for a in report["axes"]),
            "settling_time_s": report["settling_time_s"],
        }
        return out

    def export_functions(self):
        """The update with reference and gains as inputs (see :func:`embedded_update`)."""
        return [embedded_update(self.model, self.settings.space, self.settings.fk_tol, self.fk_steps,
                                law=self.law_with_gains)]
