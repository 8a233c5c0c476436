"""The controller protocol: settings, then setup, then step (model and data apart).

New controllers extend :class:`Controller` and register the class
(:func:`srspm_ctrl.plugins.register_controller` or the entry-point group
``srspm_ctrl.controllers``); tracking scenarios then name them as ``controller: {type: NAME, ...}``.

The life of a controller:

1. ``ctrl = MyController(settings)`` or ``MyController(kp=..., ...)``: settings only, validated
   (:class:`ControllerSettings` subclass); nothing is built or compiled.
2. ``ctrl.setup(model, reference, period)``: builds its CasADi Functions for the controller's
   model, the reference trajectory and the control period [s] (None: continuous), and compiles
   them. After this the controller is read-only.
3. ``data = ctrl.create_data(x_estimate)``: the mutable part (warm starts, counters, timings),
   like Pinocchio's ``model.createData()``; a closed loop reads it but never writes it.
4. ``tau = ctrl.step(data, t, theta, thetadot)``: one update from the measured actuators.

Optionally, ``Controller.update`` is one CasADi Function of a whole update that the closed
loop compiles into its loop of control periods (see :data:`UPDATE_INPUTS` and
:data:`UPDATE_OUTPUTS`); a period whose ``ok`` output is 0 is redone through :meth:`Controller.step`.
"""

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..build.codegen import compile_functions
from ..core.casadi_tools import BufferedFunction
from ..errors import InputError, InputTypeError, NumericalError, SpecError, short
from ..spec.schema import Settings, setting
from ..trajectories.base import for_task

__all__ = [
    "Controller",
    "ControllerSettings",
    "ControllerData",
    "QPParts",
    "UPDATE_INPUTS",
    "UPDATE_OUTPUTS",
    "clip_efforts",
    "limit_values",
]

UPDATE_INPUTS = ("t", "theta", "thetadot", "memory", "params")
"""Inputs of ``Controller.update``: time [s], measured actuators (n_actuators,) and rates, the memory
(n_memory,) and the controller's numeric parameters (n_params,: gains and the like, inputs rather than
constants so that one compiled loop serves every value)."""
UPDATE_OUTPUTS = ("tau", "memory_next", "ok", "clipped", "x_ref", "theta_ref", "work")
"""Outputs: efforts after the limits (n_actuators,), the next memory, 1 when the update is valid
(else the period is redone by :meth:`Controller.step`), how many efforts were clipped, the reference
pose (n_task,) and actuators (n_actuators,), and a work count (e.g. Newton iterations)."""


def effort_limits(limit, model):
    """The effort limits (n_actuators,) of a ``tau_limit`` setting, or None.

    Without a setting, a model whose motors have a current limit is limited at its effort, ``G K_t i_max``
    (:attr:`~srspm_ctrl.mechanisms.actuation.Actuation.effort_limit`): a controller never commands more
    current than the drive gives.
    """
    if limit is None:
        limit = model.actuation.effort_limit
    return None if limit is None else np.broadcast_to(np.asarray(limit, float), (model.n_actuators,))


def _refuse_argument(key, reason):
    raise InputError(reason, argument=key)


def friction_feedforward(model, compensate, x, thetadot):
    """The efforts (n_actuators,) CasADi that cancel ``model``'s friction and passive-joint damping at the pose
    ``x`` and the measured rates ``thetadot``.

    Zero when ``compensate`` is false or the model has neither
    (:meth:`~srspm_ctrl.dynamics.model.Model.resisting_efforts_expression`, with the task rates solved from
    ``thetadot``).
    """
    actuation = model.actuation
    if not (compensate and (actuation.has_friction or actuation.has_passive_damping)):
        return ca.DM.zeros(model.n_actuators)
    xdot = (model.actuator_solver(model.task_functions["actuator_jacobian"](x)).solve(thetadot)
            if actuation.has_passive_damping else ca.DM.zeros(model.n_task))  # only the damping needs the rates
    return model.resisting_efforts_expression(x, xdot, thetadot)


@dataclass(frozen=True)
class ControllerSettings(Settings):
    """Settings every controller has: the control rate and the actuator limits."""

    rate: float = setting(1000.0, "nonnegative", "control rate [Hz] with zero-order hold; 0 = continuous "
                                                 "(the law evaluated inside the plant's right-hand side)",
                          maximum=1e6, unit="Hz")
    tau_limit: object = setting(None, "gain", "symmetric actuator effort limits [N or N m], one value or one "
                                              "per actuator; efforts beyond are clipped and counted",
                                maximum=1e12, per="actuator")

    @property
    def period(self):
        """Control period [s], or None for continuous control."""
        return 1.0 / self.rate if self.rate else None


@dataclass
class ControllerData:
    """What changes while a controller runs (its warm start, counters and timings).

    Attributes
    ----------
    memory : (n_memory,) ndarray
        The controller's state between updates (e.g. the FK warm start).
    updates : int
    clip_count : int
        Number of (update, actuator) pairs that were clipped.
    work : list of int
        The work count of each update (e.g. Newton iterations).
    update_time_s : float
        Wall time spent in Python-driven updates [s].
    last_reference : tuple of ndarray or None
        ``(x_ref, theta_ref)`` of the last update.
    stats : dict
        Controller-specific statistics.
    """

    memory: np.ndarray
    updates: int = 0
    clip_count: int = 0
    work: list = field(default_factory=list)
    update_time_s: float = 0.0
    last_reference: tuple = None
    stats: dict = field(default_factory=dict)


def clip_efforts(tau, limit):
    """``(clipped tau, number clipped)`` of CasADi efforts under symmetric limits (None: no limit; inf entries: none).

    ``limit`` may be numbers or a symbol (a runtime parameter of the update).
    """
    if limit is None:
        return tau, ca.DM(0)
    if not isinstance(limit, (ca.MX, ca.SX)):
        limit = ca.DM(limit)
    return ca.fmin(ca.fmax(tau, -limit), limit), ca.sum1(ca.fabs(tau) > limit)


def limit_values(limit, n):
    """Symmetric effort limits as numbers (n,), inf where there is none."""
    return np.full(n, np.inf) if limit is None else np.broadcast_to(np.asarray(limit, float), (n,)).copy()


@dataclass(frozen=True)
class QPParts:
    """An update split around its convex QP ``min 0.5 z'H z + g'z, lbx <= z <= ubx, lba <= A z <= uba``.

    Attributes
    ----------
    builder : casadi.Function
        :data:`UPDATE_INPUTS` -> ``(h (n_z, n_z), g (n_z), lbx (n_z), ubx (n_z), carry, a (n_rows, n_z), lba (n_rows),
        uba (n_rows))``, all dense (column-major).
    finisher : casadi.Function
        ``(z, h, g, lbx, ubx, carry, memory, params, a, lba, uba, lam_x, lam_a)`` -> :data:`UPDATE_OUTPUTS`
        followed by ``qp_ok``: it judges the solution (a non-finite ``z`` is refused) and falls back when refused.
    n_z, n_rows : int
        The QP's variables and general constraints.
    warm_start : bool
        Whether a solver may start from the previous period's active set.
    """

    builder: object
    finisher: object
    n_z: int
    n_rows: int
    warm_start: bool = True


class Controller:
    """Base class of controllers: extend it, then register the class.

    Notes
    -----
    A plug-in provides:

    name : str
        Registry key, the value of ``controller.type``.
    Settings : type
        A frozen dataclass deriving from :class:`ControllerSettings` (fields declared with
        :func:`~srspm_ctrl.spec.schema.setting`): the one place the defaults live, read from YAML and
        from keywords alike.
    _build(self)
        Called by :meth:`setup` with ``model``, ``reference`` and ``period`` set:
        set ``n_memory``, ``parameters`` (the values of the ``params`` input) and either
        ``update`` (a CasADi Function with :data:`UPDATE_INPUTS` and :data:`UPDATE_OUTPUTS`,
        compiled by :meth:`setup`) or override :meth:`step`.
    initial_memory(self, x_estimate) -> (n_memory,) ndarray
        Memory at the start of a run, from a pose estimate.

    It may override:

    step(self, data, t, theta, thetadot) -> tau
        The default calls the compiled ``update`` and, when it reports ``ok = 0``, raises;
        FK-based controllers continue the Newton iteration instead.
    summary(self, data) -> dict
        Entries for the run's ``summary.json``.
    export_functions(self) -> list of casadi.Function
        Functions for standalone C (``srspm-ctrl codegen``), if any.
    qp_parts(self) -> QPParts or None
        An update that solves one convex QP: its two compiled halves around the solver, so that an
        export solves the QP itself (static storage, warm starts) instead of through ``update``.
    label : str
        How figures and reports name the controller (default: ``name`` in words).
    describe(self) -> str
        The label of this set-up controller (e.g. with the space it closes the loop in).
    EXTRA_METRICS : tuple of str
        Summary keys of its runs that a study tabulates beside the study's own metrics.
    predicted_spectral_radius(cls, settings, model, rate, delay) -> float or None
        A linearised prediction of the sampled loop (computed torque offers one), used by the
        study reports' stability boundary; None when the controller offers none.
    """

    name = ""
    label = ""
    EXTRA_METRICS = ()
    Settings = ControllerSettings
    Data = ControllerData
    RUNTIME_SETTINGS = ("rate", "tau_limit")
    """Settings that enter the compiled update only through its ``params`` input (or the loop's period):
    :meth:`~srspm_ctrl.control.base.Controller.with_settings` changes them without building or compiling anything."""

    @classmethod
    def control_rate(cls, settings):
        """The control rate [Hz] a controller of these settings runs at (0 or None: continuous), before setup.

        Default ``settings.rate``; a controller whose rate comes from elsewhere (an exported library's
        manifest) says so here, so that a scenario checks its loop against the rate it will really have.
        """
        return settings.rate

    def __init__(self, settings=None, **options):
        if settings is not None and not isinstance(settings, self.Settings):
            raise InputTypeError(f"expected {self.Settings.__name__}, got {short(settings)}", argument="settings")
        self.settings = self.Settings.from_options(settings, **options)
        self.model = None
        self.reference = None
        self.period = None
        self.codegen = None
        self.update = None
        self.compiled = None
        self.n_memory = 0
        self.parameters = np.zeros(0)
        self._buffered_update = None

    # -- setup ----------------------------------------------------------------
    def setup(self, model, reference, period=None, codegen=None):
        """Build (and compile) for ``model``, the reference trajectory and the control period.

        Parameters
        ----------
        model : Model
            The controller's model (may differ from the simulated plant).
        reference : Trajectory
            ``x_d(t)`` with exact derivatives, in the model's task coordinates or a whole pose of six (a
            lower-mobility model's are then selected, :func:`~srspm_ctrl.trajectories.base.for_task`).
        period : float or None
            Control period [s]; None for continuous control. Default: from the settings' rate.
        codegen : CodegenOptions, optional
            How to compile (default from the environment).

        Returns
        -------
        self
        """
        if self.model is not None:
            raise InputError("this controller is already set up; make a new one for another model or "
                             "reference", argument="model")
        try:
            reference = for_task(reference, model, prefix="reference")
        except SpecError as exc:
            raise InputError(exc.reason, argument="reference") from None
        self.model, self.reference, self.codegen = model, reference, codegen
        self.period = self.settings.period if period is None else float(period)
        self.settings.check_axis_counts(model, _refuse_argument)
        self.tau_limit = effort_limits(self.settings.tau_limit, model)
        self._build()
        if self.update is not None:
            self.compiled = compile_functions([self.update], f"{self.update.name()}_{model.spec.name}", codegen,
                                              spec_digest=model.spec.digest())
            self._buffered_update = BufferedFunction(self.compiled[self.update.name()])
        return self

    def require_setup(self):
        if self.model is None:
            raise InputError(f"{type(self).__name__} is not set up: call setup(model, reference, period) first",
                             argument="controller")

    def _build(self):  # pragma: no cover - the contract
        raise NotImplementedError

    def initial_memory(self, x_estimate):  # pragma: no cover - the contract
        raise NotImplementedError

    def create_data(self, x_estimate=None):
        """A fresh data object; ``x_estimate`` (n_task,) seeds the memory (default: the reference at t = 0)."""
        self.require_setup()
        if x_estimate is None:
            x_estimate = self.reference(0.0)[0]
        return self.Data(memory=np.asarray(self.initial_memory(np.asarray(x_estimate, float)), float).copy())

    # -- stepping -------------------------------------------------------------
    def evaluate_update(self, t, theta, thetadot, memory):
        """The compiled update's outputs (buffers, overwritten by the next call) as a dict by name."""
        return dict(zip(UPDATE_OUTPUTS, self._buffered_update(t, theta, thetadot, memory, self.parameters)))

    def step(self, data, t, theta, thetadot):
        """Actuator efforts (n_actuators,) at time ``t`` [s] from measured ``theta``, ``thetadot``.

        Updates ``data``. The default evaluates ``update``; an update reporting ``ok = 0``
        raises :class:`~srspm_ctrl.errors.NumericalError`.
        """
        self.require_setup()
        start = time.perf_counter()
        out = self.evaluate_update(t, theta, thetadot, data.memory)
        if not out["ok"][0]:
            raise NumericalError(f"{self.name} update failed", quantity="tau", time=t)
        self.record(data, out, time.perf_counter() - start)
        return out["tau"].copy()

    def record(self, data, out, seconds):
        """Write one update's outputs into ``data`` (the controller is the only writer of its data)."""
        data.memory = out["memory_next"].copy()
        data.last_reference = (out["x_ref"].copy(), out["theta_ref"].copy())
        data.clip_count += int(out["clipped"][0])
        data.updates += 1
        data.work.append(int(out["work"][0]))
        data.update_time_s += seconds

    def absorb(self, data, memory, clipped, work, last_reference):
        """Record periods run inside a compiled loop: final memory, clip counts and work per period, last reference."""
        data.memory = np.array(memory, dtype=float)
        data.clip_count += int(np.sum(clipped))
        data.updates += len(work)
        data.work.extend(int(w) for w in work)
        data.last_reference = tuple(np.array(r, dtype=float) for r in last_reference)

    def time_update(self, data, t, theta, thetadot, repeats=200):
        """Median wall time of one compiled update [us] from the current memory (nothing changes)."""
        if self._buffered_update is None:
            return None
        samples = []
        for _ in range(repeats):
            start = time.perf_counter()
            self._buffered_update(t, theta, thetadot, data.memory, self.parameters)
            samples.append(time.perf_counter() - start)
        return 1e6 * float(np.median(samples))

    def summary(self, data):
        """Summary entries of a run (the base: type, limits, clip and work counts)."""
        work = np.asarray(data.work, dtype=float)
        out = {
            "controller_type": self.name,
            "controller_label": self.describe(),
            "tau_limit": None if self.tau_limit is None else self.tau_limit.tolist(),
            "clip_count": data.clip_count,
            "controller_updates": data.updates,
            "work_mean": float(work.mean()) if work.size else None,
            "work_max": int(work.max()) if work.size else None,
        }
        # the linearised sampled-data prediction, for a controller that offers one (ZOH, no delay, exact model)
        radius = None if self.period is None else type(self).predicted_spectral_radius(self.settings, self.model,
                                                                                         1.0 / self.period)
        if radius is not None:
            out["predicted_spectral_radius"] = float(radius)
            out["predicted_stable"] = bool(radius < 1.0)
        elif type(self).offers_prediction():
            out["predicted_spectral_radius"] = out["predicted_stable"] = None  # offered, not for continuous control
        return out

    def export_functions(self):
        """Functions for standalone C export; none by default."""
        return []

    def qp_parts(self):
        """The update's halves around its QP (:class:`QPParts`), when it solves one; None by default."""
        return None

    def describe(self):
        """How figures and reports name this controller: ``label``, or the registered name in words."""
        return self.label or self.name.replace("_", " ")

    @classmethod
    def predicted_spectral_radius(cls, settings, model, rate, delay=0):
        """Spectral radius of the linearised sampled loop at ``rate`` [Hz], ``delay`` periods late; None: none offered."""
        return None

    @classmethod
    def offers_prediction(cls):
        """Whether the class overrides :meth:`predicted_spectral_radius` (a linearisation of its sampled loop)."""
        return cls.predicted_spectral_radius.__func__ is not Controller.predicted_spectral_radius.__func__

    def structure(self, settings=None):
        """The settings that shape the compiled code: all but :attr:`RUNTIME_SETTINGS`, as a hashable tuple."""
        settings = self.settings if settings is None else settings
        return tuple((f, getattr(settings, f)) for f, _, _ in settings._leaves() if f not in self.RUNTIME_SETTINGS)

    def with_settings(self, settings=None, **options):
        """A set-up copy with other runtime settings, sharing this one's compiled update (nothing rebuilt).

        Raises
        ------
        InputError
            The new settings differ in a setting that shapes the compiled code (not in
            :attr:`RUNTIME_SETTINGS`): set up a new controller for those.
        """
        import copy

        self.require_setup()
        new = self.Settings.from_options(settings if settings is not None else self.settings, **options)
        if self.structure(new) != self.structure():
            changed = [f for (f, a), (_, b) in zip(self.structure(new), self.structure()) if a != b]
            raise InputError(f"{changed} shape the compiled code; set up a new controller", argument=changed[0])
        twin = copy.copy(self)
        twin.settings = new
        twin.period = new.period
        new.check_axis_counts(self.model, _refuse_argument)
        twin.tau_limit = effort_limits(new.tau_limit, self.model)
        twin.parameters = twin.runtime_parameters()
        return twin

    def runtime_parameters(self):
        """The values of the update's ``params`` input for the current settings (n_params,)."""
        return self.parameters

    @property
    def loop_update(self):
        """The update the compiled closed loop embeds (default ``update``); None: the loop calls :meth:`step`."""
        return self.update

    def __repr__(self):
        state = f"set up for {self.model.spec.name!r}" if self.model is not None else "not set up"
        return f"<{type(self).__name__} {self.name!r}, {state}>"
