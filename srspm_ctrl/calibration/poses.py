"""Where to measure: calibration poses that make the parameters observable.

Candidates are drawn uniformly from the model's workspace box and kept where the workspace atlas
finds them feasible (reach, strokes, joint cones, clearances, both singularity measures) with a
dexterity of at least ``min_dexterity`` (a pose near a singularity turns encoder noise into large
pose errors). Each candidate's information is ``J_k' J_k``, ``J_k`` its scaled Jacobian of the
residuals in the parameters with the pose's own directions projected out (the pose is unknown too);
the selection maximises the information of ``count`` poses: greedily by its determinant
(D-optimal, Borm and Menq's O4 to the power r), then by exchanges that raise its smallest
eigenvalue (their O1 squared). Both indices are reported, with those of random feasible poses of
the same count.
"""

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..analysis.atlas import atlas_for
from ..core.output import MARKERS, write_run
from ..errors import InputError
from ..mechanisms.attachments import leg_attachments, rate_points
from .estimation import reduced_jacobian, identifiable_set
from .measurements import NOISE_DEFAULTS, Measurements, held_poses, write_poses
from .model import CalibrationModel

__all__ = ["PoseSelection", "candidate_poses", "calibration_poses", "observability_indices", "write_pose_selection"]

MIN_DEXTERITY = 0.1
"""Smallest dexterity (the atlas's, 0 at a singularity, 1 isotropic) of a candidate pose."""

LIMIT_MARGIN = 0.01
"""Smallest margin of a candidate pose to every joint limit and clearance [m or rad]: a pose chosen at the edge
of the drawing's workspace may be outside the real machine's, whose geometry is what the calibration is for."""


@dataclass
class PoseSelection:
    """Chosen calibration poses.

    Attributes
    ----------
    poses : (count, 6) ndarray
        [m, Gibbs].
    O1, O4 : float
        The chosen poses' observability indices (smallest singular value; geometric mean of the singular
        values) of the scaled Jacobian of the identifiable parameters.
    random_O1, random_O4 : float
        The median over ``random_sets`` sets of random feasible poses of the same count.
    identified : list of str
        The parameters the indices are about.
    candidates : int
        Feasible candidates the poses were chosen from.
    """

    poses: np.ndarray
    O1: float
    O4: float
    random_O1: float
    random_O4: float
    identified: list
    candidates: int

    def summary(self):
        return {"count": int(len(self.poses)), "O1": self.O1, "O4": self.O4, "random_O1": self.random_O1,
                "random_O4": self.random_O4, "O1_ratio": self.O1 / self.random_O1,
                "candidates": self.candidates, "identified": self.identified}


def candidate_poses(model, count, *, seed=0, min_dexterity=MIN_DEXTERITY, limit_margin=LIMIT_MARGIN, fixture=None,
                    max_draws=200_000):
    """``count`` feasible, well-conditioned poses (count, 6) drawn uniformly from the workspace box, at least
    ``limit_margin`` [m or rad] inside every limit and with a dexterity of at least ``min_dexterity``; with a
    ``fixture`` (2, 3) [m], the orientations drawn and each position the one the fixture holds."""
    atlas = atlas_for(model)
    rng = np.random.default_rng(seed)
    centre, half = model.mechanism.workspace
    found, draws = [], 0
    while sum(len(f) for f in found) < count and draws < max_draws:
        batch = centre + half * rng.uniform(-1.0, 1.0, (max(4 * count, 512), 6))
        if fixture is not None:
            batch = held_poses(batch, fixture)
        draws += len(batch)
        classified = atlas.classify(atlas.evaluate(batch, measures="within_limits"))
        keep = classified.feasible & (classified.indices["dexterity"] >= min_dexterity)
        for name, margin in classified.margins.items():
            if name in ("stroke", "cone", "clearance", "joint"):
                keep &= np.nan_to_num(margin, nan=-1.0) >= limit_margin
        found.append(batch[keep])
    poses = np.vstack(found)[:count]
    if len(poses) < count:
        raise InputError(f"only {len(poses)} feasible poses with a dexterity of at least {min_dexterity} and "
                         f"{limit_margin} from every limit in {draws} draws from the workspace box", argument="count")
    return poses


def _information(cal, poses, sigma):
    """Per pose, its scaled, pose-reduced Jacobian (N, k, p) at the nominal parameters (noise-free readings)."""
    reading, tracker = cal.predict(poses, cal.nominal)  # a prediction has a measurement's form
    _, rx, rt = cal.evaluate(poses, cal.nominal, reading, tracker, sigma)
    return reduced_jacobian(rx, rt, cal.scale).reshape(len(poses), rx.shape[1], -1)


def observability_indices(info):
    """``(O1, O4)`` of stacked scaled Jacobians (rows, r): smallest singular value, geometric mean of them all."""
    s = np.linalg.svd(info, compute_uv=False)
    return float(s[-1]), float(np.exp(np.mean(np.log(np.maximum(s, 1e-300)))))


def calibration_poses(model, count, *, kind="pose", targets=None, tracker_frame=False, probe_frame=False,
                      fixture=None, candidates=2000, random_sets=20, seed=0, min_dexterity=MIN_DEXTERITY, noise=None):
    """Choose ``count`` measurement poses that maximise the observability of the calibration parameters.

    Parameters
    ----------
    model : Model
    count : int
        Poses to choose.
    kind, targets, tracker_frame, probe_frame, fixture
        The measurements planned (:class:`~srspm_ctrl.calibration.model.CalibrationModel`).
    candidates : int
        Feasible candidate poses to choose from.
    random_sets : int
        Sets of random poses the indices are compared with.
    seed : int
    min_dexterity : float
    noise : dict, optional
        Standard deviations (keys of :data:`~srspm_ctrl.calibration.measurements.NOISE_DEFAULTS`).

    Returns
    -------
    PoseSelection
    """
    if int(count) != count or count < 1:
        raise InputError(f"expected a positive whole number of poses, got {count!r}", argument="count")
    count = int(count)
    if kind == "targets" and targets is None:
        targets = rate_points(leg_attachments(model.spec)[1])
    cal = CalibrationModel(model, kind, targets, tracker_frame, probe_frame, fixture)
    noise = {**NOISE_DEFAULTS, **(noise or {})}
    sigma = Measurements(np.zeros((1, cal.m)), kind, np.zeros((1, cal.n_obs)), cal.targets, **noise).sigma()
    pool = candidate_poses(model, max(candidates, count), seed=seed, min_dexterity=min_dexterity,
                           fixture=cal.fixture)
    blocks = _information(cal, pool, sigma)
    identified, _ = identifiable_set(cal, blocks.reshape(-1, blocks.shape[2]))
    blocks = blocks[:, :, identified]
    r = identified.size
    needed = int(np.ceil(r / (cal.m + cal.n_obs - 6)))
    if count < needed:
        raise InputError(f"{count} poses for {r} identifiable parameters: at least {needed} are needed",
                         argument="count")
    chosen = _greedy_d_optimal(blocks, count)
    chosen = _exchange_for_o1(blocks, chosen, np.random.default_rng(seed + 1))
    o1, o4 = observability_indices(blocks[chosen].reshape(-1, r))
    rng = np.random.default_rng(seed + 2)
    random = [observability_indices(blocks[rng.choice(len(pool), count, replace=False)].reshape(-1, r))
              for _ in range(random_sets)]
    return PoseSelection(pool[chosen], o1, o4, float(np.median([a for a, _ in random])),
                         float(np.median([b for _, b in random])), [cal.names[i] for i in identified], len(pool))


def _greedy_d_optimal(blocks, count):
    """Indices of ``count`` blocks chosen one by one, each raising ``log det`` of the information the most."""
    n, k, r = blocks.shape
    info = 1e-9 * np.eye(r) * max(np.einsum("nki,nki->", blocks, blocks) / n, 1e-300)
    chosen, free = [], np.ones(n, dtype=bool)
    for _ in range(count):
        inv = np.linalg.inv(info)
        gain = np.linalg.slogdet(np.eye(k)[None] + (blocks @ inv) @ blocks.transpose(0, 2, 1))[1]
        gain[~free] = -np.inf
        best = int(np.argmax(gain))
        chosen.append(best)
        free[best] = False
        info = info + blocks[best].T @ blocks[best]
    return np.array(chosen)


def _exchange_for_o1(blocks, chosen, rng, rounds=2, trials=64):
    """Swap chosen poses for candidates while the information's smallest eigenvalue grows."""
    chosen = chosen.copy()
    per = np.einsum("nki,nkj->nij", blocks, blocks)
    info = per[chosen].sum(axis=0)
    best = np.linalg.eigvalsh(info)[0]
    for _ in range(rounds):
        improved = False
        for slot in range(len(chosen)):
            outside = np.setdiff1d(np.arange(len(blocks)), chosen)
            tries = rng.choice(outside, size=min(trials, outside.size), replace=False)
            base = info - per[chosen[slot]]
            values = np.linalg.eigvalsh(base[None] + per[tries])[:, 0]
            j = int(np.argmax(values))
            if values[j] > best * (1 + 1e-9):
                info, best = base + per[tries[j]], values[j]
                chosen[slot] = tries[j]
                improved = True
        if not improved:
            break
    return chosen


def write_pose_selection(selection, out_dir):
    """Write ``poses.csv`` (``x, y, z, roll, pitch, yaw`` [m, rad]) and ``calibration_poses.json`` into ``out_dir``."""
    def write(folder):
        write_poses(selection.poses, folder / "poses.csv")
        (folder / "calibration_poses.json").write_text(json.dumps(selection.summary(), indent=2) + "\n")
        return [folder / "poses.csv", folder / "calibration_poses.json"]

    return write_run(Path(out_dir), write, marker=MARKERS["calibration-poses"])
