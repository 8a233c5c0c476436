"""How close a reference comes to every limit: the smallest margin of each constraint along it, and when.

The reference is resampled densely (:data:`SAMPLE_RATE`, not only at control samples) and each pose
goes through the model's compiled :class:`~srspm_ctrl.analysis.atlas.Atlas`: reach, actuator strokes,
joint cones, leg clearances and both singularity measures.
"""

import numpy as np

from .atlas import atlas_for

__all__ = ["limit_margins", "format_margins", "SAMPLE_RATE", "MAX_SAMPLES"]

SAMPLE_RATE = 10000.0
"""Reference samples per second [Hz] the margins are taken on."""

MAX_SAMPLES = 200001
"""At most this many samples (a longer reference is sampled more sparsely)."""

def limit_margins(model, trajectory, duration, *, settings=None, rate=SAMPLE_RATE):
    """The smallest margin of every constraint along a reference.

    Parameters
    ----------
    model : Model
        The model the reference is checked against.
    trajectory : Trajectory
    duration : float
        [s] from t = 0.
    settings : AtlasSettings, optional
        The singularity thresholds (default :class:`~srspm_ctrl.analysis.atlas.AtlasSettings`).
    rate : float
        Samples per second [Hz].

    Returns
    -------
    dict of str -> dict
        Per constraint (``reach``, ``stroke``, ``cone``, ``clearance``, ``gain_singularity``,
        ``configuration_singularity``, those the model has): ``margin`` (smallest, in ``unit``; for a
        singularity the measure minus its threshold), ``time_s`` (when), ``limit`` (which entry: a joint
        limit's name and side, or the measure) and for the singularities ``measure`` (its smallest value).
    """
    n = int(min(max(round(duration * rate) + 1, 2), MAX_SAMPLES))
    times = np.linspace(0.0, float(duration), n)
    poses = trajectory.sample(times)[0]
    atlas = atlas_for(model, settings)
    outputs = atlas.evaluate(poses)
    classified = atlas.classify(outputs)
    raw = outputs["margins"]
    out = {}
    for name in classified.names:
        values = classified.margins[name]
        if not np.isfinite(values).any():
            continue
        k = int(np.nanargmin(values))
        entry = {"margin": float(values[k]), "time_s": float(times[k]), "unit": atlas.unit_of(name)
                 if name in atlas.constraint_groups else "-"}
        if name in atlas.constraint_groups:
            columns = [i for i, _ in atlas.constraint_groups[name]]
            index = columns[int(np.argmin(raw[k, columns]))]
            what, side = model.margin_names[index]
            entry["limit"] = f"leg {side + 1} reach" if what == "reach" else f"{model.limit_table[what][0]} ({side})"
        else:
            measure = name.split("_")[0]
            entry["limit"] = f"{measure} measure"
            entry["measure"] = float(classified.indices[measure][k])
        out[name] = entry
    return out


def format_margins(margins):
    """One line per constraint: ``stroke: 0.123 m at t = 1.2 s (leg 3 length (upper))``."""
    lines = []
    for name, entry in margins.items():
        value = f"{entry['margin']:.4g} {entry['unit']}" if entry["unit"] != "-" else f"{entry['margin']:.4g}"
        extra = f", measure {entry['measure']:.4g}" if "measure" in entry else ""
        lines.append(f"{name}: {value} at t = {entry['time_s']:.4g} s ({entry['limit']}{extra})")
    return lines
