"""The 1 kHz real-time harness of an export: the controller steps against a plant on absolute deadlines.

:func:`write_harness` writes ``plant.c``/``.h`` (the plant: the scenario's machine as the simulation has it, rigid
body with rotors, friction, the current limit and the current loop where the model has them, one RK4 step per
control period with the command held: :func:`plant_step`; with a streamed reference also the trajectory it streams) and
``rt_loop.c`` (the loop: ``clock_nanosleep`` to absolute deadlines, ``SCHED_FIFO`` and ``mlockall`` when
permitted, each step timed into a histogram). :func:`run_rt` runs the built harness and reads its
``latency.json``.
"""

import json
import subprocess
from pathlib import Path

import casadi as ca
import numpy as np

from ..errors import InputError, SrspmError, short
from ..simulation.plant import produced_effort, plant_of
from .c_code import renamed, template
from .preview import StreamedReference

__all__ = ["write_harness", "run_rt", "plant_step", "plant_description"]


def plant_step(model, period):
    """``plant_step(x, xdot, effort, tau) -> (x_next, xdot_next, effort_next, theta, thetadot)``: one RK4 step of the
    machine's task-space dynamics over ``period`` with the command ``tau`` held, and the actuators it measures.

    The plant is the simulation's (:func:`~srspm_ctrl.simulation.plant.plant_of`): the rigid body with the rotors'
    reflected inertia, and with real actuators the command clipped at the current limit, the produced effort
    following it through the current loop's lag (``effort`` is the produced effort at the period's start; the lag
    is solved exactly under the held command at each stage's time, so a loop far faster than the period stays
    stable) and the actuators' friction and passive damping opposing the motion.
    """
    n, m = model.n_task, model.n_actuators
    x, xd = ca.SX.sym("x", n), ca.SX.sym("xdot", n)
    effort, tau = ca.SX.sym("effort", m), ca.SX.sym("tau", m)
    tf = model.task_functions
    fd = model.task_functions["forward_dynamics"]
    actuation = model.actuation

    def produced(at):
        return produced_effort(actuation, {"effort": effort, "clock": at}, tau)

    def rate(p, v, at):
        if not actuation.in_plant:
            return v, fd(p, v, tau)
        thetad = tf["actuator_jacobian"](p) @ v
        return v, fd(p, v, produced(at) - model.resisting_efforts_expression(p, v, thetad))

    h = float(period)
    k1 = rate(x, xd, 0.0)
    k2 = rate(x + 0.5 * h * k1[0], xd + 0.5 * h * k1[1], 0.5 * h)
    k3 = rate(x + 0.5 * h * k2[0], xd + 0.5 * h * k2[1], 0.5 * h)
    k4 = rate(x + h * k3[0], xd + h * k3[1], h)
    x_next = x + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
    xd_next = xd + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    theta = tf["actuator_coordinates"](x_next)
    thetadot = tf["actuator_jacobian"](x_next) @ xd_next
    effort_next = produced(h) if actuation.in_plant else tau
    return ca.Function("plant_step", [x, xd, effort, tau], [x_next, xd_next, effort_next, theta, thetadot],
                       ["x", "xdot", "effort", "tau"], ["x_next", "xdot_next", "effort_next", "theta", "thetadot"])


def plant_description(model, period):
    """What the harness's plant contains, in words (the manifest's ``harness_plant``, the loop's comment)."""
    actuation = model.actuation
    parts = [f"model {model.spec.name}: the rigid body"]
    if actuation.has_rotor:
        each = model.reflected_inertia()
        amount = f"{each[0]:.4g}" if np.all(each == each[0]) else ", ".join(f"{v:.4g}" for v in each)
        parts.append(f"the rotors' reflected inertia ({amount} "
                     f"{'kg' if model.mechanism.actuator_unit == 'N' else 'kg m^2'} per actuator)")
    if actuation.has_friction:
        parts.append("the actuators' friction")
    if actuation.has_passive_damping:
        parts.append("the passive joints' damping")
    if actuation.effort_limit is not None:
        parts.append(f"the command clipped at the current limit ({actuation.current_limit:g} A)")
    if actuation.current_lag:
        parts.append(f"the current loop ({actuation.current_bandwidth:g} Hz first-order lag, solved exactly)")
    return ", ".join(parts) + f"; one RK4 step per {float(period) * 1e3:g} ms period"


def write_harness(controller, out, name, precision, plant_model=None):
    """``plant.c``/``.h`` (the plant step, double precision; with a streamed reference also the trajectory it
    streams, ``plant_reference``) and ``rt_loop.c``.

    ``plant_model``: the machine the harness simulates (:func:`plant_step`), default the controller's model (a
    scenario's export passes its plant). Same sizes as the controller's model.
    """
    model = plant_model or controller.model
    if (model.n_task, model.n_actuators) != (controller.model.n_task, controller.model.n_actuators):
        raise InputError("the harness's plant and the controller's model have different sizes", argument="plant_model")
    period = float(controller.period or 1e-3)
    plant = plant_step(model, period)
    streamed = isinstance(controller.reference, StreamedReference)
    functions = [plant] + ([renamed(controller.reference.source.function, "plant_reference")] if streamed else [])
    gen = ca.CodeGenerator("plant.c", {"with_header": True})
    for fn in functions:
        gen.add(fn)
    gen.generate(str(out) + "/")
    plant_c = out / "plant.c"
    plant_c.write_text(template("pragmas.h.in") + plant_c.read_text() + "\n#if defined(__GNUC__)\n#pragma GCC diagnostic pop\n#endif\n")
    plant_h = out / "plant.h"
    x0 = np.asarray(controller.reference(0.0)[0], float)
    theta0 = np.asarray(model.task_functions["actuator_coordinates"](x0), float).ravel()
    # the drives start holding the platform still, as the simulation's plant does
    machine = plant_of(model)
    effort0 = (machine.initial_state(x0, np.zeros_like(x0))[machine.layout.slice("effort")]
               if model.actuation.current_lag else np.zeros(model.n_actuators))
    (out / "rt_loop.c").write_text(template("rt_loop.c.in").format(
        name=name, period=period, n_task=model.n_task, n_act=model.n_actuators,
        plant=plant_description(model, period), effort0=", ".join(repr(float(v)) for v in effort0),
        x0=", ".join(repr(float(v)) for v in x0), theta0=", ".join(repr(float(v)) for v in theta0),
        plant_sz_arg=max(fn.sz_arg() for fn in functions), plant_sz_res=max(fn.sz_res() for fn in functions),
        plant_sz_iw=max(fn.sz_iw() for fn in functions), plant_sz_w=max(fn.sz_w() for fn in functions),
        preview_decl=template("rt_preview.c.in").format(upper=name.upper(), n_task=model.n_task) if streamed else "",
        preview_fill=("        if (fill_preview((double)k * period)) { fputs(\"reference failed\\n\", stderr); "
                      "return 1; }\n") if streamed else "",
        preview_arg=", preview" if streamed else ""))
    return [plant_c, plant_h, out / "rt_loop.c"]


def run_rt(out_dir, seconds):
    """Run the built harness for ``seconds``: its ``latency.json`` as a dict (``p50_us``, ``p99_us``, ``max_us``,
    ``deadline_misses``, ``sched_fifo``, ...)."""
    out = Path(out_dir)
    if not (out / "rt_loop").is_file():
        raise SrspmError(f"{out / 'rt_loop'} is not built (build first)")
    run = subprocess.run(["./rt_loop", repr(float(seconds)), "latency.json"], cwd=out, capture_output=True,
                         text=True, timeout=max(60.0, 3 * float(seconds) + 30))
    if run.returncode != 0:
        raise SrspmError(f"rt_loop exited with {run.returncode}: {short(run.stderr or run.stdout, 300)}")
    return json.loads((out / "latency.json").read_text())
