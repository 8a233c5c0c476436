"""Machines as they might really be: a model's geometry and encoders with random errors of a given size.

For trying a calibration before the hardware is there (and for checking one on machines nobody tuned
for): every calibrated number of the family (:meth:`~srspm_ctrl.mechanisms.base.MechanismFamily.geometry`)
moved by a uniform random error, the encoders given offsets and scale errors, everything else as drawn.
"""

import numpy as np

from ..errors import InputError
from ..mechanisms import get_mechanism

__all__ = ["perturbed_spec"]


def perturbed_spec(spec, *, points=1e-3, lengths=1e-3, offsets=5e-4, scales=1e-3, seed=0, name=None):
    """A model spec whose geometry and encoders are off the drawing by up to the given amounts.

    Parameters
    ----------
    spec : ModelSpec
        The drawing.
    points : float
        Largest error of every attachment-point coordinate [m] (uniform in ``[-points, points]``).
    lengths : float
        Largest error of every calibrated link length [m].
    offsets : float
        Largest encoder offset [m or rad].
    scales : float
        Largest encoder scale error [-] (scales in ``[1 - scales, 1 + scales]``).
    seed : int
    name : str, optional
        The new model's name (default ``<name>_perturbed<seed>``).

    Returns
    -------
    ModelSpec
    """
    for argument, value in (("points", points), ("lengths", lengths), ("offsets", offsets), ("scales", scales)):
        if not (np.isfinite(value) and 0 <= value < 0.1):
            raise InputError(f"expected an error size in [0, 0.1), got {value!r}", argument=argument)
    family = get_mechanism(spec.mechanism)
    rng = np.random.default_rng(seed)
    overrides = {}
    for key, value in family.geometry(spec).items():
        section, leaf = key.split(".")
        size = points if leaf == "points" else lengths
        part = overrides.setdefault(section, {})
        part[leaf] = (value + rng.uniform(-size, size, np.shape(value))).tolist()
        part.update({"points": {"radius": None, "pair_angle": None}, "lengths": {"length": None}}.get(leaf, {}))
    for key, value in family.geometry_held(spec).items():
        section, leaf = key.split(".")
        overrides.setdefault(section, {})[leaf] = np.asarray(value).tolist()
    count = family.build(spec).actuators.size
    overrides["encoders"] = {"offset": rng.uniform(-offsets, offsets, count).tolist(),
                             "scale": (1.0 + rng.uniform(-scales, scales, count)).tolist()}
    overrides["name"] = name or f"{spec.name}_perturbed{seed}"
    return spec.with_overrides(overrides)
