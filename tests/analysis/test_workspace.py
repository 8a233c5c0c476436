"""Workspace maps: volumes, the safe zone, files, resuming, Dask, bad input, and margins along a reference."""

import json

import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.analysis.grids import pose_grid, poses_of
from srspm_ctrl.analysis.workspace import workspace
from srspm_ctrl.cli import main
from srspm_ctrl.core.geometry import rpy_to_gibbs

from support import HOME, REPO
from legs import ups_legs

# the SRSPM with strokes that bind inside a box around home (the shipped ones do not)
SHORT = {"limits": {"actuator": [1.0, 1.5]}}
BOX = dict(box_min=[-0.6, -0.6, 0.6], box_max=[0.6, 0.6, 1.7])


@pytest.fixture(scope="module")
def short():
    return sc.load_model("srspm", SHORT)


def test_grid_poses_are_the_rpy_rotations_and_refuse_bad_boxes(short):
    grid = pose_grid(short, position=[0, 0, 1.1], box_min=[-20, -10, -30], box_max=[20, 10, 30], resolution=4)
    coords = grid.coordinates()
    assert coords.shape == (64, 6) and np.allclose(coords[:, 0:3], [0, 0, 1.1])
    for row, pose in zip(coords, grid.poses()):
        assert np.allclose(pose[3:6], np.asarray(rpy_to_gibbs(*np.radians(row[3:6]))).ravel(), atol=1e-14)
    assert np.allclose(poses_of(coords[:1])[0, 3:6], grid.poses(0, 1)[0, 3:6])
    for kwargs, flag in (({"box_min": [0, 0, 1], "box_max": [0, 1, 2]}, "box_max"),      # empty
                         ({"box_min": [1, 0, 1], "box_max": [0, 1, 2]}, "box_max"),      # inverted
                         ({"box_min": [0, 0], "box_max": [1, 1, 2]}, "box_min"),         # wrong length
                         ({"resolution": 1}, "resolution"), ({"resolution": 2.5}, "resolution"),
                         ({"resolution": 10 ** 5}, "resolution"),                       # more than the memory
                         ({"orientation_rpy_deg": [0, 0, 0], "position": [0, 0, 1]}, "position")):
        with pytest.raises(sc.InputError, match=flag):
            pose_grid(short, **kwargs)
    with pytest.raises(sc.InputError, match="finite") as info:  # a corner not finite: said so, by its flag
        pose_grid(short, box_min=[0.0, float("nan"), 1.0], box_max=[0.1, 0.1, 1.2])
    assert info.value.argument == "box_min"


def test_the_volume_converges_with_the_resolution(short):
    """Three resolutions: the Richardson estimate (order from the three) is within 1 % of the finest."""
    volumes = [workspace(short, resolution=n, plots=False, **BOX).summary["volume"] for n in (24, 48, 96)]
    coarse, middle, fine = volumes
    assert abs(fine - middle) < abs(middle - coarse)  # converging
    order = np.log2(abs(middle - coarse) / abs(fine - middle))
    richardson = fine + (fine - middle) / (2 ** order - 1)
    assert abs(richardson - fine) <= 0.01 * richardson, (volumes, order)


def test_the_map_and_its_safe_zone_against_the_legs_by_hand(short):
    wmap = workspace(short, resolution=24, plots=False, **BOX)
    s = wmap.summary
    lengths = _leg_lengths(wmap.grid.poses())
    inside = np.all((lengths >= 1.0) & (lengths <= 1.5), axis=1)
    assert np.array_equal(wmap.feasible, inside)  # no other constraint binds in this box
    assert s["volume"] == pytest.approx(inside.sum() * wmap.grid.cell_volume, rel=1e-12)
    assert s["volume_lost"]["stroke"] == pytest.approx((~inside).sum() * wmap.grid.cell_volume, rel=1e-12)
    # the safe ball: the nearest infeasible cell centre to home
    coords = wmap.grid.coordinates()[:, 0:3]
    nearest = np.min(np.linalg.norm(coords[~inside] - HOME[0:3], axis=1))
    assert s["safe_ball_radius"] == pytest.approx(nearest, rel=1e-12) and not s["safe_ball_limited_by_box"]
    box = s["safe_box"]
    within = np.all((coords >= np.array(box["min"])) & (coords <= np.array(box["max"])), axis=1)
    assert inside[within].all() and np.all(np.array(box["min"]) < HOME[0:3])
    assert s["min_singularity_margin"] > 0
    # every binding constraint of an infeasible point is the stroke; of a feasible one whatever is nearest
    assert set(wmap.table()["binding"][~inside]) == {"stroke"}


def _leg_lengths(poses):
    return np.array([np.linalg.norm(np.subtract(*ups_legs(x)[::-1]), axis=1) for x in poses])


def test_the_cli_writes_the_map_and_an_interrupted_map_resumes(tmp_path, capsys, short, monkeypatch):
    out = tmp_path / "ws"
    args = ["workspace", "srspm", "--out", str(out), "--resolution", "16", "--box-min", *map(str, BOX["box_min"]),
            "--box-max", *map(str, BOX["box_max"]), "--quiet"]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "position map of 4,096 poses" in printed and "workspace.json" in printed
    s = json.loads((out / "workspace.json").read_text())
    for key in ("volume", "volume_lost", "safe_ball_radius", "min_singularity_margin", "points", "wall_s"):
        assert key in s
    assert s["points"] == 4096 and s["volume"] == pytest.approx(1.2 * 1.2 * 1.1, rel=1e-9)  # shipped strokes
    for name in ("slice_x_y.png", "slice_x_z.png", "slice_y_z.png", "workspace.html", "points.parquet"):
        assert (out / name).stat().st_size > 1000
    import pyarrow.parquet as pq

    table = pq.read_table(out / "points.parquet")
    assert table.column_names[:8] == ["x", "y", "z", "roll_deg", "pitch_deg", "yaw_deg", "feasible", "binding"]
    assert table.num_rows == 4096
    # a map stopped after two chunks, started again: only the rest is computed, and the result is the same
    whole = workspace(short, resolution=20, plots=False, chunk_points=1000, **BOX)

    class Stop(Exception):
        pass

    def stop_after_two(done, total):
        if done >= 2000:
            raise Stop

    resumed_dir = tmp_path / "resumed"
    with pytest.raises(Stop):
        workspace(short, resolution=20, chunk_points=1000, out_dir=resumed_dir, plots=False,
                  progress=stop_after_two, **BOX)
    assert not resumed_dir.exists()
    resumed = workspace(short, resolution=20, chunk_points=1000, out_dir=resumed_dir, plots=False, **BOX)
    assert resumed.summary["resumed_chunks"] == 2 and resumed.summary["computed_points"] == 8000 - 2000
    assert np.array_equal(resumed.feasible, whole.feasible) and resumed.summary["volume"] == whole.summary["volume"]
    assert not any(p.name.endswith(".partial") for p in tmp_path.iterdir())  # the chunks removed once written
    # bad input: one line naming the flag, nothing written
    for bad, flag in ((["--resolution", "1"], "--resolution"), (["--wrench", "1", "2", "3", "4", "5", "nan"],
                                                                 "--wrench"),
                      (["--gain-threshold", "0"], "--gain-threshold"), (["--box-min", "0", "0", "2"], "--box-max")):
        assert main(["workspace", "srspm", "--out", str(tmp_path / "bad"), "--quiet", *bad]) == 2
        err = capsys.readouterr().err.strip()
        assert flag in err and len(err.splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "bad").exists()


def test_a_map_on_a_dask_cluster_equals_the_map_in_process(short):
    local = workspace(short, resolution=12, plots=False, chunk_points=500, **BOX)
    spread = workspace(short, resolution=12, plots=False, chunk_points=500, workers=2, **BOX)
    assert np.array_equal(local.feasible, spread.feasible) and np.array_equal(local.binding, spread.binding)
    assert spread.summary["workers"] == 2


def test_orientation_and_six_dimensional_maps(short):
    tilt = workspace(short, position=[0, 0, 1.1], resolution=10, plots=False)
    assert tilt.summary["map"] == "orientation" and tilt.summary["volume_unit"] == "rad^3"
    # the safe ball in degrees, as the box is given: the nearest infeasible cell centre to the level pose
    degrees = tilt.grid.coordinates()[:, 3:6]
    nearest = np.min(np.linalg.norm(degrees[~tilt.feasible], axis=1)) if (~tilt.feasible).any() else None
    assert tilt.summary["safe_ball_unit"] == "deg"
    if nearest is not None and not tilt.summary["safe_ball_limited_by_box"]:
        assert tilt.summary["safe_ball_radius"] == pytest.approx(nearest, rel=1e-12)
    else:  # the box ends first: half its narrowest side, in degrees
        half = min((a[-1] - a[0] + s) / 2 for a, s in zip(tilt.grid.axes, tilt.grid.spacing))
        assert tilt.summary["safe_ball_radius"] == pytest.approx(half, rel=1e-12)
    full = workspace(short, box_min=[-0.2, -0.2, 0.9, -10, -10, -10], box_max=[0.2, 0.2, 1.3, 10, 10, 10],
                     resolution=4, plots=False)
    assert full.summary["map"] == "full" and full.summary["points"] == 4 ** 6
    lengths = _leg_lengths(full.grid.poses())
    assert np.array_equal(full.feasible, np.all((lengths >= 1.0) & (lengths <= 1.5), axis=1))
    # the safe box in the units its axes are given in: metres for positions, degrees for roll, pitch and yaw
    assert tilt.summary["safe_box"]["unit"] == ["deg", "deg", "deg"]
    assert full.summary["safe_box"]["unit"] == ["m", "m", "m", "deg", "deg", "deg"]


def test_a_path_grazing_a_limit_reports_the_margin_and_time_computed_by_hand(tmp_path):
    """The circle with the upper stroke just above its longest leg: the summary's stroke margin is the hand's."""
    from srspm_ctrl.scenarios.base import load_scenario

    spec = load_scenario("circle")
    trajectory, duration = spec.kind_object().reference(spec)
    times = np.linspace(0, duration, int(duration * 10000) + 1)
    lengths = _leg_lengths(trajectory.sample(times)[0])
    upper = float(lengths.max()) + 5e-4
    model = sc.load_model("srspm", {"limits": {"actuator": [0.5, upper]}})
    margins = sc.limit_margins(model, trajectory, duration)
    k = int(np.argmax(lengths.max(axis=1)))
    assert margins["stroke"]["margin"] == pytest.approx(5e-4, abs=1e-9)
    assert margins["stroke"]["time_s"] == pytest.approx(times[k], abs=1e-12)
    assert "upper" in margins["stroke"]["limit"]
    # the run's summary carries the same, and so does validate --json
    data = dict(spec.data, name="circle_grazing", model_overrides={"limits": {"actuator": [0.5, upper]}},
                duration=0.3)
    path = tmp_path / "grazing.yaml"
    import yaml

    path.write_text(yaml.safe_dump(data))
    report = tmp_path / "margins.json"
    assert main(["validate", str(path), "--json", str(report)]) == 0
    entry = json.loads(report.read_text())[str(path)]["limit_margins"]["stroke"]
    short_k = int(np.argmax(lengths[times <= 0.3].max(axis=1)))
    assert entry["margin"] == pytest.approx(upper - lengths[times <= 0.3].max(), abs=1e-9)
    assert entry["time_s"] == pytest.approx(times[short_k], abs=1e-12)


def test_every_shipped_reference_keeps_its_distance_from_every_limit():
    """No shipped scenario's reference comes within 1 mm or 1 deg of a limit, or near a singularity threshold."""
    from srspm_ctrl.scenarios.base import load_scenario, reference_margins

    checked = 0
    for path in sorted((REPO / "scenarios").glob("*.yaml")):
        margins = reference_margins(load_scenario(path))
        if margins is None:
            continue
        checked += 1
        for name, entry in margins.items():
            floor = {"m": 1e-3, "rad": np.radians(1.0)}.get(entry["unit"], 1e-3)
            assert entry["margin"] >= floor, (path.name, name, entry)
    assert checked >= 20


@pytest.mark.smoke
@pytest.mark.parametrize("options, argument", [
    ({"gain_threshold": 0.0}, "gain_threshold"), ({"configuration_threshold": -1.0}, "configuration_threshold"),
    ({"chunk_points": 0}, "chunk_points"), ({"workers": 0}, "workers"), ({"wrench": [0, 0, 1]}, "wrench"),
])
def test_the_python_api_refuses_what_the_command_refuses(short, options, argument):
    with pytest.raises(sc.InputError) as info:
        workspace(short, resolution=4, plots=False, **options)
    assert info.value.argument == argument


def test_a_map_saved_without_options_writes_its_figures(tmp_path, short):
    wmap = workspace(short, resolution=6, plots=False, **BOX)
    names = {p.name for p in wmap.save(tmp_path / "map")}
    assert {"workspace.json", "workspace.html"} <= names and any(n.endswith(".png") for n in names)


def test_a_safe_box_grows_away_from_a_grid_face_it_starts_on(short):
    """Home on the box's lower z face: the safe box cannot grow down, and grows up as far as the legs allow
    (checked against the cells' leg lengths by hand)."""
    wmap = workspace(short, box_min=[-0.1, -0.1, 1.1], box_max=[0.1, 0.1, 1.4], resolution=[3, 3, 7], plots=False)
    box, dz = wmap.summary["safe_box"], wmap.grid.spacing[2]
    assert box["min"][2] == pytest.approx(wmap.grid.axes[2][0] - dz / 2, abs=1e-12) == pytest.approx(1.1, abs=1e-12)
    feasible = wmap.array(wmap.feasible)
    top = next(k for k in range(feasible.shape[2]) if not feasible[:, :, :k + 1].all()) - 1 \
        if not feasible.all() else feasible.shape[2] - 1
    assert top >= 2 and box["max"][2] == pytest.approx(wmap.grid.axes[2][top] + dz / 2, abs=1e-12)


def test_the_safe_zone_is_centred_on_a_turned_home_in_the_maps_units():
    """A home turned in roll, pitch and yaw: the safe zone's centre is its position [m] and its roll, pitch and
    yaw [deg], computed here independently from the Gibbs vector's quaternion (scipy, extrinsic x-y-z)."""
    from scipy.spatial.transform import Rotation
    from srspm_ctrl.analysis.workspace import _centre

    gibbs = np.array([0.02, -0.03, 0.05])
    model = sc.load_model("srspm", {"home": [0.01, -0.02, 1.1, *gibbs]})
    rpy = Rotation.from_quat([*gibbs, 1.0]).as_euler("xyz", degrees=True)
    tilt = workspace(model, position=[0.01, -0.02, 1.1], resolution=3, plots=False)
    flat = workspace(model, resolution=3, plots=False, box_min=[-0.1, -0.1, 1.0], box_max=[0.1, 0.1, 1.2])
    assert np.allclose(_centre(model, tilt.grid), rpy, atol=1e-12) and np.abs(rpy).min() > 1.0
    assert np.allclose(_centre(model, flat.grid), [0.01, -0.02, 1.1], atol=1e-15)


def test_the_binding_constraint_is_the_smallest_margin_relative_to_its_scale(short):
    """Random margins for every entry of every constraint: the atlas binds the constraint whose entries' smallest
    margin / scale is least, as computed here entry by entry (singularity measures far above threshold)."""
    from srspm_ctrl.analysis.atlas import atlas_for

    atlas = atlas_for(short)
    rng = np.random.default_rng(3)
    n, k = 400, len(short.margin_names)
    margins = rng.uniform(1e-3, 1.0, size=(n, k))
    outputs = {"margins": margins, "conditioning": np.full((n, 3), 10.0), "effort": np.ones(n),
               "transmission": np.ones(n)}
    classified = atlas.classify(outputs)
    groups = atlas.constraint_groups
    relative = {name: np.min([margins[:, i] / scale for i, scale in entries], axis=0)
                for name, entries in groups.items()}
    for name, threshold in (("gain_singularity", atlas.settings.gain_threshold),
                            ("configuration_singularity", atlas.settings.configuration_threshold)):
        relative[name] = np.full(n, (10.0 - threshold) / threshold)
    expected = np.argmin(np.column_stack([relative[name] for name in classified.names]), axis=1)
    assert len(groups) >= 2 and len(set(expected.tolist())) >= 2  # more than one constraint binds somewhere
    assert np.array_equal(classified.binding, expected)


def test_margins_are_printed_with_their_unit_and_a_measure_without_one():
    from srspm_ctrl.analysis.margins import format_margins

    lines = format_margins({
        "stroke": {"margin": 0.0123, "unit": "m", "time_s": 1.25, "limit": "leg 3 length (upper)"},
        "gain_singularity": {"margin": 0.4, "unit": "-", "time_s": 0.5, "limit": "gain measure", "measure": 0.401},
    })
    assert lines == ["stroke: 0.0123 m at t = 1.25 s (leg 3 length (upper))",
                     "gain_singularity: 0.4 at t = 0.5 s (gain measure, measure 0.401)"]


def test_without_pyarrow_the_points_are_a_csv_with_feasibility_as_zero_or_one(tmp_path, short, monkeypatch):
    """The CSV the map falls back to (no pyarrow), read back: every column, feasibility 0 or 1 as numbers, the
    coordinates and margins to the digits numpy prints."""
    import builtins
    import csv

    from srspm_ctrl.analysis.workspace import _write_points

    wmap = workspace(short, resolution=4, plots=False, **BOX)
    real_import = builtins.__import__

    def no_pyarrow(name, *args, **kwargs):
        if name.startswith("pyarrow"):
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_pyarrow)
    path = _write_points(wmap, tmp_path, rows=25)  # several chunks
    with open(path) as stream:
        rows = list(csv.DictReader(stream))
    table = wmap.table()
    assert path.name == "points.csv" and len(rows) == wmap.grid.size and list(rows[0]) == list(table)
    assert [int(r["feasible"]) for r in rows] == wmap.feasible.astype(int).tolist()
    assert 0 < wmap.feasible.sum() < wmap.grid.size
    assert np.allclose([float(r["z"]) for r in rows], table["z"], rtol=1e-12)


def test_a_slice_is_indexed_along_its_axes_in_the_order_asked_and_the_grid_reports_the_box_it_covers(short):
    """``slice_through(axes=(a, b))``'s first index runs along axis a, whichever axis that is: each cell's
    feasibility is the legs' by hand at its own coordinates. The grid's ``min``/``max`` are the box asked for
    (cell centres half a spacing inside its faces)."""
    wmap = workspace(short, resolution=10, plots=False, **BOX)
    grid = wmap.grid.to_dict()
    assert grid["min"] == pytest.approx(BOX["box_min"], abs=1e-12)
    assert grid["max"] == pytest.approx(BOX["box_max"], abs=1e-12)
    # the plane passes through the grid point nearest the safe zone's centre
    nearest = [a[int(np.argmin(np.abs(a - c)))] for a, c in zip(wmap.grid.axes, wmap.summary["centre"])]
    for axes in ((0, 1), (1, 0), (2, 0)):
        cut = wmap.slice_through(axes=axes)
        first, second = cut["axes"]
        assert cut["feasible"].shape == (len(first), len(second))
        poses = []
        for i in range(len(first)):
            for j in range(len(second)):
                pose = np.array([*nearest, 0.0, 0.0, 0.0], dtype=float)
                pose[axes[0]], pose[axes[1]] = first[i], second[j]
                poses.append(pose)
        lengths = _leg_lengths(poses).reshape(len(first), len(second), 6)
        by_hand = np.all((lengths >= 1.0) & (lengths <= 1.5), axis=2)
        assert 0 < by_hand.sum() < by_hand.size  # the strokes bind in the plane
        assert np.array_equal(cut["feasible"].astype(bool), by_hand), axes


def test_the_volume_lost_to_a_singularity_counts_the_poses_within_every_limit():
    """Two passes: the volume lost to each singularity is the cells within reach and every limit whose measure is
    not above its threshold, counted on a one-pass map of the same grid; the limits' losses and the feasible
    volume are the one-pass map's."""
    model = sc.load_model("rss6")
    box = dict(box_min=[-0.45, -0.45, 0.15], box_max=[0.45, 0.45, 0.55], resolution=20, plots=False)
    two = sc.workspace(model, **box)
    one = sc.workspace(model, measures="everywhere", **box)
    cell = one.grid.cell_volume
    limits = [c for c in one.constraints if c not in ("reach", "gain_singularity", "configuration_singularity")]
    within = (one.margins["reach"] > 0) & np.all([one.margins[c] >= 0 for c in limits], axis=0)
    for name in ("gain_singularity", "configuration_singularity"):
        expected = np.count_nonzero(within & ~(one.margins[name] > 0)) * cell
        assert two.summary["volume_lost"][name] == pytest.approx(expected, rel=1e-12, abs=1e-15)
    assert two.summary["volume_lost"]["gain_singularity"] > 0  # singular cells inside the limits in this box
    for name in ("reach", *limits):
        assert two.summary["volume_lost"][name] == one.summary["volume_lost"][name]
    assert two.summary["volume"] == one.summary["volume"]
