"""The real machine's actuators: transmission, rotor inertia, friction and motor, for any mechanism.

A model file's optional ``actuators:`` section (the same for every family; absent, the model is the
ideal one, unchanged) describes each actuator as a motor driving the actuator coordinate through a
transmission:

- ``transmission``: ``{type: screw, lead: [m/rev], ratio: [-]}`` for prismatic actuators (``ratio``
  motor turns per screw turn) or ``{type: gear, ratio: [-]}`` for revolute ones. Its gain
  ``G = 2 pi ratio / lead`` [rad/m] (screw) or ``G = ratio`` (gear) turns actuator rates into motor
  speeds, ``omega_motor = G theta_dot``, and motor torques into actuator efforts, ``tau = G T_motor``
  (an ideal, lossless transmission).
- ``rotor_inertia`` ``J`` [kg m^2] on the motor side, reflected into the actuator coordinate as
  ``J G^2`` [kg or kg m^2] (the armature model: added to the mass matrix's diagonal at the actuator
  coordinate; the rotor's share of the leg's own rotation is neglected).
- ``friction`` on the actuator coordinate, load side, in its units (N and N s/m for legs and sliders,
  N m and N m s/rad for cranks):
  ``f(v) = (F_c + (F_s - F_c) exp(-(v / v_s)^2)) tanh(v / v_e) + b v`` with ``coulomb`` ``F_c``,
  ``static`` ``F_s`` (the Stribeck peak, default ``F_c``), ``stribeck_velocity`` ``v_s``, ``viscous``
  ``b`` and the sign function regularised over ``smoothing_velocity`` ``v_e`` (default 1e-3: the
  friction reaches 76 % of its Coulomb value at ``v_e`` and 99.9 % at ``4 v_e``). ``v f(v) >= 0``
  always: friction only dissipates.
- ``passive_damping`` ``c`` on every passive joint coordinate (the angles of the legs' joints that
  are coordinates of the model): the generalised force ``-c q_dot_p``, which the plant and the
  controllers take as the actuator efforts that do the same work,
  ``tau_p = J^-T S_p' c S_p x_dot`` (``S_p`` the passive rows of the velocity map ``dq_e/dx``, ``J`` the
  actuator Jacobian); its power ``c |q_dot_p|^2`` is dissipated.
- ``motor``: ``torque_constant`` [N m/A], ``current_limit`` [A], ``speed_limit`` [rad/s at the
  motor], ``current_bandwidth`` [Hz]: the current loop as a first-order lag from the commanded to the
  produced effort, ``tau_dot = 2 pi f_c (clip(tau_cmd) - tau)``, the command clipped at the current
  limit's effort ``G K_t i_max``.

``rotor_inertia`` and the friction's ``coulomb``, ``static`` and ``viscous`` are one number for every
actuator or a list of one per actuator (a machine's actuators are not identical: identification
reports each one's). The numbers are read through the spec's ``value``, so those that a parametric
model keeps as runtime parameters (``rotor_inertia``, the friction coefficients) are symbols here, and
a study over them compiles nothing new.
"""

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..errors import SpecError
from ..spec.actuators import DEFAULT_SMOOTHING_VELOCITY, check_actuators, section_present

__all__ = ["Actuation", "Encoders", "actuation_of", "encoders_of"]

@dataclass(frozen=True)
class Actuation:
    """The actuators of a model, as numbers (one for all, or a DM of one per actuator) or, for a parametric model,
    SX symbols.

    Attributes
    ----------
    present : bool
        False for the ideal actuator (no ``actuators`` section): every term below is then zero or absent.
    gain : float
        Transmission gain ``G`` [rad/m or -]: motor speed per actuator rate.
    reflected_inertia : float, (n,) DM or SX
        ``J G^2`` [kg or kg m^2], load side.
    coulomb, viscous, static : float, (n,) DM or SX
        The friction law's coefficients (module docstring); zero when absent.
    effort_offset : float, (n,) DM or SX
        A constant effort each actuator spends whatever its motion [N or N m] (0: none).
    stribeck_velocity, smoothing_velocity : float or SX
        Its two velocities, one for every actuator.
    passive_damping : float
        Viscous damping of each passive joint coordinate [N m s/rad or N s/m] (0: none).
    torque_constant, current_limit, speed_limit, current_bandwidth : float or None
        The motor (None when absent).
    kind : str
        ``"prismatic"`` or ``"revolute"``.
    """

    present: bool
    kind: str
    gain: float = 1.0
    reflected_inertia: object = 0.0
    coulomb: object = 0.0
    viscous: object = 0.0
    static: object = 0.0
    effort_offset: object = 0.0
    stribeck_velocity: object = 1.0
    passive_damping: float = 0.0
    smoothing_velocity: float = DEFAULT_SMOOTHING_VELOCITY
    torque_constant: float = None
    current_limit: float = None
    speed_limit: float = None
    current_bandwidth: float = None
    transmission: str = None
    lead: float = None
    ratio: float = 1.0

    @property
    def has_motor(self):
        return self.torque_constant is not None

    @property
    def has_friction(self):
        return any(not (isinstance(v, (int, float)) and v == 0) for v in (self.coulomb, self.viscous,
                                                                           self.effort_offset))

    @property
    def has_rotor(self):
        return not (isinstance(self.reflected_inertia, (int, float)) and self.reflected_inertia == 0)

    @property
    def has_passive_damping(self):
        return self.passive_damping > 0

    @property
    def in_plant(self):
        """Whether the plant has more than the mass matrix's rotor inertia: friction, damping, a current limit or a lag."""
        return self.has_friction or self.has_passive_damping or self.current_lag or self.effort_limit is not None

    @property
    def current_lag(self):
        """Whether the produced effort lags the command (a current bandwidth is given)."""
        return self.current_bandwidth is not None

    @property
    def effort_per_amp(self):
        """``G K_t`` [N/A or N m/A]: actuator effort per motor ampere (None without a motor)."""
        return None if self.torque_constant is None else self.gain * self.torque_constant

    @property
    def effort_limit(self):
        """The effort of the current limit, ``G K_t i_max`` [N or N m] (None without one)."""
        if self.current_limit is None or self.torque_constant is None:
            return None
        return self.gain * self.torque_constant * self.current_limit

    def friction(self, v):
        """The friction effort ``f(v)`` (same shape as ``v``, SX or DM or numbers) opposing actuator rates ``v``,
        and the constant ``effort_offset`` (which the actuators spend whatever their motion)."""
        smooth = ca.tanh(v / self.smoothing_velocity)
        peak = self.coulomb + (self.static - self.coulomb) * ca.exp(-(v / self.stribeck_velocity) ** 2)
        out = peak * smooth + self.viscous * v
        return out if isinstance(self.effort_offset, (int, float)) and self.effort_offset == 0 else out + self.effort_offset

    def per_actuator(self, name, count):
        """Coefficient ``name`` (``reflected_inertia``, ``coulomb``, ...) of each of ``count`` actuators, (count,) ndarray
        (a numeric model's)."""
        return np.broadcast_to(np.asarray(getattr(self, name), dtype=float).ravel(), (count,)).copy()

    def encoder_resolution(self, counts):
        """The actuator coordinate per encoder count on the motor shaft [m or rad]: ``2 pi / (G counts)``."""
        return 2 * np.pi / (self.gain * counts)


@dataclass(frozen=True)
class Encoders:
    """How the actuator sensors' readings become actuator coordinates: ``theta = offset + scale * reading``.

    A model file's optional ``encoders`` section gives ``offset`` [m or rad] and ``scale`` [-], one value
    per actuator (defaults 0 and 1: the reading is the coordinate). A kinematic calibration estimates them
    (a leg's length at the encoder's zero, a crank's zero angle, a screw's lead error). The plant's
    encoders turn its true coordinates into readings; the controller's model turns readings back into the
    coordinates it believes, so a model whose numbers are not the machine's sees its poses off.

    Attributes
    ----------
    offset, scale : (n_actuators,) ndarray
    """

    offset: np.ndarray = field(default_factory=lambda: np.zeros(0))
    scale: np.ndarray = field(default_factory=lambda: np.ones(0))

    @property
    def identity(self):
        """Whether readings are the coordinates (offset 0, scale 1)."""
        return not np.any(self.offset) and np.all(self.scale == 1.0)

    def coordinates(self, reading):
        """Actuator coordinates of readings (numbers or CasADi, (n_actuators,) or rows)."""
        return reading if self.identity else self.offset + self.scale * reading

    def reading(self, theta):
        """The readings of actuator coordinates (the inverse of :meth:`coordinates`)."""
        return theta if self.identity else (theta - self.offset) / self.scale

    def rate(self, reading_rate):
        """Coordinate rates of reading rates."""
        return reading_rate if self.identity else self.scale * reading_rate

    def reading_rate(self, theta_dot):
        """Reading rates of coordinate rates."""
        return theta_dot if self.identity else theta_dot / self.scale


def encoders_of(spec, count):
    """The :class:`Encoders` of a model spec with ``count`` actuators (SpecError naming the key of a list of
    another length)."""
    raw = spec.params.get("encoders") or {}
    values = {}
    for key, default in (("offset", 0.0), ("scale", 1.0)):
        given = raw.get(key)
        if given is None:
            values[key] = np.full(count, default)
            continue
        if len(given) != count:
            raise SpecError(f"expected one value per actuator ({count}), got {len(given)}",
                            file=getattr(spec, "file", None), key=f"encoders.{key}")
        values[key] = np.array(given, dtype=float)
    return Encoders(**values)


def actuation_of(spec, kind, count=None):
    """The :class:`Actuation` of a (possibly parametric) model spec whose mechanism's actuators are ``kind``.

    Parameters
    ----------
    spec : ModelSpec or ParametricSpec
    kind : {"prismatic", "revolute"}
    count : int, optional
        The mechanism's number of actuators, which a list of values per actuator must have.

    Raises
    ------
    SpecError
        The transmission does not fit the mechanism (key ``actuators.transmission.type``); a list of values
        per actuator of another length.
    """
    raw = spec.params.get("actuators") if hasattr(spec, "params") else None
    if raw is None or not section_present(raw):
        return Actuation(present=False, kind=kind)
    check_actuators({"actuators": raw}, kind, file=getattr(spec, "file", None))

    def value(*keys, default=0.0):
        v = raw
        for k in keys:
            v = v[k]
        if v is None:
            return default
        v = spec.value("actuators", *keys)  # a symbol when the key is a runtime parameter
        if isinstance(v, (list, tuple)):
            if count is not None and len(v) != count:
                raise SpecError(f"expected one value per actuator ({count}), got {len(v)}",
                                file=getattr(spec, "file", None), key="actuators." + ".".join(keys))
            return ca.DM([float(e) for e in v])
        return v

    trans = raw["transmission"]
    ratio = trans["ratio"] if trans["ratio"] is not None else 1.0
    gain = 2 * np.pi * ratio / trans["lead"] if trans["type"] == "screw" else float(ratio) if trans["type"] else 1.0
    friction = raw["friction"]
    coulomb = value("friction", "coulomb")
    motor = raw["motor"]
    return Actuation(
        present=True, kind=kind, gain=float(gain), transmission=trans["type"], lead=trans["lead"], ratio=float(ratio),
        reflected_inertia=value("rotor_inertia") * gain ** 2,
        coulomb=coulomb, viscous=value("friction", "viscous"), effort_offset=value("effort_offset"),
        static=value("friction", "static", default=None) if friction["static"] is not None else coulomb,
        stribeck_velocity=value("friction", "stribeck_velocity", default=1.0),
        smoothing_velocity=float(friction["smoothing_velocity"] or DEFAULT_SMOOTHING_VELOCITY),
        passive_damping=float(raw["passive_damping"] or 0.0),
        torque_constant=motor["torque_constant"], current_limit=motor["current_limit"],
        speed_limit=motor["speed_limit"], current_bandwidth=motor["current_bandwidth"])
