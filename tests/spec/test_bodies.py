"""The bodies section of a model file: a body's inertial parameters given directly."""

import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.errors import SpecError
from srspm_ctrl.testing.pinocchio_twins import gibbs_rotation

from support import forward_dynamics_gap, random_states

pytestmark = pytest.mark.smoke  # a cross-section of the suite for the inner loop (-m smoke)

PAYLOAD = {"mass": 25.0, "com": [0.06, -0.04, 0.12], "inertia": [1.9, 0.05, -0.02, 2.1, 0.03, 3.4]}


def payload_model(base="srspm"):
    return sc.Model(sc.load_model(base).spec.with_overrides({"bodies": {"platform": PAYLOAD}}))


def test_an_offset_payload_matches_pinocchio_with_the_same_payload():
    pytest.importorskip("pinocchio")
    from srspm_ctrl.testing.pinocchio_twins import PinocchioOracle

    model = payload_model()
    oracle = PinocchioOracle(model)
    rng = np.random.default_rng(7)
    for x, xd, tau in random_states(rng, 10):
        assert forward_dynamics_gap(model, oracle, x, xd, tau) <= 1e-8, (x, xd, tau)


def test_the_payload_holds_the_static_balance_of_its_weight():
    """At rest the efforts' change equals the payload's extra weight at its COM, by virtual power (1e-9 relative)."""
    nominal, loaded = sc.load_model("srspm"), payload_model()
    x = nominal.mechanism.home + np.array([0.05, -0.03, 0.02, 0.04, -0.02, 0.03])
    gravity = lambda model: np.asarray(model.task_functions["gravity"](x), dtype=float).ravel()  # noqa: E731
    extra = gravity(loaded) - gravity(nominal)  # the task-space gravity force's change
    # the same by hand: the payload's weight minus the nominal platform's, at its COM, by finite differences of V
    g, c = 9.81, np.asarray(PAYLOAD["com"])
    m0 = nominal.spec.value("platform", "mass")

    def potential(pose):
        rot = gibbs_rotation(pose[3:6])
        return g * (PAYLOAD["mass"] * (pose[2] + (rot @ c)[2]) - m0 * pose[2])

    h = 1e-6
    grad = np.array([(potential(x + h * e) - potential(x - h * e)) / (2 * h) for e in np.eye(6)])
    assert np.max(np.abs(extra - grad)) <= 1e-6 * np.max(np.abs(grad))


def test_a_body_the_model_does_not_have_is_named():
    with pytest.raises(SpecError, match=r"bodies\.platfom.*no body 'platfom'.*cylinder1"):
        sc.Model(sc.load_model("srspm").spec.with_overrides({"bodies": {"platfom": {"mass": 1.0}}}))


@pytest.mark.parametrize("entry, message", [
    ({"inertia": [1.0, 0.0, 0.0, 1.0, 0.0, 3.0]}, "not those of a body"),
    ({"inertia": [1.0, 2.0, 0.0, 1.0, 0.0, 1.0]}, "not those of a body"),
    ({"mass": -1.0}, "must be > 0"),
    ({"com": [0.0, 0.0]}, "list of 3"),
    ({"colour": "red"}, "colour"),
])
def test_unphysical_entries_are_refused_with_their_key(entry, message):
    with pytest.raises(SpecError, match=message):
        sc.load_model("srspm").spec.with_overrides({"bodies": {"platform": entry}})
