"""Workspace maps of lower-mobility models, in their task coordinates, against each leg's geometry by hand.

A task of fewer than six coordinates is mapped in those alone: positions [m], and each Gibbs component as the
angle ``2 atan(c_i)`` [deg]. The references here share no code with the models: a leg closes where its
elbow circle (or crank circle) comes within a rod's (or distal link's) length of the point it must reach,
and a Delta's arm angle is the root of the rod's length found by bisection.
"""

import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.analysis.grids import pose_grid
from srspm_ctrl.analysis.workspace import workspace


def _delta_legs(spec, positions):
    """Per pose and leg: whether the leg closes, and its arm angle with the elbow outwards (NaN where it does not)."""
    big_r, r = spec.value("base", "radius"), spec.value("platform", "radius")
    a, b = spec.value("arm", "length"), spec.value("rod", "length")
    closes, angles = [], []
    theta = np.linspace(-np.pi, np.pi, 4001)
    for i in range(3):
        phi = 2 * np.pi * i / 3
        e, t, z = np.array([np.cos(phi), np.sin(phi), 0.0]), np.array([-np.sin(phi), np.cos(phi), 0.0]), np.eye(3)[2]
        target = positions + r * e - big_r * e  # the forearm's centre line ends here, from the motor axis
        in_plane, off_plane = np.hypot(target @ e, target @ z), target @ t
        near, far = np.hypot(off_plane, in_plane - a), np.hypot(off_plane, in_plane + a)
        closes.append((near < b) & (b < far))

        def gap(k, th):  # the rod's squared length minus b^2 at arm angles th (downwards positive), pose k
            elbow = a * (np.multiply.outer(np.cos(th), e) - np.multiply.outer(np.sin(th), z))
            return np.sum((target[k] - elbow) ** 2, axis=-1) - b ** 2

        root = np.full(len(positions), np.nan)
        for k in np.flatnonzero(closes[-1]):
            sampled = np.sign(gap(k, theta))
            roots = []
            for j in np.flatnonzero(sampled[:-1] != sampled[1:]):
                lo, hi = theta[j], theta[j + 1]
                for _ in range(60):  # bisection
                    mid = 0.5 * (lo + hi)
                    lo, hi = (mid, hi) if np.sign(gap(k, mid)) == sampled[j] else (lo, mid)
                roots.append(lo)
            root[k] = max(roots, key=np.cos)  # of the two elbows, the one further out from the motor axis
        angles.append(root)
    return np.column_stack(closes), np.column_stack(angles)


def test_a_deltas_map_in_x_y_z_is_its_legs_reach_and_arm_angles_by_hand():
    model = sc.load_model("delta")
    box = dict(box_min=[-0.9, -0.9, -1.3], box_max=[0.9, 0.9, -0.2], resolution=[10, 10, 12])
    wmap = workspace(model, **box)
    assert wmap.summary["map"] == "task" and wmap.grid.varied_names == ("x", "y", "z")
    positions = wmap.grid.coordinates()[:, 0:3]
    assert np.array_equal(wmap.grid.poses(), positions)  # the task is the position: nothing converted
    closes, angles = _delta_legs(model.spec, positions)
    reach = wmap.margins["reach"] > 0
    assert 0.2 < reach.mean() < 0.8  # the box crosses the reach boundary (measured 0.47)
    np.testing.assert_array_equal(reach, closes.all(axis=1))
    low, high = model.spec.value("limits")["actuator"]
    inside = reach & np.all((angles > low + 1e-6) & (angles < high - 1e-6) | (angles < low - 1e-6)
                            | (angles > high + 1e-6), axis=1)  # no angle within 1e-6 rad of a bound
    expected = np.all((angles >= low) & (angles <= high), axis=1)
    assert 0 < np.count_nonzero(inside & ~expected) and 0 < np.count_nonzero(inside & expected)  # both sides
    np.testing.assert_array_equal((wmap.margins["stroke"] >= 0)[inside], expected[inside])
    # the volume: feasible cells times the cell's volume [m^3]
    cell = np.prod([(hi - lo) / k for lo, hi, k in zip(box["box_min"], box["box_max"], box["resolution"])])
    assert wmap.summary["volume_unit"] == "m^3"
    assert wmap.summary["volume"] == pytest.approx(np.count_nonzero(wmap.feasible) * cell, rel=1e-12)


def test_a_five_bars_map_is_the_plane_its_two_chains_reach():
    model = sc.load_model("five_bar")
    wmap = workspace(model, box_min=[-0.6, -0.3], box_max=[0.6, 0.6], resolution=[48, 36])
    assert wmap.grid.varied_names == ("x", "z") and wmap.summary["volume_unit"] == "m^2"
    xz = wmap.grid.poses()
    l1, l2 = model.spec.value("crank", "length"), model.spec.value("distal", "length")
    closes = np.ones(len(xz), bool)
    for base in np.asarray(model.spec.value("base", "points"), float):
        distance = np.hypot(xz[:, 0] - base[0], xz[:, 1] - base[2])
        clear = (np.abs(distance - (l1 + l2)) > 1e-9) & (np.abs(distance - abs(l1 - l2)) > 1e-9)
        assert clear.all()  # no grid point on a reach circle
        closes &= (abs(l1 - l2) < distance) & (distance < l1 + l2)
    assert 0.2 < closes.mean() < 0.8
    np.testing.assert_array_equal(wmap.margins["reach"] > 0, closes)
    # the held coordinates are the mechanism's: y = 0, level
    coordinates = wmap.grid.coordinates()
    assert np.all(coordinates[:, [1, 3, 4, 5]] == 0.0)


def test_an_angle_of_a_task_grid_is_2_atan_of_its_gibbs_component_and_a_3rrrs_is_its_yaw():
    model = sc.load_model("rrr3_planar")
    grid = pose_grid(model, box_min=[-0.02, -0.02, -40.0], box_max=[0.02, 0.02, 40.0], resolution=4)
    assert grid.varied_names == ("x", "y", "c3_angle_deg") and grid.volume_unit == "m^2 rad"
    coordinates, poses = grid.coordinates(), grid.poses()
    assert poses.shape == (64, 3)
    np.testing.assert_allclose(poses[:, 2], np.tan(np.radians(coordinates[:, 5]) / 2), rtol=0, atol=1e-15)
    # the whole pose the closures give at each grid pose turns by that yaw about z
    whole = model.whole_poses(np.asarray(model.task_functions["inverse_kinematics"].map(len(poses))(poses.T)).T)
    yaw = 2 * np.degrees(np.arctan(whole[:, 5]))
    np.testing.assert_allclose(yaw, coordinates[:, 5], rtol=0, atol=1e-9)
    assert grid.cell_volume == pytest.approx(0.01 * 0.01 * np.radians(20.0), rel=1e-12)
    # a 3-PRS maps z and its two tilts; its default box is the model file's, each c_i's half width as an angle
    prs = sc.load_model("prs3")
    grid = pose_grid(prs, resolution=3)
    centre, half = prs.mechanism.workspace
    lows = [a[0] - s / 2 for a, s in zip(grid.axes, grid.spacing)]
    np.testing.assert_allclose(lows, [centre[0] - half[0], -np.degrees(2 * np.arctan(half[1])),
                                      -np.degrees(2 * np.arctan(half[2]))], rtol=1e-12)
    assert grid.varied_names == ("z", "c1_angle_deg", "c2_angle_deg") and grid.ball_unit == "m" and grid.mixed


@pytest.mark.parametrize("options, argument, message", [
    ({"orientation_rpy_deg": [0.0, 0.0, 0.0]}, "orientation_rpy_deg", "mapped in its task coordinates (x, y, z)"),
    ({"position": [0.0, 0.0, -0.8]}, "position", "not a fixed position"),
    ({"box_min": [-0.1] * 6, "box_max": [0.1] * 6}, "box_min", "expected 3 numbers, got 6"),
])
def test_a_lower_mobility_map_refuses_a_fixed_orientation_or_a_whole_pose_box(options, argument, message):
    with pytest.raises(sc.InputError, match=message.replace("(", r"\(").replace(")", r"\)")) as caught:
        workspace("delta", resolution=2, **options)
    assert caught.value.argument == argument


@pytest.mark.parametrize("box, limited", [((0.2, 90.0), True), ((0.3, 170.0), False)])
def test_a_mixed_task_maps_safe_ball_counts_an_angle_as_its_arc_at_the_characteristic_length(box, limited):
    # the 3-RRR's x, y [m] and its turn [deg]: the ball about home is in metres, a turn of phi counting L phi;
    # its radius is the nearest infeasible cell centre or the box's nearest face, whichever is nearer
    model = sc.load_model("rrr3_planar")
    half, angle = box
    wmap = workspace(model, box_min=[-half, -half, -angle], box_max=[half, half, angle], resolution=[16, 16, 18])
    length = model.characteristic_length
    cells = wmap.grid.coordinates()[:, [0, 1, 5]]
    scaled = np.column_stack([cells[:, 0], cells[:, 1], length * np.radians(cells[:, 2])])
    nearest_bad = np.min(np.linalg.norm(scaled[~wmap.feasible], axis=1))
    to_box = min(half, length * np.radians(angle))
    summary = wmap.summary
    assert summary["safe_ball_unit"] == "m" and summary["safe_ball_limited_by_box"] is limited
    assert summary["safe_ball_radius"] == pytest.approx(min(nearest_bad, to_box), rel=1e-12)
    assert pose_grid(sc.load_model("five_bar")).shape == (512, 512)  # a 2-D map's default: 512 cells per axis
