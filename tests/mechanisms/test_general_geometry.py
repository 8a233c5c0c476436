"""Any geometry: attachment points as numbers, per-leg crank axes, rails and lengths, per-leg bodies, 6-3 platforms.

Each general machine is checked against its Pinocchio twin, which reads the same numbers from the file
and builds its own tree (srspm_ctrl.testing.pinocchio_twins). Tolerances relative to the compared quantity.
"""

import numpy as np
import pytest
import yaml

import srspm_ctrl as sc
from srspm_ctrl.errors import SpecError
from support import REPO
from test_mechanisms import workspace_states

SHIPPED = {"ups": "srspm", "rss": "rss6", "pus": "pus6"}


def hexagon(radius, pair_angle, offset):
    """The hexagon shorthand by hand (docs/conventions.md): pairs centred at offset + 120 deg k, +- pair_angle / 2."""
    angles = [offset + 2 * np.pi * k / 3 + s * pair_angle / 2 for k in range(3) for s in (-1, 1)]
    return np.array([[radius * np.cos(a), radius * np.sin(a), 0.0] for a in angles])


def shipped(name):
    return yaml.safe_load((REPO / "models" / f"{name}.yaml").read_text())


def write(tmp_path, data, name):
    data = dict(data, name=name)
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def as_points(data):
    """The file with its hexagons written as points: base vertex i to platform vertex i - 1 (docs/conventions.md)."""
    data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in data.items()}
    base = hexagon(data["base"].pop("radius"), data["base"].pop("pair_angle"), 0.0)
    top = np.roll(hexagon(data["platform"].pop("radius"), data["platform"].pop("pair_angle"), np.pi / 3), 1, axis=0)
    data["base"]["points"], data["platform"]["points"] = base.tolist(), top.tolist()
    return data


@pytest.mark.parametrize("family", sorted(SHIPPED))
def test_a_machine_given_as_points_is_its_hexagon_shorthand_bit_for_bit(tmp_path, family):
    name = SHIPPED[family]
    short, points = sc.load_model(name), sc.load_model(write(tmp_path, as_points(shipped(name)), f"{name}_points"))
    for x, xd, tau in workspace_states(short, 4, seed=1):
        for call, args in (("forward_dynamics", (x, xd, tau)), ("inverse_dynamics", (x, xd, tau)),
                           ("inverse_kinematics", (x,)), ("energy", (x, xd))):
            assert np.array_equal(getattr(short, call)(*args), getattr(points, call)(*args)), call


def perturbed(data, seed, base_mm=20.0, top_mm=10.0):
    """The file's geometry written as points, each moved by up to ``base_mm`` / ``top_mm`` in every direction."""
    rng = np.random.default_rng(seed)
    data = as_points(data)
    for part, size in (("base", base_mm), ("platform", top_mm)):
        points = np.array(data[part]["points"]) + rng.uniform(-1, 1, (6, 3)) * size * 1e-3
        data[part]["points"] = points.tolist()
    return data


def general_rss(tmp_path):
    data = perturbed(shipped("rss6"), 1)
    base = np.array(data["base"]["points"])
    tangents = np.column_stack([-base[:, 1], base[:, 0], np.zeros(6)])
    tilt = np.random.default_rng(2).uniform(-0.15, 0.15, (6, 3))
    data["crank"]["axes"] = (tangents / np.linalg.norm(tangents, axis=1)[:, None] + tilt).tolist()
    data["crank"].pop("length")
    data["crank"]["lengths"] = [0.70, 0.71, 0.69, 0.705, 0.695, 0.70]
    data["rod"].pop("length")
    data["rod"]["lengths"] = [0.82, 0.815, 0.825, 0.82, 0.83, 0.81]
    data["bodies"] = {"crank2": {"mass": 0.6, "com": [0.0, 0.01, 0.36]}, "platform": {"com": [0.01, 0.0, 0.02]}}
    return sc.load_model(write(tmp_path, data, "rss6_general"))


def general_pus(tmp_path):
    data = perturbed(shipped("pus6"), 3)
    rails = np.tile([0.0, 0.0, 1.0], (6, 1)) + np.random.default_rng(4).uniform(-0.2, 0.2, (6, 3))
    data["slider"]["rails"] = rails.tolist()
    data["rod"].pop("length")
    data["rod"]["lengths"] = [0.75, 0.76, 0.745, 0.75, 0.755, 0.74]
    data["bodies"] = {"slider4": {"mass": 2.0}, "rod1": {"inertia": [0.03, 0.001, 0.0, 0.028, 0.0, 0.01]}}
    return sc.load_model(write(tmp_path, data, "pus6_general"))


def general_ups(tmp_path):
    return sc.load_model("srspm_as_built")


def six_three(tmp_path):
    """A 6-3 platform: the platform points meet in pairs (three double spherical joints)."""
    data = as_points(shipped("srspm"))
    top = np.array(data["platform"]["points"])
    for i in range(0, 6, 2):
        top[i] = top[i + 1] = 0.5 * (top[i] + top[i + 1])
    data["platform"]["points"] = top.tolist()
    return sc.load_model(write(tmp_path, data, "srspm_6_3"))


def three_three(tmp_path):
    """A 3-3 platform: base and platform points meet in pairs, each base joint paired with two platform joints."""
    data = as_points(shipped("srspm"))
    base, top = np.array(data["base"]["points"]), np.array(data["platform"]["points"])
    for i in range(0, 6, 2):
        top[i] = top[i + 1] = 0.5 * (top[i] + top[i + 1])  # platform joints: legs (1, 2), (3, 4), (5, 6)
    for i in (1, 3, 5):
        j = (i + 1) % 6
        base[i] = base[j] = 0.5 * (base[i] + base[j])  # base joints: legs (2, 3), (4, 5), (6, 1)
    data["base"]["points"], data["platform"]["points"] = base.tolist(), top.tolist()
    return sc.load_model(write(tmp_path, data, "srspm_3_3"))


GENERAL = {"ups": general_ups, "rss": general_rss, "pus": general_pus, "ups_6_3": six_three, "ups_3_3": three_three}


@pytest.mark.parametrize("kind", sorted(GENERAL))
def test_a_general_geometry_equals_its_pinocchio_twin(tmp_path, kind):
    """Forward dynamics, mass matrix, energy, the actuator coordinates and the inverse dynamics (Pinocchio's
    accelerations back to the efforts it was given) of a machine off every hexagon."""
    pytest.importorskip("pinocchio")
    from srspm_ctrl.testing.pinocchio_twins import PinocchioOracle

    model = GENERAL[kind](tmp_path)
    oracle = PinocchioOracle(model)
    act = model.mechanism.actuators
    worst_fd = worst_id = 0.0
    for x, xd, tau in workspace_states(model, 6, seed=5):
        theirs = oracle.task_accelerations(x, xd, tau)
        worst_fd = max(worst_fd, np.max(np.abs(model.forward_dynamics(x, xd, tau) - theirs)) / np.max(np.abs(theirs)))
        back = model.inverse_dynamics(x, xd, theirs)
        worst_id = max(worst_id, np.max(np.abs(back - tau)) / np.max(np.abs(tau)))
        mass = np.asarray(model.task_functions["mass_matrix"](x))
        assert np.max(np.abs(mass - oracle.mass_matrix(x))) <= 1e-12 * np.max(np.abs(mass))
        energy = oracle.kinetic_energy(x, xd) + oracle.potential_energy(x)
        assert abs(model.energy(x, xd) - energy) <= 1e-12 * abs(energy)
        assert np.max(np.abs(model.inverse_kinematics(x)[act] - oracle.actuator_coordinates(x))) <= 1e-12
    assert worst_fd <= 1e-10 and worst_id <= 1e-10


def test_a_six_three_platforms_modes_are_found_and_hold_the_pose(tmp_path):
    model = six_three(tmp_path)
    x = model.mechanism.home + np.r_[0.05, -0.03, 0.1, 0.05, -0.02, 0.1]
    theta = model.inverse_kinematics(x)[6:12]
    modes = model.forward_kinematics_all(theta)
    assert modes.complete and any(np.max(np.abs(m.x - x)) <= 1e-9 for m in modes)
    assert len(modes) % 2 == 0  # planar base and platform: each mode's mirror through the base plane


def test_the_shipped_general_machine_tracks_the_circle_as_well_as_the_srspm():
    """The reference circle on the SRSPM and on its as-built twin (every point moved, one leg heavier): the error
    after settling within 1.5 times (measured 1.00x: 3.788e-5 m against 3.798e-5 m)."""
    reference = sc.run_scenario("circle", progress=False)
    general = sc.run_scenario("circle_as_built", progress=False)
    assert general.status == "completed"
    ratio = general.summary["max_error_after_settle_m"] / reference.summary["max_error_after_settle_m"]
    assert ratio <= 1.5


def refused(tmp_path, data, key, match):
    with pytest.raises(SpecError, match=match) as info:
        sc.load_model(write(tmp_path, data, "refused"))
    assert info.value.key == key and "refused.yaml" in str(info.value)


def test_geometry_that_does_not_describe_six_legs_is_refused_naming_the_key(tmp_path):
    ups = as_points(shipped("srspm"))
    both = as_points(shipped("srspm"))
    both["base"]["radius"] = 1.0
    refused(tmp_path, both, "base.points", "either points or radius")
    neither = as_points(shipped("srspm"))
    neither["platform"].pop("points")
    refused(tmp_path, neither, "platform", "give points")
    half = shipped("srspm")
    half["base"].pop("pair_angle")
    refused(tmp_path, half, "base.pair_angle", "missing")
    one_leg_twice = as_points(shipped("srspm"))
    one_leg_twice["base"]["points"][3] = one_leg_twice["base"]["points"][2]
    one_leg_twice["platform"]["points"][3] = one_leg_twice["platform"]["points"][2]
    refused(tmp_path, one_leg_twice, "platform.points", "legs 3 and 4 join the same")
    line = as_points(shipped("srspm"))
    line["platform"]["points"] = [[0.1 * i, 0.05 * i, 0.0] for i in range(6)]
    refused(tmp_path, line, "platform.points", "one line")
    five = as_points(shipped("srspm"))
    five["base"]["points"] = five["base"]["points"][:5]
    refused(tmp_path, five, "base.points", "6 points")
    flat = as_points(shipped("srspm"))
    flat["base"]["points"][2] = [1.0, 0.0]
    refused(tmp_path, flat, "base.points[2]", "3 numbers")
    millimetres = as_points(shipped("srspm"))
    millimetres["base"]["points"] = (np.array(millimetres["base"]["points"]) * 1000).tolist()
    refused(tmp_path, millimetres, "base.points[0]", "<= 100 m")
    assert ups  # the unaltered points load (the tests above change copies)
    sc.load_model(write(tmp_path, ups, "accepted"))


def test_leg_geometry_a_family_cannot_build_is_refused_with_the_reason(tmp_path):
    rss = as_points(shipped("rss6"))
    rss["base"]["points"][0] = [0.0, 0.0, 0.0]
    refused(tmp_path, rss, "base.points[0]", "z axis")
    vertical = as_points(shipped("rss6"))
    vertical["crank"]["axes"] = [[0.0, 0.0, 1.0]] + [[1.0, 0.0, 0.0]] * 5
    refused(tmp_path, vertical, "crank.axes[0]", "vertical")
    both = shipped("rss6")
    both["crank"]["lengths"] = [0.7] * 6
    refused(tmp_path, both, "crank.lengths", "not both")
    shared_rail = as_points(shipped("pus6"))
    shared_rail["base"]["points"][1] = (np.array(shared_rail["base"]["points"][0]) + [0.0, 0.0, 0.3]).tolist()
    refused(tmp_path, shared_rail, "base.points", "one rail")
    zero = shipped("pus6")
    zero["slider"]["rails"] = [[0.0, 0.0, 0.0]] + [[0.0, 0.0, 1.0]] * 5
    refused(tmp_path, zero, "slider.rails[0]", "no length")
    short = shipped("srspm")
    short["limits"]["actuator"] = [0.5, 1.0]  # every leg is 1.2527 m at home
    refused(tmp_path, short, "home", "not a valid pose")
