"""What a notebook needs of scenarios and trajectories, through public names only."""

import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.errors import InputError, InputTypeError, SpecError, UnknownKeyError
from srspm_ctrl.scenarios.base import scenario_from_dict
from srspm_ctrl.spec.files import parse_yaml
from srspm_ctrl.trajectories import Trajectory, make_trajectory

pytestmark = pytest.mark.smoke  # a cross-section of the suite for the inner loop (-m smoke)


def test_a_shipped_scenario_with_another_controller_section():
    base = sc.load_scenario("rectangle_2s")
    changed = base.with_changes({"controller.type": "mpc", "controller.tau_limit": 1000.0, "duration": 0.2})
    assert changed.parts["controller_class"].name == "mpc" and changed.data["duration"] == 0.2
    assert changed.data["controller"]["tau_limit"] == 1000.0
    assert base.parts["controller_class"].name == "computed_torque" and base.data["duration"] == 2.0  # unchanged
    result = sc.run_scenario(changed, progress=False)
    assert result.completed and np.max(np.abs(result.series["tau"])) <= 1000.0
    back = changed.with_changes({"controller.tau_limit": None})  # removing a key goes back to its default
    assert "tau_limit" not in back.data["controller"] and back.parts["controller_settings"].tau_limit is None
    # without a duration the run lasts the trajectory's natural length (the rectangle's lap); a trajectory without
    # one (a held pose) needs it
    assert changed.with_changes({"duration": None}).data["duration"] == 2.0
    with pytest.raises(SpecError, match="key 'duration': missing required key"):
        changed.with_changes({"trajectory": {"type": "hold", "pose": [0.0, 0.0, 1.1, 0.0, 0.0, 0.0]},
                              "duration": None})


def test_changes_are_refused_like_a_file_would_be():
    circle = sc.load_scenario("circle")
    with pytest.raises(UnknownKeyError, match="controller.kpp"):
        circle.with_changes({"controller.kpp": 3.0})
    with pytest.raises(SpecError, match="controller.kp"):
        circle.with_changes({"controller.kp": -1.0})
    with pytest.raises(InputError, match="no path"):
        circle.with_changes({"duration.x": 1.0})
    with pytest.raises(InputTypeError):
        circle.with_changes(["duration", 1.0])


def test_any_registered_trajectory_type_has_a_python_builder():
    ref = sc.trajectory("circle", radius=0.3, period=2.0)
    assert isinstance(ref, Trajectory) and ref.duration == 2.0
    assert np.allclose(ref(0.5)[0][:3], [0.0, 0.3, 1.0], atol=1e-12)
    rest = sc.trajectory("rest_to_rest", start=[0, 0, 0.3, 0, 0, 0], end=[0, 0, 0.4, 0, 0, 0], duration=0.5)
    assert np.allclose(rest(1.0)[0][2], 0.4) and np.allclose(rest(1.0)[1], 0.0)
    with pytest.raises(InputError, match="argument 'radius'"):
        sc.trajectory("circle", radius=-1.0)
    with pytest.raises(InputError, match="argument 'name'.*known"):
        sc.trajectory("helix", radius=1.0)


def test_a_run_longer_than_a_trajectory_that_ends_is_refused_naming_duration(monkeypatch):
    """A trajectory that neither repeats nor holds its end (a plug-in's default) bounds the run; the shipped ones
    repeat (circle, rectangle, Lissajous, sinusoid) or hold their end (rest to rest, hold, waypoints)."""
    import casadi as ca

    from srspm_ctrl import plugins
    from srspm_ctrl.trajectories import TrajectoryType

    class Helix(TrajectoryType):
        name = "test_helix"
        schema = {}

        def build(self, params, *, file=None, prefix="trajectory", base=None):
            t = ca.SX.sym("t")
            pose = ca.vertcat(0.2 * ca.cos(3 * t), 0.2 * ca.sin(3 * t), 0.9 + 0.05 * t, ca.DM.zeros(3))
            return make_trajectory("test_helix", pose, t, 2.0)

    sc.register_trajectory("test_helix", Helix())
    try:
        text = "name: h\nkind: tracking\nmodel: srspm\nduration: 3.0\ntrajectory: {type: test_helix}\n"
        with pytest.raises(SpecError, match="key 'duration'.*2 s.*neither repeats nor holds"):
            scenario_from_dict(parse_yaml(text))
        assert scenario_from_dict(parse_yaml(text.replace("3.0", "2.0"))).data["duration"] == 2.0
    finally:
        plugins.trajectories.unregister("test_helix")
    for name in ("circle", "lissajous", "rectangle_2s", "heave_rss6"):
        assert sc.load_scenario(name).parts["trajectory"].extends, name


def test_gravity_pd_names_its_gains_for_what_they_are():
    circle = sc.load_scenario("circle_gravity_pd")
    stiff = circle.with_changes({"controller.stiffness": 1.0e5, "controller.damping_coefficient": 3.0e3})
    assert stiff.parts["controller_settings"].stiffness == 1.0e5
    with pytest.raises(SpecError, match="key 'controller.kp'.*stiffness.*acceleration gain"):
        circle.with_changes({"controller.kp": 1.0e5})
    both = circle.with_changes({"controller.natural_frequency": 30.0, "controller.damping": 0.9})
    assert both.parts["controller_settings"].natural_frequency == 30.0


def test_an_export_of_the_scenarios_own_controller_type_keeps_every_setting():
    from srspm_ctrl.scenarios.export import _with_controller

    spec = sc.load_scenario("rectangle_2s_electric_mpc").with_changes({"controller.tau_limit": 1150.0})
    same, dropped = _with_controller(spec, "mpc")
    assert dropped == [] and same.parts["controller_settings"] == spec.parts["controller_settings"]
    assert same.parts["controller_settings"].tau_limit == 1150.0
    other, dropped = _with_controller(spec, "computed_torque")
    assert other.parts["controller_class"].name == "computed_torque"
    assert other.parts["controller_settings"].tau_limit == 1150.0 and other.parts["controller_settings"].rate == 1000.0
    assert other.parts["controller_settings"].friction_compensation is True  # shared settings carried over
    assert dropped == ["horizon", "step"]  # the MPC's own, named


def test_an_exported_library_brings_its_own_rate_to_a_plant_with_a_current_loop(tmp_path):
    (tmp_path / "controller.json").write_text('{"period_s": 0.001, "model": "srspm_electric", "n_actuators": 6}')
    data = dict(sc.load_scenario("circle_electric").data, controller={"type": "c_library", "path": str(tmp_path)})
    spec = scenario_from_dict(data)  # the current loop needs sampled control: the export's 1 kHz
    assert spec.parts["controller_class"].control_rate(spec.parts["controller_settings"]) == pytest.approx(1000.0)
    (tmp_path / "controller.json").write_text('{"period_s": null}')  # a continuous export: refused at the rate
    with pytest.raises(SpecError) as info:
        scenario_from_dict(data)
    assert info.value.key == "controller.rate"
