"""Standalone C of a model's controller update and task-space dynamics (``srspm-ctrl codegen``)."""

import json
import os
import subprocess
from pathlib import Path

import casadi as ca
import numpy as np

from ..control.computed_torque import embedded_update
from ..control.gains import DEFAULT_KP
from ..build.codegen import find_compiler
from ..core.output import MARKERS, write_run
from ..dynamics.kinematics import NEWTON
from ..errors import SrspmError, short
from .c_code import c_identifier

__all__ = ["export_c", "export_model_c", "run_example"]


def export_c(functions, out_dir, name):
    """Write standalone C source and header of ``functions`` into ``out_dir``.

    Returns
    -------
    (Path, Path)
        The ``.c`` and ``.h`` files.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    gen = ca.CodeGenerator(f"{name}.c", {"with_header": True})
    for fn in functions:
        gen.add(fn)
    gen.generate(str(out) + os.sep)
    return out / f"{name}.c", out / f"{name}.h"


_EXAMPLE_C = r"""/* Calls the exported computed-torque update of model '{model}' once, at rest at the pose
 * x0 = {x0}, with the FK warm start 1 mm off, and prints the efforts next to the inverse
 * dynamics at that pose (they agree: at rest with zero error the law is the statics).
 *
 * Build and run:  cc -O2 example.c {stem}.c -o example -lm && ./example
 */
#include <stdio.h>
#include <stdlib.h>
#include "{stem}.h"

static casadi_real *alloc(casadi_int n) {{ return (casadi_real *)calloc(n > 0 ? n : 1, sizeof(casadi_real)); }}

/* Evaluate a generated function with heap work arrays sized by its *_work query. */
#define EVAL(fn, ARG, RES) do {{ \
    casadi_int sz_arg, sz_res, sz_iw, sz_w; \
    fn##_work(&sz_arg, &sz_res, &sz_iw, &sz_w); \
    const casadi_real **a = (const casadi_real **)calloc(sz_arg, sizeof(casadi_real *)); \
    casadi_real **r = (casadi_real **)calloc(sz_res, sizeof(casadi_real *)); \
    casadi_int *iw = (casadi_int *)calloc(sz_iw > 0 ? sz_iw : 1, sizeof(casadi_int)); \
    casadi_real *w = alloc(sz_w); \
    for (int i = 0; i < (int)(sizeof(ARG) / sizeof(ARG[0])); ++i) a[i] = ARG[i]; \
    for (int i = 0; i < (int)(sizeof(RES) / sizeof(RES[0])); ++i) r[i] = RES[i]; \
    if (fn(a, r, iw, w, 0)) {{ fprintf(stderr, #fn " failed\n"); return 1; }} \
    free(a); free(r); free(iw); free(w); \
}} while (0)

int main(void) {{
    casadi_real x0[{n}] = {{{x0_c}}};
    casadi_real zero[{n}] = {{0}}, zero_act[{m}] = {{0}}, kp[{n}], kd[{n}], q_e[{n_q}], theta[{m}], x_guess[{n}];
    casadi_real tau[{m}], x[{n}], residual, iterations, tau_id[{m}];
    for (int i = 0; i < {n}; ++i) {{ kp[i] = {kp}; kd[i] = {kd}; x_guess[i] = x0[i] + 1e-3; }}

    const casadi_real *ik_arg[] = {{x0}};
    casadi_real *ik_res[] = {{q_e}};
    EVAL({prefix}inverse_kinematics, ik_arg, ik_res);
    for (int i = 0; i < {m}; ++i) theta[i] = q_e[{act0} + i];

    const casadi_real *up_arg[] = {{x0, zero, zero, kp, kd, theta, zero_act, x_guess}};
    casadi_real *up_res[] = {{tau, x, &residual, &iterations}};
    EVAL({prefix}update, up_arg, up_res);

    const casadi_real *id_arg[] = {{x0, zero, zero}};
    casadi_real *id_res[] = {{tau_id}};
    EVAL({prefix}inverse_dynamics, id_arg, id_res);

    printf("FK: %g Newton steps, residual %.3e\n", iterations, residual);
    for (int i = 0; i < {m}; ++i) printf("tau[%d] = %.12g  (inverse dynamics %.12g) {unit}\n", i, tau[i], tau_id[i]);
    return 0;
}}
"""


def export_model_c(model, out_dir, space="actuator", fk_tol=NEWTON.tol, fk_steps=NEWTON.warm_steps, x0=None,
                   gains=(DEFAULT_KP, None)):
    """Standalone C for a model's controller and dynamics, with a small example program.

    Writes ``MODEL.c`` / ``.h`` (``MODEL`` the model's name made a C identifier) holding ``MODEL_update`` (FK +
    computed-torque law, reference and gains as inputs, see :func:`~srspm_ctrl.control.embedded_update`),
    ``MODEL_forward_dynamics``, ``MODEL_inverse_dynamics``, ``MODEL_inverse_kinematics`` and
    ``MODEL_energy`` (task space, SI units), plus ``example.c``, ``README.md`` and ``model_export.json``
    (what was exported, the folder's marker). ``out_dir`` must be new, empty or an earlier model
    export (:mod:`~srspm_ctrl.core.output`): a user's files are never overwritten or mixed in.

    Returns
    -------
    list of Path
    """
    settings = {"model": model.spec.name, "space": space, "fk_tol": float(fk_tol), "fk_steps": int(fk_steps)}

    def write(folder):
        files = _write_model_c(model, Path(folder), space, fk_tol, fk_steps, x0, gains)
        manifest = Path(folder) / MARKERS["codegen MODEL"]
        manifest.write_text(json.dumps({**settings, "files": [f.name for f in files]}, indent=2) + "\n")
        return files + [manifest]

    return write_run(out_dir, write, marker=MARKERS["codegen MODEL"])


def _write_model_c(model, out, space, fk_tol, fk_steps, x0, gains):
    stem = c_identifier(model.spec.name)
    prefix = f"{stem}_"
    fns = []
    for name, fn in (("update", embedded_update(model, space, fk_tol, fk_steps)),
                     *((name, model.task_functions[name])
                       for name in ("forward_dynamics", "inverse_dynamics", "inverse_kinematics", "energy"))):
        args = fn.sx_in() if fn.is_a("SXFunction") else fn.mx_in()
        fns.append(ca.Function(prefix + name, args, fn.call(args), fn.name_in(), fn.name_out()))
    c_file, h_file = export_c(fns, out, stem)
    if x0 is None:
        x0 = model.mechanism.home
    kp = float(gains[0])
    kd = float(gains[1]) if gains[1] is not None else 2 * float(np.sqrt(kp))
    example = out / "example.c"
    example.write_text(_EXAMPLE_C.format(
        model=model.spec.name, stem=stem, prefix=prefix, x0=list(map(float, x0)),
        x0_c=", ".join(repr(float(v)) for v in x0), n_q=model.n_q, n=model.n_task, m=model.n_actuators,
        act0=int(model.mechanism.actuators[0]),
        kp=repr(kp), kd=repr(kd), unit=model.mechanism.actuator_unit))
    readme = out / "README.md"
    readme.write_text(
        f"# Generated C for model `{model.spec.name}` ({space}-space computed torque)\n\n"
        f"Generated by srspm_ctrl with CasADi {ca.__version__}. Functions (CasADi calling convention,\n"
        f"see `{stem}.h`; work sizes from each `*_work`):\n\n"
        + "".join(f"- `{fn.name()}({', '.join(fn.name_in())}) -> ({', '.join(fn.name_out())})`\n" for fn in fns)
        + f"\nBuild and run the example: `cc -O2 example.c {stem}.c -o example -lm && ./example`\n\n"
        "Units: metres, Gibbs vectors, seconds; efforts in N (prismatic) or N m (revolute).\n"
        f"`{prefix}update` takes at most {fk_steps} Newton steps; `residual > {fk_tol:g}` means the FK did not\n"
        "converge and the efforts must not be applied.\n")
    return [c_file, h_file, example, readme]


def run_example(out_dir, compiler=None):
    """Build and run the example program of an :func:`export_model_c` folder; returns what it printed.

    Raises
    ------
    SrspmError
        No C compiler (set ``CC``), or the build or the program failed (the command and its first lines).
    """
    out = Path(out_dir)
    cc = compiler or find_compiler()
    if cc is None:
        raise SrspmError("building the example needs a C compiler (set CC)")
    manifest = json.loads((out / MARKERS["codegen MODEL"]).read_text())
    sources = [name for name in manifest["files"] if name.endswith(".c") and name != "example.c"]
    cmd = [cc, "-O2", "example.c", *sources, "-o", "example", "-lm"]
    build = subprocess.run(cmd, cwd=out, capture_output=True, text=True)
    if build.returncode != 0:
        raise SrspmError(f"{' '.join(cmd)} exited with {build.returncode}: {short(build.stderr, 300)}")
    run = subprocess.run(["./example"], cwd=out, capture_output=True, text=True)
    if run.returncode != 0:
        raise SrspmError(f"./example exited with {run.returncode}: {short(run.stderr, 300)}")
    return run.stdout
