"""Long steps on a terminal, silence elsewhere; and the clock that moves compilation out of a run's loop time."""

import io
import time

import casadi as ca
import pytest

import srspm_ctrl as sc
from srspm_ctrl import notices
from srspm_ctrl.build.codegen import CodegenOptions, build_seconds, compile_functions

pytestmark = pytest.mark.smoke  # a cross-section of the suite for the inner loop (-m smoke)


class _Terminal(io.StringIO):
    def isatty(self):
        return True


@pytest.fixture
def quick(monkeypatch):
    monkeypatch.setattr(notices, "DELAY_S", 0.05)
    previous = notices.set_notices(True)
    yield
    notices.set_notices(*previous[:1], live=previous[1])


def test_a_long_step_on_a_terminal_says_so_while_it_runs_and_when_it_ends(monkeypatch, quick):
    terminal = _Terminal()
    monkeypatch.setattr("sys.stderr", terminal)
    with notices.long_step("planning x", done=lambda: "1.4 s planned"):
        time.sleep(0.2)
    lines = terminal.getvalue().splitlines()
    assert lines[0] == "planning x ..." and lines[1].startswith("planning x: done in ")
    assert lines[1].endswith(": 1.4 s planned")
    terminal.truncate(0), terminal.seek(0)
    with notices.long_step("quick"):
        pass
    assert terminal.getvalue() == ""  # a quick step is silent


def test_quiet_keeps_the_closing_line_and_a_pipe_gets_nothing(monkeypatch, quick):
    terminal = _Terminal()
    monkeypatch.setattr("sys.stderr", terminal)
    notices.set_notices(True, live=False)
    with notices.long_step("compiling y"):
        time.sleep(0.2)
    assert terminal.getvalue().splitlines() == [terminal.getvalue().strip()]  # the closing line only
    assert "compiling y: done in" in terminal.getvalue()
    pipe = io.StringIO()  # not a terminal: an error stream a program reads holds its refusals alone
    monkeypatch.setattr("sys.stderr", pipe)
    with notices.long_step("compiling z"):
        time.sleep(0.2)
    assert pipe.getvalue() == ""


def test_an_inner_step_is_not_announced_twice_and_an_error_ends_silently(monkeypatch, quick):
    terminal = _Terminal()
    monkeypatch.setattr("sys.stderr", terminal)
    with notices.long_step("outer"):
        with notices.long_step("inner"):
            time.sleep(0.1)
    assert "inner" not in terminal.getvalue() and "outer: done" in terminal.getvalue()
    terminal.truncate(0), terminal.seek(0)
    with pytest.raises(ZeroDivisionError):
        with notices.long_step("failing"):
            1 / 0
    assert "done" not in terminal.getvalue()


def test_compiling_moves_the_build_clock(tmp_path):
    x = ca.SX.sym("x")
    fn = ca.Function(f"clock_probe_{time.time_ns()}", [x], [ca.sin(x) * x])  # a library no cache holds
    before = build_seconds()
    compile_functions([fn], fn.name(), CodegenOptions(mode="auto", cache=str(tmp_path)))
    assert build_seconds() > before


def test_a_library_compiled_mid_loop_counts_as_build_time_not_loop_time(tmp_path, monkeypatch):
    """A controller that compiles a library at its first step (on first use), the compile made to last 100 s of a
    fake clock: the 100 s go to ``build_s``, not to ``loop_s``, and not against the loop's 50 s wall budget."""
    from srspm_ctrl.build.codegen import find_compiler
    from srspm_ctrl.build import codegen
    from srspm_ctrl.control.computed_torque import ComputedTorque
    from srspm_ctrl.simulation.closed_loop import simulate_tracking

    if find_compiler() is None:
        pytest.skip("no C compiler")
    clock = {"now": 1000.0}

    def fake_clock():  # a microsecond per reading, and what a compile adds
        clock["now"] += 1e-6
        return clock["now"]

    real_build = codegen._build

    def slow_build(*args, **kwargs):
        clock["now"] += 100.0
        return real_build(*args, **kwargs)

    class CompilingOnFirstStep(ComputedTorque):
        probe = None  # the library compiled at the first step

        @property
        def loop_update(self):  # the Python loop, which calls step every period
            return None

        def step(self, data, t, theta, thetadot):
            if self.probe is None:
                x = ca.SX.sym("x", 40)
                fn = ca.Function(f"mid_loop_{time.time_ns()}", [x], [ca.cumsum(ca.sin(x) * ca.cos(x[::-1]))])
                self.probe = compile_functions([fn], fn.name(), CodegenOptions(mode="on", cache=str(tmp_path)))
            return super().step(data, t, theta, thetadot)

    spec = sc.load_scenario("circle")
    model = spec.model()
    controller = CompilingOnFirstStep(spec.parts["controller_settings"]).setup(model, spec.parts["trajectory"])
    monkeypatch.setattr(time, "perf_counter", fake_clock)
    monkeypatch.setattr(codegen, "_build", slow_build)
    result = simulate_tracking(controller, model, spec.parts["x0"], duration=0.02, max_wall_s=50.0)
    s = result.summary
    assert controller.probe.compiled and not controller.probe.cached and result.completed, result.message
    loop, reported = s["loop_s"], s["wall_time_s"]  # seconds of the fake clock, not of a real one
    assert s["build_s"] >= 100.0 and loop == reported and 0 < loop < 1.0
