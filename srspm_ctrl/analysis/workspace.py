"""Workspace maps: every pose of a grid classified by every constraint at once and scored, in chunks.

:func:`workspace` maps a :class:`~srspm_ctrl.analysis.grids.PoseGrid` through the compiled
:class:`~srspm_ctrl.analysis.atlas.Atlas`, chunk by chunk, in this process (both cores through the
atlas' threads) or on a Dask cluster (``workers`` or ``scheduler``). With an output folder each
finished chunk is kept in a hidden folder beside it (``.NAME.partial``) until the map is written, so
an interrupted map started again with the same arguments computes only the chunks it had not
finished. :class:`WorkspaceMap` holds the result: volumes, the safe zone around home, the
singularity margins, slices and the files.
"""

import dataclasses
import hashlib
import json
import math
import os
import shutil
import time
from pathlib import Path

import numpy as np

from ..errors import OutputError
from ..core.json_values import jsonable
from ..spec.schema import Settings, setting
from .atlas import MEASURES, SINGULARITY_THRESHOLD, AtlasSettings, atlas_for
from .grids import home_coordinates, pose_grid

__all__ = ["workspace", "WorkspaceMap", "WorkspaceSettings", "map_chunk", "CHUNK_POINTS"]

CHUNK_POINTS = 65536
"""Poses per chunk: the unit of progress, of Dask tasks and of resuming."""


@dataclasses.dataclass(frozen=True)
class WorkspaceSettings(Settings):
    """Settings of a workspace map (:func:`workspace`; ``srspm-ctrl workspace`` flags of the same names).

    The grid's fields are :func:`~srspm_ctrl.analysis.grids.pose_grid`'s (it checks them against the
    model); the rest say what the atlas measures against (:class:`~srspm_ctrl.analysis.atlas.AtlasSettings`)
    and how the work is cut.
    """

    orientation_rpy_deg: tuple = setting(None, "vector", "map positions at this orientation, roll pitch yaw [deg] "
                                                         "(default level)", length=3)
    position: tuple = setting(None, "vector", "map orientations at this position [m] instead", length=3)
    box_min: tuple = setting(None, "list", "the box's lower corner: 3 values (positions [m] or angles [deg]), or 6 "
                                           "for a 6-D map; a lower-mobility model's one per task coordinate "
                                           "(positions [m], a Gibbs component c as the angle 2 atan(c) [deg]); "
                                           "default the model file's workspace box")
    box_max: tuple = setting(None, "list", "the box's upper corner")
    resolution: object = setting(None, "any", "cells per axis, one value or one per axis (default 64 in 3-D, 10 in "
                                              "6-D, 512 in 2-D)")
    wrench: tuple = setting((0.0,) * 6, "vector", "payload wrench on the platform at its centre, world axes: force "
                                                  "[N], moment [N m]", length=6)
    gain_threshold: float = setting(SINGULARITY_THRESHOLD, "positive", "gain-type singularity threshold [-]")
    configuration_threshold: float = setting(SINGULARITY_THRESHOLD, "positive",
                                             "configuration-space singularity threshold [-]")
    chunk_points: int = setting(CHUNK_POINTS, "int", "poses per chunk (the unit of progress, Dask tasks and "
                                                     "resuming)", minimum=1, maximum=2**31 - 1)
    workers: int = setting(None, "int", "map on a local Dask cluster of this many worker processes (default: in "
                                        "this process)", minimum=1, maximum=1024)
    measures: str = setting("within_limits", "choice", "where the singularity measures, dexterity, effort and "
                                                       "transmission are computed: within_limits (where the pose is "
                                                       "within reach and every limit; elsewhere NaN, and the binding "
                                                       "constraint of a pose outside a limit the most violated limit) "
                                                       "or everywhere", choices=MEASURES)

    @property
    def atlas(self):
        """The :class:`~srspm_ctrl.analysis.atlas.AtlasSettings` these settings measure against."""
        return AtlasSettings(gain_threshold=self.gain_threshold, configuration_threshold=self.configuration_threshold,
                             wrench=tuple(self.wrench))

def _chunk_atlas(spec, settings, threads=None):
    """The atlas of ``spec`` in this process (built once per process: Dask workers keep theirs)."""
    from ..dynamics.model import load_model

    return atlas_for(load_model(spec), settings, threads)


def map_chunk(spec, settings, grid, start, stop, threads=None, measures="within_limits"):
    """Classify grid points ``start .. stop``: the arrays of one chunk (what a Dask task returns, on one thread).

    ``measures``: where the measures are computed (:meth:`~srspm_ctrl.analysis.atlas.Atlas.evaluate`).

    Returns
    -------
    dict of str -> ndarray
        ``feasible`` (bool), ``binding`` (int8), ``margin.NAME`` and ``index.NAME`` (float32).
    """
    atlas = _chunk_atlas(spec, settings, threads)
    classified = atlas.classify(atlas.evaluate(grid.poses(start, stop), measures=measures))
    out = {"feasible": classified.feasible, "binding": classified.binding.astype(np.int8)}
    out.update({f"margin.{k}": v.astype(np.float32) for k, v in classified.margins.items()})
    out.update({f"index.{k}": v.astype(np.float32) for k, v in classified.indices.items()})
    return out


@dataclasses.dataclass
class WorkspaceMap:
    """A workspace map.

    Attributes
    ----------
    model : Model
    grid : PoseGrid
    settings : AtlasSettings
    constraints : tuple of str
        The constraints, in the order ``binding`` indexes.
    feasible : (N,) bool
        Within every constraint, grid order.
    binding : (N,) int8
        The constraint that binds first (see :class:`~srspm_ctrl.analysis.atlas.Classified`).
    margins, indices : dict of str -> (N,) float32
        Per constraint its margin [its unit]; per index its value.
    summary : dict
        What ``workspace.json`` holds.
    """

    model: object
    grid: object
    settings: AtlasSettings
    constraints: tuple
    feasible: np.ndarray
    binding: np.ndarray
    margins: dict
    indices: dict
    summary: dict

    def array(self, values):
        """A per-point array (N,) reshaped to the grid, (n_1, ..., n_d)."""
        return np.asarray(values).reshape(self.grid.shape)

    def slice_through(self, centre=None, axes=(0, 1)):
        """The plane of two varied axes through the grid point nearest ``centre`` (default the safe zone's centre).

        Returns
        -------
        dict
            ``axes`` (two centre arrays), ``labels``, ``feasible``, ``binding``, ``margins`` and ``indices``
            as 2-D arrays (first axis along ``axes[0]``).
        """
        index = self._nearest(self.summary["centre"] if centre is None else centre)
        take = tuple(slice(None) if k in axes else index[k] for k in range(len(self.grid.shape)))

        def cut(values):
            out = self.array(values)[take]
            return out if axes[0] < axes[1] else out.T

        names = self.grid.varied_names
        return {"axes": [self.grid.axes[a] for a in axes], "labels": [names[a] for a in axes],
                "feasible": cut(self.feasible), "binding": cut(self.binding),
                "margins": {k: cut(v) for k, v in self.margins.items()},
                "indices": {k: cut(v) for k, v in self.indices.items()},
                "at": {names[k]: float(self.grid.axes[k][index[k]]) for k in range(len(index)) if k not in axes}}

    def _nearest(self, centre):
        return tuple(int(np.argmin(np.abs(a - c))) for a, c in zip(self.grid.axes, centre))

    def table(self, start=0, stop=None):
        """The points ``start .. stop`` (None: to the last) as columns: coordinates, ``feasible``, ``binding``
        (names), margins, indices."""
        coords = self.grid.coordinates(start, stop)
        out = {name: coords[:, i] for i, name in enumerate(self.grid.names)}
        out["feasible"] = self.feasible[start:stop]
        out["binding"] = np.asarray(self.constraints, dtype=object)[self.binding[start:stop]]
        out.update({f"{k}_margin": v[start:stop] for k, v in self.margins.items()})
        out.update({k: v[start:stop] for k, v in self.indices.items()})
        return out

    def save(self, out_dir, plots=True):
        """Write ``workspace.json``, the points (``points.parquet``, or ``points.csv`` without pyarrow), the
        slices' heat maps and ``workspace.html`` into ``out_dir`` (a fresh folder, or an earlier map's).

        Returns
        -------
        list of Path
        """
        from ..core.output import MARKERS, write_run

        return write_run(out_dir, lambda folder: self._write(Path(folder), plots), marker=MARKERS["workspace"])

    def _write(self, folder, plots):
        written = [_write_points(self, folder)]
        summary = dict(self.summary, points_file=written[0].name)
        if plots:
            from ..viz.workspace_plots import plot_workspace_slices, write_workspace_page

            written += plot_workspace_slices(self, folder)
            written.append(write_workspace_page(self, folder))
        path = folder / "workspace.json"
        path.write_text(json.dumps(jsonable(summary), indent=2, allow_nan=False) + "\n")
        return [path, *written]


def _write_points(wmap, folder, rows=CHUNK_POINTS):
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        pa = None
    n = wmap.grid.size
    if pa is not None:
        path = folder / "points.parquet"
        writer = None
        for start in range(0, n, rows):
            table = pa.table({k: pa.array(list(v) if v.dtype == object else v)
                              for k, v in wmap.table(start, start + rows).items()})
            if writer is None:
                writer = pq.ParquetWriter(path, table.schema)
            writer.write_table(table)
        writer.close()
        return path
    path = folder / "points.csv"
    with open(path, "w") as stream:
        for start in range(0, n, rows):
            cols = wmap.table(start, start + rows)
            if start == 0:
                stream.write(",".join(cols) + "\n")
            lines = zip(*[(v.astype(int) if v.dtype == bool else v).astype(str) for v in cols.values()])
            stream.writelines(",".join(line) + "\n" for line in lines)
    return path


def _plan_digest(model, grid, settings, chunk_points, measures):
    text = json.dumps({"model": model.spec.digest(), "grid": grid.to_dict(), "settings": dataclasses.asdict(settings),
                       "chunk_points": chunk_points, "measures": measures}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


class _ChunkStore:
    """Finished chunks of a map kept beside its output folder until the map is written (for resuming)."""

    def __init__(self, out_dir, digest):
        out = Path(out_dir)
        self.folder = out.parent / f".{out.name}.partial"
        plan = self.folder / "plan.json"
        if self.folder.is_dir():
            try:
                same = json.loads(plan.read_text()).get("digest") == digest
            except (OSError, ValueError):
                same = False
            if not same:  # an earlier, different map's chunks: they cannot serve this one
                shutil.rmtree(self.folder, ignore_errors=True)
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            plan.write_text(json.dumps({"digest": digest}) + "\n")
        except OSError as exc:
            raise OutputError(f"cannot keep the map's chunks: {exc.strerror or exc}", path=self.folder) from None

    def done(self):
        return {int(p.stem.split("-")[1]) for p in self.folder.glob("chunk-*.npz")}

    def load(self, k):
        with np.load(self.folder / f"chunk-{k:06d}.npz") as data:
            return {name: data[name] for name in data.files}

    def save(self, k, arrays):
        tmp = self.folder / f"writing-{k:06d}.npz"
        with open(tmp, "wb") as stream:
            np.savez(stream, **arrays)
        os.replace(tmp, self.folder / f"chunk-{k:06d}.npz")

    def remove(self):
        shutil.rmtree(self.folder, ignore_errors=True)


def workspace(model, settings=None, *, out_dir=None, plots=True, scheduler=None, progress=None, **options):
    """Map where a model can go: every pose of a grid classified by every constraint and scored.

    Parameters
    ----------
    model : Model or str
        The model, or a shipped name or path.
    settings : WorkspaceSettings, optional
        ``**options`` override single fields: the grid (``orientation_rpy_deg``, ``position``, ``box_min``,
        ``box_max``, ``resolution``: positions at an orientation, the default level, orientations at a
        position, or a 6-D box; the model file's ``workspace`` box by default), the payload's ``wrench``
        (force [N], moment [N m], world axes, at the platform's centre; default none: the machine's own
        weight), the singularity measures' ``gain_threshold`` and ``configuration_threshold``,
        ``chunk_points`` (poses per chunk) and ``workers`` (a local Dask cluster of this many worker
        processes; default in this process).
    out_dir : str or Path, optional
        Write the map there (``WorkspaceMap.save``); its finished chunks are kept beside it until
        then, and a map interrupted part-way resumes from them.
    plots : bool
        With ``out_dir``: the slices' heat maps and the 3-D page too.
    scheduler : str or dask.distributed.Client, optional
        A running Dask scheduler's address (or a client) instead.
    progress : callable, optional
        ``progress(done_points, total_points)``.

    Returns
    -------
    WorkspaceMap

    Raises
    ------
    InputError
        A bad argument (named); :class:`~srspm_ctrl.errors.SpecError` for an unknown model.
    """
    from ..dynamics.model import Model, load_model

    started = time.perf_counter()
    model = model if isinstance(model, Model) else load_model(model)
    options = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in options.items()}
    cfg = WorkspaceSettings.from_options(settings, **options)
    chunk_points, workers = cfg.chunk_points, cfg.workers
    settings = cfg.atlas
    grid = pose_grid(model, orientation_rpy_deg=cfg.orientation_rpy_deg, position=cfg.position,
                     box_min=cfg.box_min, box_max=cfg.box_max, resolution=cfg.resolution)
    atlas = atlas_for(model, settings)
    constraints = tuple(atlas.constraint_groups) + ("gain_singularity", "configuration_singularity")
    n_chunks = math.ceil(grid.size / chunk_points)
    store = None if out_dir is None else _ChunkStore(out_dir, _plan_digest(model, grid, settings, chunk_points,
                                                                             cfg.measures))
    if out_dir is not None:
        from ..core.output import MARKERS, plan_run_folders

        # refuse an unusable folder before computing anything
        plan_run_folders(out_dir, ["workspace"], marker=MARKERS["workspace"])
    finished = store.done() if store else set()
    arrays = {}
    counts = {"points": 0}

    def accept(k, chunk):
        arrays[k] = chunk
        if store is not None and k not in finished:
            store.save(k, chunk)
        counts["points"] += len(chunk["feasible"])
        if progress is not None:
            progress(counts["points"], grid.size)

    for k in sorted(finished):
        accept(k, store.load(k))
    pending = [k for k in range(n_chunks) if k not in finished]
    bounds = {k: (k * chunk_points, min((k + 1) * chunk_points, grid.size)) for k in pending}
    on_dask = bool(pending) and (workers is not None or scheduler is not None)
    compile_s = 0.0
    if pending and not on_dask:
        compile_started = time.perf_counter()
        atlas.compiled_margins  # noqa: B018 - compiled (or loaded from the cache) before the clock of the first chunk
        compile_s = time.perf_counter() - compile_started
    compute_started = time.perf_counter()
    if on_dask:
        _map_on_dask(model, settings, grid, bounds, workers or 2, scheduler, accept, cfg.measures)
    else:
        for k in pending:
            accept(k, map_chunk(model.spec, settings, grid, *bounds[k], measures=cfg.measures))
    compute_s = time.perf_counter() - compute_started
    joined = {name: np.concatenate([arrays[k][name] for k in range(n_chunks)]) for name in arrays[0]}
    wmap = WorkspaceMap(model, grid, settings, constraints, joined.pop("feasible"), joined.pop("binding"),
                        {k[7:]: v for k, v in joined.items() if k.startswith("margin.")},
                        {k[6:]: v for k, v in joined.items() if k.startswith("index.")}, {})
    wmap.summary = _summarise(wmap, atlas)
    computed = sum(bounds[k][1] - bounds[k][0] for k in pending)
    wmap.summary.update(chunks=n_chunks, resumed_chunks=len(finished), computed_points=computed,
                        compile_s=compile_s, compute_s=compute_s, poses_per_s=computed / compute_s if computed and compute_s > 0 else None,
                        compiled=bool(atlas.compiled_margins.is_a("External")) if pending else None,
                        workers=None if workers is None and scheduler is None else (workers or "scheduler"))
    wmap.summary["wall_s"] = time.perf_counter() - started
    if out_dir is not None:
        wmap.save(out_dir, plots=plots)
        store.remove()
    return wmap


def _map_on_dask(model, settings, grid, bounds, workers, scheduler, accept, measures):
    """The pending chunks as Dask tasks; each accepted (and kept) as it completes."""
    from dask.distributed import as_completed

    from ..core.cluster import dask_client

    client, cluster, _, owned = dask_client(workers, scheduler)
    try:
        spec = client.scatter(model.spec, broadcast=True)
        # one thread per task: the cluster's processes are the parallelism
        futures = {client.submit(map_chunk, spec, settings, grid, *bounds[k], 1, measures, pure=False): k
                   for k in bounds}
        for future in as_completed(futures):
            accept(futures[future], future.result())
    finally:
        if owned:
            client.close()
        if cluster is not None:
            cluster.close()


def _summarise(wmap, atlas):
    """``workspace.json``'s content: volumes, the safe zone around home, singularity margins, index ranges."""
    grid, model, settings = wmap.grid, wmap.model, wmap.settings
    cell = grid.cell_volume
    feasible = wmap.feasible
    centre = _centre(model, grid)
    ball, limited = _safe_ball(wmap, centre, model.characteristic_length)
    if ball is not None and grid.ball_unit == "deg":
        ball = math.degrees(ball)  # in the unit the box is given and the safe box reported in
    box = _safe_box(wmap, centre)
    lost = {name: float(np.count_nonzero(_violated(wmap, name)) * cell) for name in wmap.constraints}
    singular = {}
    margin = None
    for name, threshold in (("gain", settings.gain_threshold), ("configuration", settings.configuration_threshold)):
        values = wmap.indices[name]
        inside = values[feasible]
        if inside.size:
            k = int(np.flatnonzero(feasible)[np.argmin(inside)])
            singular[name] = {"min": float(values[k]), "threshold": threshold,
                              "at": dict(zip(grid.names, map(float, grid.coordinates(k, k + 1)[0])))}
            margin = min(margin, float(values[k] - threshold)) if margin is not None else float(values[k] - threshold)
    unit = model.mechanism.actuator_unit
    scores = {}
    for name in ("dexterity", "effort", "transmission"):
        inside = wmap.indices[name][feasible]
        if inside.size:
            scores[name] = {"min": float(np.min(inside)), "mean": float(np.mean(inside)), "max": float(np.max(inside))}
    return {
        "model": model.spec.name, "mechanism": model.spec.mechanism, "map": grid.kind, "grid": grid.to_dict(),
        "points": grid.size, "volume": float(np.count_nonzero(feasible) * cell), "volume_unit": grid.volume_unit,
        "box_volume": float(grid.size * cell), "feasible_fraction": float(np.mean(feasible)),
        "volume_lost": lost,
        "binding_fraction": {name: float(np.mean(wmap.binding == i)) for i, name in enumerate(wmap.constraints)},
        "centre": [float(c) for c in centre],
        "safe_ball_radius": ball, "safe_ball_unit": grid.ball_unit,
        "safe_ball_limited_by_box": limited, "safe_box": box,
        "min_singularity_margin": margin, "singularity": singular,
        "thresholds": {"gain": settings.gain_threshold, "configuration": settings.configuration_threshold},
        "wrench": list(settings.wrench), "scores": scores,
        "units": {"effort": unit, "transmission": f"{'m' if unit == 'N' else 'rad'}/s per m/s",
                  **{f"{name}_margin": atlas.unit_of(name) if name in atlas.constraint_groups else "-"
                     for name in wmap.constraints}},
        "characteristic_length_m": model.characteristic_length,
    }


def _violated(wmap, name):
    """Where constraint ``name`` is violated ((N,) bool): a limit within reach; a singularity where its measure was
    computed (NaN elsewhere: outside a limit, ``measures="within_limits"``) and is not above its threshold."""
    margin = wmap.margins[name]
    if name == "reach":
        return ~(margin > 0)
    bad = margin <= 0 if name.endswith("singularity") else ~(margin >= 0)
    return bad & (wmap.margins["reach"] > 0)


def _centre(model, grid):
    """Home in the grid's varied coordinates [m, deg]: the safe zone's centre."""
    return home_coordinates(model)[list(grid.varied)]


def _scaled(grid, values, length):
    """Grid coordinates in the safe ball's units: metres, and radians (times ``length`` where positions vary too)."""
    out = np.array(values, dtype=float)
    for k, v in enumerate(grid.varied):
        if v >= 3:
            out[..., k] = np.radians(out[..., k]) * (length if grid.mixed else 1.0)
    return out


def _safe_ball(wmap, centre, length):
    """The largest ball around ``centre`` holding no infeasible grid point, and whether the box limits it."""
    grid = wmap.grid
    lows = np.array([a[0] - s / 2 for a, s in zip(grid.axes, grid.spacing)])
    highs = np.array([a[-1] + s / 2 for a, s in zip(grid.axes, grid.spacing)])
    if np.any(centre < lows) or np.any(centre > highs):
        return None, None
    c = _scaled(grid, centre, length)
    to_box = float(np.min(np.minimum(c - _scaled(grid, lows, length), _scaled(grid, highs, length) - c)))
    radius = math.inf
    bad = np.flatnonzero(~wmap.feasible)
    for start in range(0, bad.size, CHUNK_POINTS):
        rows = bad[start:start + CHUNK_POINTS]
        points = grid.coordinates_of(rows)[:, list(grid.varied)]
        radius = min(radius, float(np.min(np.linalg.norm(_scaled(grid, points, length) - c, axis=1))))
    return (to_box, True) if to_box <= radius else (radius, False)


def _safe_box(wmap, centre):
    """The box around the grid point nearest ``centre`` grown one cell at a time, axis by axis in turn, while every
    point in it is feasible: ``{"min", "max"}`` [grid units], or None when that point is infeasible."""
    feasible = wmap.array(wmap.feasible)
    grid = wmap.grid
    index = wmap._nearest(centre)
    if not feasible[index]:
        return None
    low, high = list(index), list(index)
    grown = True
    while grown:
        grown = False
        for k in range(feasible.ndim):
            for side in (-1, 1):
                trial_low, trial_high = list(low), list(high)
                if side < 0:
                    trial_low[k] -= 1
                else:
                    trial_high[k] += 1
                if trial_low[k] < 0 or trial_high[k] >= feasible.shape[k]:
                    continue
                face = tuple(slice(trial_low[j], trial_high[j] + 1) if j != k else
                             (trial_low[k] if side < 0 else trial_high[k]) for j in range(feasible.ndim))
                if feasible[face].all():
                    low, high, grown = trial_low, trial_high, True
    half = [s / 2 for s in grid.spacing]
    return {"min": [float(grid.axes[k][low[k]] - half[k]) for k in range(len(low))],
            "max": [float(grid.axes[k][high[k]] + half[k]) for k in range(len(high))],
            "unit": ["m" if v < 3 else "deg" for v in grid.varied]}

