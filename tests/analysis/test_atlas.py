"""The workspace atlas against computations written here: legs by hand, statics by hand, closed forms."""

import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.analysis.atlas import Atlas, AtlasSettings
from srspm_ctrl.core.geometry import segment_distance

from support import HOME
from legs import angle as _angle, rotation as _rotation, segments as _segments, ups_legs as _ups_legs

# the SRSPM with limits that bind inside its workspace box: strokes, both cones and a leg diameter
TIGHT = {"limits": {"actuator": [1.0, 1.55], "base_cone": 0.75, "platform_cone": 0.9, "leg_diameter": 0.295}}


def _hand_margins(x):
    """Stroke, cone and clearance margins of the tight SRSPM at a pose, each the smallest over its entries."""
    base, tips = _ups_legs(x)
    legs = tips - base
    lengths = np.linalg.norm(legs, axis=1)
    low, high = TIGHT["limits"]["actuator"]
    stroke = np.min(np.minimum(lengths - low, high - lengths))
    normal = _rotation(x[3:6])[:, 2]
    cone = min(min(TIGHT["limits"]["base_cone"] - _angle(d, [0, 0, 1]) for d in legs),
               min(TIGHT["limits"]["platform_cone"] - _angle(d, normal) for d in legs))
    clearance = min(_segments(base[i], tips[i], base[j], tips[j]) for i in range(6) for j in range(i + 1, 6))
    return {"stroke": stroke, "cone": cone, "clearance": clearance - TIGHT["limits"]["leg_diameter"]}


@pytest.fixture(scope="module")
def tight():
    return sc.load_model("srspm", TIGHT)


def test_segment_distance_is_the_closed_form_on_random_and_degenerate_segments():
    rng = np.random.default_rng(3)
    cases = [rng.normal(size=(4, 3)) for _ in range(300)]
    cases += [np.array([[0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, 2, 0.0]]),       # end to interior
              np.array([[0, 0, 0], [1, 0, 0], [2, 1, 0], [3, 1, 0.0]]),         # parallel, apart
              np.array([[0, 0, 0], [1, 0, 0], [0.2, 0.5, 0], [0.8, 0.5, 0.0]]),  # parallel, overlapping
              np.array([[0, 0, 0], [1, 1, 0], [0, 1, 0], [1, 0, 0.0]])]         # crossing
    for p0, p1, q0, q1 in cases:
        ours = float(segment_distance(*(np.asarray(v)[:, None] for v in (p0, p1, q0, q1))))
        assert abs(ours - _segments(p0, p1, q0, q1)) <= 1e-12
    assert float(segment_distance(*(v[:, None] for v in cases[-1]))) <= 1e-15


def test_classification_equals_the_brute_force_check(tight):
    rng = np.random.default_rng(11)
    poses = HOME + rng.uniform(-1, 1, (3000, 6)) * np.array([0.3, 0.3, 0.3, 0.15, 0.15, 0.15])
    atlas = Atlas(tight)
    classified = atlas.classify(atlas.evaluate(poses))
    hand = [_hand_margins(x) for x in poses]
    compared = {name: 0 for name in ("stroke", "cone", "clearance")}
    for k, margins in enumerate(hand):
        for name, value in margins.items():
            ours = classified.margins[name][k]
            if abs(value) <= 1e-9:
                continue  # on a boundary to round-off: either side is right
            assert (ours >= 0) == (value >= 0), (name, k, ours, value)
            assert abs(ours - value) <= 1e-9
            compared[name] += 1
    geometric = np.array([all(v >= 0 for v in m.values()) for m in hand])
    singular_ok = (classified.margins["gain_singularity"] > 0) & (classified.margins["configuration_singularity"] > 0)
    assert np.array_equal(classified.feasible, geometric & singular_ok & (classified.margins["reach"] > 0))
    # every constraint binds somewhere in this sample, and some poses are feasible
    assert 0.05 < classified.feasible.mean() < 0.95
    for name in ("stroke", "cone", "clearance"):
        assert np.any(classified.margins[name] < 0) and compared[name] > 2900
    names = classified.binding_names()
    infeasible = ~classified.feasible
    assert {"stroke", "cone", "clearance"} <= set(names[infeasible])
    for k in np.flatnonzero(infeasible)[:200]:  # the binding constraint of an infeasible pose is violated
        assert classified.margins[names[k]][k] < 0


@pytest.mark.parametrize("name, spread", [("tight", 0.6), ("rss6", 1.2), ("delta", 1.6)])
def test_measures_within_limits_only_classify_as_everywhere(name, spread, tight):
    """The map's two passes (margins everywhere, the measures where every limit holds) against one pass: the same
    feasibility and margins; the measures identical where computed, NaN elsewhere, and computed exactly where the
    pose is within reach and every limit; the same binding constraint but where one pass found a singularity
    the most violated at a pose outside a limit (five of 2,500 poses of the 6-RSS here), which two passes give
    to the most violated limit instead."""
    model = tight if name == "tight" else sc.load_model(name)
    centre, half = model.mechanism.workspace
    poses = centre + np.random.default_rng(5).uniform(-spread, spread, (2500, model.n_task)) * half
    atlas = Atlas(model)
    full, two = atlas.evaluate(poses), atlas.evaluate(poses, measures="within_limits")
    one, split = atlas.classify(full), atlas.classify(two)
    limits = [c for c in one.names if c not in ("reach", "gain_singularity", "configuration_singularity")]
    within = (one.margins["reach"] > 0) & np.all([one.margins[c] >= 0 for c in limits], axis=0)
    assert np.array_equal(two["measured"], within) and full["measured"].all()
    assert 0.02 < within.mean() < 0.98  # both kinds of pose in the sample
    assert np.array_equal(split.feasible, one.feasible) and split.feasible.any()
    for c in ("reach", *limits):
        assert np.array_equal(split.margins[c], one.margins[c], equal_nan=True)
    for key in ("gain", "configuration", "dexterity", "effort", "transmission"):
        # (the measures' own compiled Function rounds as the whole atlas's to a few ulps)
        assert np.allclose(split.indices[key][within], one.indices[key][within], rtol=1e-12, atol=0, equal_nan=True)
        assert np.isnan(split.indices[key][~within]).all()
    assert np.array_equal(two["margins"], full["margins"], equal_nan=True)
    singular = np.isin(one.binding_names(), ["gain_singularity", "configuration_singularity"]) & ~within
    assert np.array_equal(split.binding[~singular], one.binding[~singular])
    assert singular.sum() <= (5 if name == "rss6" else 0)
    scales = dict(atlas.constraint_groups)
    for k in np.flatnonzero(singular):  # the most violated limit, relative to its scale
        relative = {c: min(full["margins"][k, i] / scale for i, scale in scales[c]) for c in limits}
        assert split.binding_names()[k] == min(relative, key=relative.get)
    assert (name != "rss6") or singular.any()


def test_a_pose_out_of_reach_has_a_reach_margin_and_no_other():
    """Out of reach (a 6-RSS pose above its arms' reach) the reach margin is what is left of it (negative or NaN
    where the inverse kinematics has no value) and every other constraint's margin is NaN: it means nothing
    there; within reach every margin is a number."""
    model = sc.load_model("rss6")
    centre, half = model.mechanism.workspace
    poses = centre + np.random.default_rng(9).uniform(-2.0, 2.0, (400, 6)) * half
    atlas = Atlas(model)
    classified = atlas.classify(atlas.evaluate(poses))
    reach = classified.margins["reach"]
    out = ~(reach > 0)
    assert 0.1 < out.mean() < 0.9
    assert not np.any(reach[out] > 0)
    for name in classified.names[1:]:
        assert np.isnan(classified.margins[name][out]).all(), name
        assert np.isfinite(classified.margins[name][~out]).all(), name
    assert np.isfinite(reach[~out]).all()


def test_the_first_pass_is_a_small_part_of_the_atlas(tight):
    """Operation counts: the margins pass against the whole atlas (the measures are the bulk of it)."""
    from srspm_ctrl.core.casadi_tools import operation_count

    for model, share in ((sc.load_model("srspm"), 0.1), (tight, 0.4)):
        atlas = Atlas(model)
        assert operation_count(atlas.compiled_margins) <= share * operation_count(atlas.function)


def test_wrench_transformation_is_the_inverse_transpose_jacobian_and_the_legs_statics(tight):
    rng = np.random.default_rng(5)
    for name, centre in (("srspm", HOME), ("rss6", np.array([0, 0, 0.3, 0, 0, 0])),
                         ("pus6", np.array([0, 0, 1.05, 0, 0, 0]))):
        model = sc.load_model(name)
        poses = centre + rng.uniform(-1, 1, (20, 6)) * np.array([0.05, 0.05, 0.05, 0.05, 0.05, 0.05])
        h = model.wrench_transformation(poses)
        for x, hx in zip(poses, h):
            jac = np.asarray(model.task_functions["actuator_jacobian"](x), dtype=float)
            assert np.abs(hx - np.linalg.inv(jac).T).max() <= 1e-10 * np.abs(hx).max()
            assert np.abs(jac.T @ hx - np.eye(6)).max() <= 1e-10  # tau_x = J' tau undoes tau = H tau_x
    # the SRSPM's legs by hand: forces tau_i along the unit leg vectors give the wrench (sum f_i, sum a_i x f_i)
    model = sc.load_model("srspm")
    for x in HOME + rng.uniform(-1, 1, (20, 6)) * np.array([0.3, 0.3, 0.3, 0.2, 0.2, 0.2]):
        base, tips = _ups_legs(x)
        units = (tips - base) / np.linalg.norm(tips - base, axis=1)[:, None]
        tau = rng.normal(size=6) * 100
        force = units.T @ tau
        moment = np.cross(tips - x[0:3], units * tau[:, None]).sum(axis=0)
        c = x[3:6]
        cx = np.array([[0, -c[2], c[1]], [c[2], 0, -c[0]], [-c[1], c[0], 0]])
        rate = 2 * (np.eye(3) - cx) / (1 + c @ c)  # body-frame omega = W c_dot
        generalised = np.concatenate([force, rate.T @ _rotation(c).T @ moment])
        assert np.abs(model.wrench_transformation(x) @ generalised - tau).max() <= 1e-9 * np.abs(tau).max()


def test_holding_effort_is_the_static_inverse_dynamics_with_the_payload_on_the_platform():
    payload = 12.0
    atlas = Atlas(sc.load_model("srspm"), AtlasSettings(wrench=(0, 0, -payload * 9.81, 0, 0, 0)))
    bare = Atlas(sc.load_model("srspm"))
    heavier = sc.load_model("srspm", {"platform": {"mass": 0.20339 + payload}})
    rng = np.random.default_rng(2)
    poses = HOME + rng.uniform(-1, 1, (50, 6)) * np.array([0.3, 0.3, 0.3, 0.2, 0.2, 0.2])
    zero = np.zeros(6)
    with_payload = atlas.evaluate(poses)["effort"]
    own = bare.evaluate(poses)["effort"]
    for k, x in enumerate(poses):
        expected = np.abs(heavier.inverse_dynamics(x, zero, zero)).max()
        assert abs(with_payload[k] - expected) <= 1e-9 * expected
        assert abs(own[k] - np.abs(sc.load_model("srspm").inverse_dynamics(x, zero, zero)).max()) <= 1e-9 * own[k]


def test_conditioning_measures_are_the_frobenius_inverse_condition_numbers_of_both_mappings():
    """Against numpy's inverses of the mappings' constraint Jacobians, and the dexterity of a Jacobian by differences."""
    model = sc.load_model("srspm")
    atlas = Atlas(model)
    rng = np.random.default_rng(8)
    poses = HOME + rng.uniform(-1, 1, (10, 6)) * np.array([0.3, 0.3, 0.3, 0.2, 0.2, 0.2])
    cond = atlas.evaluate(poses)["conditioning"]

    def iota(a):
        return len(a) / (np.linalg.norm(a) * np.linalg.norm(np.linalg.inv(a)))

    for x, (gain, configuration, dexterity) in zip(poses, cond):
        q = np.asarray(model.task_functions["inverse_kinematics"](x), dtype=float).ravel()
        jac = np.asarray(model.system.functions["constraint_jacobian"](q), dtype=float)
        assert abs(gain - iota(jac[:, model.actuator.dependent])) <= 1e-12
        assert abs(configuration - iota(jac[:, model.task.dependent])) <= 1e-12
        # dexterity: leg rates per platform twist (v, omega L), the Jacobian by central differences of the legs
        length = model.characteristic_length
        columns = []
        for axis in range(6):
            step = np.zeros(6)
            step[axis] = 1e-6
            base, tips = _ups_legs(x)
            if axis < 3:
                plus, minus = x + step, x - step
            else:  # a small rotation about world axis: R(c+) = R(dphi) R(c)
                c_plus = _compose(step[3:6], x[3:6])
                c_minus = _compose(-step[3:6], x[3:6])
                plus, minus = np.concatenate([x[:3], c_plus]), np.concatenate([x[:3], c_minus])
            lp = np.linalg.norm(np.subtract(*_ups_legs(plus)[::-1]), axis=1)
            lm = np.linalg.norm(np.subtract(*_ups_legs(minus)[::-1]), axis=1)
            columns.append((lp - lm) / 2e-6 * (1 if axis < 3 else 1 / length))
        assert abs(dexterity - iota(np.column_stack(columns))) <= 1e-6


def _compose(rotation_vector, c):
    """The Gibbs vector of R(rotation_vector) R(c) (a world-frame rotation applied after c)."""
    angle = np.linalg.norm(rotation_vector)
    g = np.tan(angle / 2) * rotation_vector / angle
    return (g + c - np.cross(g, c)) / (1 - g @ c)


def test_atlas_refuses_bad_settings():
    for kwargs, argument in (({"gain_threshold": 0.0}, "gain_threshold"),
                             ({"configuration_threshold": -1.0}, "configuration_threshold"),
                             ({"wrench": (1, 2, 3)}, "wrench"), ({"wrench": (0,) * 5 + (np.nan,)}, "wrench")):
        with pytest.raises(sc.InputError, match=argument):
            AtlasSettings(**kwargs)
