"""Trajectories: each type against its defining formula, evaluated independently in numpy."""

import numpy as np
import pytest

from srspm_ctrl.errors import SpecError
from srspm_ctrl.trajectories import sinusoid, trajectory_from_dict, waypoints
from srspm_ctrl.core.geometry import gibbs_to_rpy

pytestmark = pytest.mark.smoke  # a cross-section of the suite for the inner loop (-m smoke)


def _rot(axis, a):
    c, s = np.cos(a), np.sin(a)
    return {"x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
            "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]


def _gibbs_rotation(c):
    cc = c @ c
    skew = np.array([[0, -c[2], c[1]], [c[2], 0, -c[0]], [-c[1], c[0], 0]])
    return ((1 - cc) * np.eye(3) + 2 * np.outer(c, c) + 2 * skew) / (1 + cc)


def _rpy(roll, pitch, yaw):
    return _rot("z", yaw) @ _rot("y", pitch) @ _rot("x", roll)


def _derivatives_by_differences(traj, t, h=1e-5):
    x = lambda s: traj(s)[0]  # noqa: E731
    return (x(t + h) - x(t - h)) / (2 * h), (x(t + h) - 2 * x(t) + x(t - h)) / h**2


def test_sinusoid_is_its_formula_with_roll_pitch_yaw_composed_z_y_x():
    amp = np.array([0.1, 0.05, 0.03, 8.0, 6.0, 10.0])
    freq = np.array([0.7, 0.3, 1.7, 0.5, 0.9, 1.1])
    phase = np.array([0.0, 0.4, 1.5, 0.2, 0.7, 1.9])
    mean_rpy = np.array([2.0, -3.0, 5.0])
    traj = sinusoid(centre=(0.1, 0.0, 1.1), orientation_rpy_deg=mean_rpy, amplitude=amp, frequency=freq, phase=phase)
    for t in (0.0, 0.37, 1.9):
        x, xd, xdd = traj(t)
        wave = amp * np.sin(2 * np.pi * freq * t + phase)
        assert np.allclose(x[:3], np.r_[0.1, 0.0, 1.1] + wave[:3], rtol=0, atol=1e-15)
        angles = np.radians(mean_rpy + wave[3:])
        assert np.allclose(_gibbs_rotation(x[3:6]), _rpy(*angles), rtol=0, atol=1e-14)
        fd_v, fd_a = _derivatives_by_differences(traj, t)
        assert np.allclose(xd, fd_v, rtol=0, atol=1e-8) and np.allclose(xdd, fd_a, rtol=0, atol=1e-4)
    assert traj.duration == pytest.approx(1 / 0.3)


def test_gibbs_roll_pitch_yaw_round_trip():
    rng = np.random.default_rng(0)
    for _ in range(20):
        rpy = rng.uniform(-1.2, 1.2, 3)
        rot = _rpy(*rpy)
        c = np.array([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1]]) / (1 + np.trace(rot))
        assert np.allclose(gibbs_to_rpy(c), rpy, rtol=0, atol=1e-12)


def test_held_orientation_in_degrees_equals_the_gibbs_vector():
    rpy = [5.0, -10.0, 20.0]
    traj = trajectory_from_dict({"type": "circle", "orientation_rpy_deg": rpy})
    assert np.allclose(_gibbs_rotation(traj(0.3)[0][3:6]), _rpy(*np.radians(rpy)), rtol=0, atol=1e-14)
    with pytest.raises(SpecError, match="not both"):
        trajectory_from_dict({"type": "circle", "orientation_rpy_deg": rpy, "orientation": [0, 0, 0]})


ROWS = np.array([
    [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
    [0.5, 0.1, -0.05, 1.05, 4.0, -2.0, 6.0],
    [1.2, 0.05, 0.1, 0.95, -3.0, 5.0, -8.0],
    [2.0, -0.1, 0.0, 1.0, 0.0, 0.0, 0.0],
])


def test_waypoints_pass_through_their_points_and_are_twice_continuous():
    traj = waypoints(ROWS)
    for row in ROWS:
        x = traj(row[0])[0]
        assert np.allclose(x[:3], row[1:4], rtol=0, atol=1e-14)
        assert np.allclose(_gibbs_rotation(x[3:6]), _rpy(*np.radians(row[4:7])), rtol=0, atol=1e-14)
    for t_knot in ROWS[1:-1, 0]:  # position, velocity and acceleration equal on both sides of an interior knot
        before, after = traj(t_knot - 1e-9), traj(t_knot + 1e-9)
        for k, tol in ((0, 1e-8), (1, 1e-7), (2, 1e-5)):
            assert np.allclose(before[k], after[k], rtol=0, atol=tol)
    assert np.allclose(traj(0.0)[1], 0, atol=1e-14) and np.allclose(traj(2.0)[1], 0, atol=1e-14)  # clamped ends
    assert np.allclose(traj(3.0)[0][:3], ROWS[-1, 1:4]) and np.allclose(traj(3.0)[1], 0)  # held after the end
    t = 0.8
    fd_v, fd_a = _derivatives_by_differences(traj, t)
    assert np.allclose(traj(t)[1], fd_v, rtol=0, atol=1e-8) and np.allclose(traj(t)[2], fd_a, rtol=0, atol=1e-4)


def test_waypoints_from_a_csv_file_equal_the_inline_rows(tmp_path):
    csv = tmp_path / "motion.csv"
    csv.write_text("t,x,y,z,roll_deg,pitch_deg,yaw_deg\n" + "\n".join(",".join(repr(float(v)) for v in r) for r in ROWS))
    scenario = tmp_path / "scenario.yaml"
    from_file = trajectory_from_dict({"type": "waypoints", "file": "motion.csv"}, file=scenario)
    inline = trajectory_from_dict({"type": "waypoints", "points": ROWS.tolist()}, file=scenario)
    for t in np.linspace(0, 2, 9):
        assert np.array_equal(from_file(t)[0], inline(t)[0])


@pytest.mark.parametrize("rows, match", [
    ([[0.0, 0, 0, 1, 0, 0, 0]], "at least two rows"),
    ([[0.0, 0, 0, 1, 0, 0, 0], [0.0, 0, 0, 1, 0, 0, 0]], "increase strictly"),
    ([[0.0, 0, 0, 1, 0, 0, 0], [1.0, 0, 0, 1, 0, 0]], "7 numbers"),
    ([[0.0, 0, 0, 1, 0, 0, 0], [1.0, 0, 0, 1, 0, 0, 500]], "360 deg"),
])
def test_bad_waypoints_are_refused_by_key(rows, match):
    with pytest.raises(SpecError, match=match) as err:
        trajectory_from_dict({"type": "waypoints", "points": rows})
    assert err.value.key == "trajectory.points"


def test_bad_waypoint_files_are_refused_by_key(tmp_path):
    scenario = tmp_path / "s.yaml"
    (tmp_path / "bad.csv").write_text("time,x\n0,1\n")
    (tmp_path / "worse.csv").write_text("t,x,y,z,roll_deg,pitch_deg,yaw_deg\n0,0,0,1,0,0,0\n1,0,zero,1,0,0,0\n")
    for name, match in (("missing.csv", "cannot read"), ("bad.csv", "header"), ("worse.csv", "line 3")):
        with pytest.raises(SpecError, match=match) as err:
            trajectory_from_dict({"type": "waypoints", "file": name}, file=scenario)
        assert err.value.key == "trajectory.file"
    with pytest.raises(SpecError, match="either file or points"):
        trajectory_from_dict({"type": "waypoints"}, file=scenario)


def test_a_reference_that_is_not_finite_is_refused():
    # a roll of 180 degrees has no Gibbs vector: the sinusoid passes through it
    with pytest.raises(SpecError, match="not finite"):
        trajectory_from_dict({"type": "sinusoid", "amplitude": [0, 0, 0, 180, 0, 0], "frequency": [0, 0, 0, 1, 0, 0]})


def test_the_fourier_series_starts_at_its_pose_and_its_rates_are_its_derivatives():
    """Rates by AD equal the closed-form series; zero rest residual gives rest at 0 and at the period (1e-12)."""
    from srspm_ctrl.trajectories.fourier import fourier, fourier_basis, rest_residual

    rng = np.random.default_rng(3)
    sine, cosine = rng.normal(0, 0.05, (6, 4)), rng.normal(0, 0.05, (6, 4))
    sine[:, -1] = -sine[:, :-1].sum(axis=1)  # sum_k a_k = 0
    cosine[:, -1] = -(cosine[:, :-1] @ np.arange(1, 4)) / 4  # sum_k k b_k = 0
    assert np.max(np.abs(rest_residual(sine, cosine))) < 1e-15
    start = np.array([0.0, 0.0, 1.1, 0.0, 0.0, 0.0])
    traj = fourier(start, 0.2, sine, cosine)
    assert traj.duration == pytest.approx(5.0)
    times = np.linspace(0.0, 5.0, 41)
    x, xd, xdd = traj.sample(times)
    pos, vel, acc = fourier_basis(times, 0.2, 4)
    coeffs = np.hstack([sine, cosine]).T
    assert np.max(np.abs(x - (start + pos @ coeffs))) < 1e-12
    assert np.max(np.abs(xd - vel @ coeffs)) < 1e-12 and np.max(np.abs(xdd - acc @ coeffs)) < 1e-12
    for k in (0, -1):
        assert np.max(np.abs(x[k] - start)) < 1e-12
        assert np.max(np.abs(xd[k])) < 1e-12 and np.max(np.abs(xdd[k])) < 1e-12


@pytest.mark.parametrize("sine, message", [
    ([[0.1, 0.2]] * 5, "6 lists"),
    ([[0.1, 0.2]] * 5 + [[0.1]], "6 lists"),
    ([["a", 0.2]] * 6, "expected numbers"),
])
def test_a_malformed_fourier_series_is_refused_with_its_key(sine, message):
    data = {"type": "fourier", "start": [0, 0, 1.1, 0, 0, 0], "base_frequency": 0.1, "sine": sine,
            "cosine": [[0.0, 0.0]] * 6}
    with pytest.raises(SpecError, match=r"trajectory\.sine.*" + message):
        trajectory_from_dict(data, file="x.yaml")


def test_a_sinusoid_file_section_holds_its_mean_orientation_given_as_roll_pitch_yaw():
    # no amplitude: the pose is the mean, a 30 degree yaw, whose Gibbs vector is (0, 0, tan 15 deg)
    traj = trajectory_from_dict({"type": "sinusoid", "centre": [0.1, 0.0, 1.0], "orientation_rpy_deg": [0.0, 0.0, 30.0],
                                 "duration": 1.0})
    x, xd, _ = traj.sample(np.array([0.0, 0.37]))
    np.testing.assert_allclose(x, [[0.1, 0.0, 1.0, 0.0, 0.0, np.tan(np.radians(15.0))]] * 2, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(xd, 0.0)


def test_a_lissajous_phase_beyond_its_bounds_is_refused_naming_the_key():
    with pytest.raises(SpecError, match=">= -1000") as info:
        trajectory_from_dict({"type": "lissajous", "phase": [-2000.0, 0.0, 0.0]})
    assert info.value.key == "trajectory.phase"


@pytest.mark.parametrize("boundary", ["clamped", "natural"])
def test_waypoints_end_at_rest_when_clamped_and_without_curvature_when_natural(boundary):
    rows = [[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0], [0.5, 0.1, 0.05, 1.02, 2.0, 0.0, 0.0], [1.0, 0.2, 0.0, 1.0, 0.0, 0.0, 0.0]]
    traj = trajectory_from_dict({"type": "waypoints", "points": rows, "boundary": boundary})
    _, xd, xdd = traj.sample(np.array([0.0, 1.0 - 1e-12]))
    if boundary == "clamped":
        np.testing.assert_allclose(xd, 0.0, atol=1e-9)
        assert np.abs(xdd).max() > 0.1
    else:
        np.testing.assert_allclose(xdd[:, 0:3], 0.0, atol=1e-9)
        assert np.abs(xd).max() > 0.05
