"""The ``actuators`` section of a model file: its schema and its checks across keys.

What the numbers mean, and how the model uses them, is told by
:mod:`~srspm_ctrl.mechanisms.actuation`.
"""

import numpy as np

from ..errors import SpecError
from .schema import Field

__all__ = ["ACTUATORS_SCHEMA", "DEFAULT_SMOOTHING_VELOCITY", "DISTRIBUTION_RULES", "check_actuators", "section_present"]

DISTRIBUTION_RULES = ("minimum_norm", "weighted_norm", "preload", "minimum_peak")
"""How a redundantly actuated model shares an effort among its actuators (:mod:`~srspm_ctrl.dynamics.distribution`)."""

DEFAULT_SMOOTHING_VELOCITY = 1e-3
"""Regularisation of the friction's sign function [m/s or rad/s] when the file gives none."""

ACTUATORS_SCHEMA = {
    "actuators": {
        "transmission": {
            "type": Field("choice", "screw (prismatic actuators) or gear (revolute ones)", default=None,
                          choices=("screw", "gear")),
            "lead": Field("positive", "screw lead [m/rev]", default=None, minimum=1e-5, maximum=10.0, unit="m"),
            "ratio": Field("positive", "motor turns per screw or output turn [-] (default 1)", default=None,
                           maximum=1e5),
        },
        "rotor_inertia": Field("per_actuator", "motor rotor inertia [kg m^2], reflected as J G^2 (one for all, or "
                                               "one per actuator)", default=None, maximum=1e3, unit="kg m^2"),
        "friction": {
            "coulomb": Field("per_actuator", "Coulomb friction F_c, load side [N or N m] (one for all, or one per "
                                             "actuator)", default=None, maximum=1e7),
            "viscous": Field("per_actuator", "viscous friction b, load side [N s/m or N m s/rad] (one for all, or "
                                             "one per actuator)", default=None, maximum=1e9),
            "static": Field("per_actuator", "Stribeck peak F_s at rest, at least coulomb [N or N m] (default "
                                            "coulomb; one for all, or one per actuator)", default=None, maximum=1e7),
            "stribeck_velocity": Field("positive", "Stribeck velocity v_s [m/s or rad/s]", default=None,
                                       maximum=1e3),
            "smoothing_velocity": Field("positive", "sign function regularised as tanh(v / v_e) [m/s or rad/s] "
                                                    f"(default {DEFAULT_SMOOTHING_VELOCITY:g})", default=None,
                                        maximum=1.0),
        },
        "effort_offset": Field("per_actuator", "a constant effort each actuator spends whatever its motion, load "
                                               "side [N or N m], signed (a preload, a balancing spring's mean force, "
                                               "a current sensor's bias; one for all, or one per actuator; default "
                                               "0)", default=None, minimum=-1e7, maximum=1e7),
        "passive_damping": Field("nonnegative", "viscous damping of each passive joint coordinate [N m s/rad or N s/m] "
                                                "(default none)", default=None, maximum=1e9),
        "motor": {
            "torque_constant": Field("positive", "K_t [N m/A]", default=None, maximum=1e3, unit="N m/A"),
            "current_limit": Field("positive", "i_max [A]", default=None, maximum=1e5, unit="A"),
            "speed_limit": Field("positive", "motor speed limit [rad/s]", default=None, maximum=1e5,
                                 unit="rad/s"),
            "current_bandwidth": Field("positive", "current loop bandwidth f_c [Hz] (a first-order lag; absent: "
                                                   "the effort follows the command at once)", default=None,
                                       maximum=1e6, unit="Hz"),
        },
    },
    "encoders": {
        "offset": Field("vector", "each actuator's coordinate at the encoder's zero reading [m or rad] "
                                  "(coordinate = offset + scale * reading; default 0)", default=None, length=0,
                        minimum=-100.0, maximum=100.0),
        "scale": Field("vector", "each actuator's coordinate per unit of reading [-] (default 1)", default=None,
                       length=0, minimum=0.5, maximum=2.0),
    },
    "distribution": {
        "rule": Field("choice", "how a redundantly actuated model (more actuators than freedoms) shares the efforts "
                                "a motion needs: minimum_norm (least sum of squares), weighted_norm (least weighted "
                                "sum of squares, weights), preload (nearest to the requested internal efforts "
                                "preload, in the weighted norm) or minimum_peak (least largest weighted effort, "
                                "max w_i |tau_i|)", default="minimum_norm", choices=DISTRIBUTION_RULES),
        "weights": Field("per_actuator", "weights of the norm, > 0 (one for all, or one per actuator; default 1): a "
                                         "larger weight gives that actuator less of the effort", default=None,
                         maximum=1e9),
        "preload": Field("per_actuator", "rule preload: the efforts the distribution stays nearest to [N or N m], "
                                         "signed (one for all, or one per actuator); their part the platform cannot "
                                         "feel is the internal preload the actuators hold against each other",
                         default=None, minimum=-1e7, maximum=1e7),
    },
    "cueing": {
        "head": Field("vector", "the driver's head in the platform frame [m], for motion cueing (default the platform "
                                "frame's origin)", default=None, length=3, minimum=-2.0, maximum=2.0, unit="m"),
    },
}


def section_present(section):
    """Whether a validated (possibly nested) section gives any value."""
    if isinstance(section, dict) or hasattr(section, "items"):
        return any(section_present(v) for v in section.values())
    return section is not None


def check_actuators(params, kind=None, file=None):
    """Checks across the ``actuators`` keys of validated model parameters (SpecError naming the key).

    Parameters
    ----------
    params : Mapping
        The model's parameters (the ``actuators`` section validated, defaults ``None``).
    kind : {"prismatic", "revolute"}, optional
        The mechanism's actuator kind, once known: a screw drives a prismatic actuator, a gear a revolute one.
    """
    section = params.get("actuators")
    if not section or not section_present(section):
        return
    trans, friction, motor = section["transmission"], section["friction"], section["motor"]
    where = "actuators.transmission"
    if section_present(trans) or section_present(motor) or section["rotor_inertia"] is not None:
        if trans["type"] is None:
            raise SpecError("a transmission type (screw or gear) is needed with a rotor or a motor", file=file,
                            key=f"{where}.type")
    if trans["type"] == "screw" and trans["lead"] is None:
        raise SpecError("a screw needs its lead [m/rev]", file=file, key=f"{where}.lead")
    if trans["type"] == "gear" and trans["lead"] is not None:
        raise SpecError("a gear has no lead (give ratio only), or use type: screw", file=file, key=f"{where}.lead")
    if kind is not None and trans["type"] is not None:
        wanted = {"prismatic": "screw", "revolute": "gear"}[kind]
        if trans["type"] != wanted:
            raise SpecError(f"this mechanism's actuators are {kind}: their transmission is a {wanted}", file=file,
                            key=f"{where}.type")
    lengths = {len(v) for v in (section["rotor_inertia"], friction["coulomb"], friction["viscous"], friction["static"],
                                section["effort_offset"]) if isinstance(v, (list, tuple))}
    if len(lengths) > 1:
        raise SpecError(f"values per actuator must be one per actuator in every key, got lists of {sorted(lengths)}",
                        file=file, key="actuators")
    if friction["static"] is not None:
        if friction["coulomb"] is None or np.any(np.asarray(friction["static"]) < np.asarray(friction["coulomb"])):
            raise SpecError("static friction (the Stribeck peak) must be at least the coulomb friction", file=file,
                            key="actuators.friction.static")
        if friction["stribeck_velocity"] is None:
            raise SpecError("a Stribeck peak needs its stribeck_velocity", file=file,
                            key="actuators.friction.stribeck_velocity")
    if section_present(motor) and motor["torque_constant"] is None:
        raise SpecError("a motor needs its torque_constant [N m/A]", file=file, key="actuators.motor.torque_constant")
