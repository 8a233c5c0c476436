"""The 1 kHz real-time harness of an export: the controller steps against a plant on absolute deadlines.

:func:`write_harness` writes ``plant.c``/``.h`` (the plant: the controller's model, rigid body, one RK4 step
per control period with the efforts held; with a streamed reference also the trajectory it streams) and
``rt_loop.c`` (the loop: ``clock_nanosleep`` to absolute deadlines, ``SCHED_FIFO`` and ``mlockall`` when
permitted, each step timed into a histogram). :func:`run_rt` runs the built harness and reads its
``latency.json``.
"""

import json
import subprocess
from pathlib import Path

import casadi as ca
import numpy as np

from ..errors import SrspmError, short
from .c_code import renamed, template
from .preview import StreamedReference

__all__ = ["write_harness", "run_rt", "plant_step"]


def plant_step(model, period):
    """``plant_step(x, xdot, tau) -> (x_next, xdot_next, theta, thetadot)``: one RK4 step of the model's task-space
    forward dynamics over ``period`` with the efforts held, and the actuators it measures (at the new state)."""
    n = model.n_task
    x, xd, tau = ca.SX.sym("x", n), ca.SX.sym("xdot", n), ca.SX.sym("tau", model.n_actuators)
    fd = model.task_functions["forward_dynamics"]

    def rate(p, v):
        return v, fd(p, v, tau)

    h = float(period)
    k1 = rate(x, xd)
    k2 = rate(x + 0.5 * h * k1[0], xd + 0.5 * h * k1[1])
    k3 = rate(x + 0.5 * h * k2[0], xd + 0.5 * h * k2[1])
    k4 = rate(x + h * k3[0], xd + h * k3[1])
    x_next = x + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
    xd_next = xd + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    theta = model.task_functions["actuator_coordinates"](x_next)
    thetadot = model.task_functions["actuator_jacobian"](x_next) @ xd_next
    return ca.Function("plant_step", [x, xd, tau], [x_next, xd_next, theta, thetadot], ["x", "xdot", "tau"],
                       ["x_next", "xdot_next", "theta", "thetadot"])


def write_harness(controller, out, name, precision):
    """``plant.c``/``.h`` (the plant step, double precision; with a streamed reference also the trajectory it
    streams, ``plant_reference``) and ``rt_loop.c``."""
    model = controller.model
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
    (out / "rt_loop.c").write_text(template("rt_loop.c.in").format(
        name=name, period=period, n_task=model.n_task, n_act=model.n_actuators,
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
