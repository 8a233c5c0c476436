"""Dynamics formulations of the SRSPM side by side (report chapters 4-6, Tables 6.1-6.2, Fig. 6.4).

Five formulations of the same platform, all derived by the one generic engine:

- ``configuration``: ``q = (l, phi, psi)`` (18) with the moving platform's 12 rigidity
  constraints (6 edges, 3 diagonals forming rigid triangles, 3 coplanarities); the platform's
  pose comes from three of its vertices and its angular velocity from their velocities by
  Angeles' method (report section 3.2). Forward dynamics eliminates the multipliers (report eq. 2.9) and
  is integrated without constraint enforcement, so the drift shows (report Figs. 4.1-4.4);
- ``configuration_actuator``: that model mapped onto the leg lengths, passive angles by
  Newton-Raphson root tracking (report section 4.3);
- ``configuration_task``: that model mapped onto the task pose through the IK, with the
  velocity terms from the partial derivatives of ``M_x`` (report section 4.4, eq. 4.6);
- ``extended_task`` and ``extended_actuator``: the extended model's two mappings.

:func:`compare` runs the reference free fall in every one and writes the table.
"""

import json
import time
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import casadi as ca
import numpy as np

from ..core.casadi_tools import named_function, operation_count
from ..core.geometry import angular_velocity_from_points, vee
from ..dynamics.checks import conditioning, energy_drift_pct
from ..dynamics.kinematics import NEWTON, NewtonTracker
from ..dynamics.lagrangian import ConstrainedLagrangian
from ..dynamics.reduction import ExplicitReduction, ReducedModel
from ..errors import InputError, SrspmError
from ..mechanisms.base import Body
from ..mechanisms.hexapod import leg_attachments
from ..mechanisms.ups import leg_bodies
from ..simulation.free_fall import NewtonRootTrackingRhs, simulate_free_fall, tracked_samples
from ..simulation.integrators import make_integrator
from ..simulation.plant import second_order_rhs
from ..core.json_values import jsonable
from ..core.output import MARKERS, write_run
from ..simulation.results import SimulationResult

__all__ = ["ConfigurationSpace", "compare", "available_formulations", "FORMULATIONS", "FormulationRun"]

FORMULATIONS = ("configuration", "configuration_actuator", "configuration_task", "extended_task",
                "extended_actuator")


class ConfigurationSpace:
    """The SRSPM in configuration space ``q = (l, phi, psi)`` with 12 platform rigidity constraints.

    Parameters
    ----------
    model : Model
        An SRSPM (mechanism ``ups``); its parameters and IK are reused.

    Attributes
    ----------
    system : ConstrainedLagrangian
        18 coordinates, 12 constraints [m].
    """

    def __init__(self, model):
        if model.spec.mechanism != "ups":
            raise SrspmError(f"the configuration-space formulation is built for the ups mechanism "
                             f"(report chapter 4), not {model.spec.mechanism!r}")
        self.model = model
        spec = model.spec
        q = ca.SX.sym("q_c", 18)
        names = [f"{stem}{i}" for stem in ("l", "phi", "psi") for i in range(1, 7)]
        legs, tips = leg_bodies(spec, q, q[0:6], q[6:12], q[12:18])
        _, top = leg_attachments(spec)
        # report section 3.2: pose and angular velocity from three vertices, one per pair
        # (their centroid is the platform centre by the hexagon's 120-degree symmetry)
        three = [tips[0], tips[2], tips[4]]
        centre = sum(three) / 3
        rotation = self._rotation(tips, top, centre)
        qd = ca.SX.sym("qd", q.numel())
        omega_world = angular_velocity_from_points(three, [ca.jtimes(t, q, qd) for t in three])
        rates = ca.jacobian(rotation.T @ omega_world, qd)  # body frame, linear in qd
        platform = Body("platform", spec.value("platform", "mass"), spec.diag("platform", "inertia"),
                        centre, rotation, rates)
        self.system = ConstrainedLagrangian(q, [platform, *legs], self._rigidity(tips, top), gravity=spec.gravity,
                                            names=names)
        self.q = q
        self._rotation_expr, self._centre = rotation, centre

    @staticmethod
    def _rotation(tips, top, centre):
        # R maps the platform-frame triad of vertices 1 and 3 onto the world one (exact when rigid)
        a, b = tips[0] - centre, tips[2] - centre
        world = ca.horzcat(a, b, ca.cross(a, b))
        local = np.column_stack([top[0], top[2], np.cross(top[0], top[2])])
        return world @ ca.DM(np.linalg.inv(local))

    @staticmethod
    def _rigidity(tips, top):
        """6 edges, 3 diagonals (rigid triangles 1-2-3, 3-4-5, 5-6-1 and 1-3-5), 3 coplanarities [m]."""
        pairs = [(i, (i + 1) % 6) for i in range(6)] + [(0, 2), (2, 4), (4, 0)]
        out = [ca.norm_2(tips[i] - tips[j]) - float(np.linalg.norm(top[i] - top[j])) for i, j in pairs]
        normal = ca.cross(tips[2] - tips[0], tips[4] - tips[0])
        normal = normal / ca.norm_2(normal)
        out += [ca.dot(tips[k] - tips[0], normal) for k in (1, 3, 5)]
        return ca.vertcat(*out)

    def coordinates_of_pose(self, x):
        """``q = (l, phi, psi)`` (18,) of a task pose by the closed-form IK."""
        return self.model.inverse_kinematics(x)[6:24]

    @cached_property
    def functions(self):
        """``forward_dynamics(q, qd, tau) -> qdd`` (multipliers eliminated) and ``pose(q) -> x``."""
        sysm = self.system
        q, qd = sysm.q, sysm.qd
        tau = ca.SX.sym("tau", 6)
        mass = sysm.mass_matrix
        force = ca.vertcat(tau, ca.SX.zeros(12)) - sysm.coriolis_force - sysm.gravity_force
        jac = sysm.constraint_jacobian
        chol = ca.chol(mass)
        m_inv_f = ca.solve(chol, ca.solve(chol.T, force))
        m_inv_jt = ca.solve(chol, ca.solve(chol.T, jac.T))
        lam = -ca.solve(jac @ m_inv_jt, sysm.constraint_bias + jac @ m_inv_f)
        qdd = m_inv_f + m_inv_jt @ lam
        rot = self._rotation_expr
        gibbs = vee(rot - rot.T) / (1 + ca.trace(rot))
        return {
            "forward_dynamics": named_function("forward_dynamics", [q, qd, tau], ["q", "qdot", "tau"], [qdd],
                                               ["qddot"]),
            "pose": named_function("pose", [q], ["q"], [ca.vertcat(self._centre, gibbs)], ["x"]),
        }

    @cached_property
    def actuator(self):
        """Mapped onto the leg lengths (passive angles by root tracking)."""
        return ReducedModel(self.system, np.arange(6), np.arange(6), label="l")

    @cached_property
    def task(self):
        """Mapped onto the task pose through the IK (explicit, no drift)."""
        x = ca.SX.sym("x", 6)
        q_of_x = self.model.mechanism.inverse_kinematics(x)[6:24]
        return ExplicitReduction(self.system, q_of_x, x, np.arange(6), label="x")


@dataclass
class FormulationRun:
    """One formulation's free fall: its table entry and its series for the plots."""

    entry: dict
    t: np.ndarray
    series: dict


def _c_bytes(function):
    gen = ca.CodeGenerator("probe.c")
    gen.add(function)
    return len(gen.dump())


def _checks_series(system, q, qd, qdd):
    n = len(q)
    cons = system.functions["consistency"].map(n)
    e = np.column_stack([np.asarray(v).ravel() for v in cons(q.T, qd.T, qdd.T)])
    energy = np.asarray(system.functions["energy"].map(n)(q.T, qd.T)).ravel()
    return {"e1": e[:, 0], "e2": e[:, 1], "e3": e[:, 2], "energy": energy, "e4": energy_drift_pct(energy)}


def _entry(name, coordinates, constraints, t, series, wall, build, fd, mass_nnz, status, message, duration,
           last_step=None):
    # how far it got: the last accepted step (past the last output sample when stopped between them)
    reached = max(float(t[-1]) if len(t) else 0.0, last_step or 0.0)
    return {
        "formulation": name, "coordinates": coordinates, "constraints": constraints,
        "simulated_s": reached, "last_output_s": float(t[-1]) if len(t) else 0.0,
        "duration_s": duration, "status": status, "message": message,
        "wall_s": wall, "build_s": build,
        "e1_max": float(np.nanmax(series["e1"])), "e2_max": float(np.nanmax(series["e2"])),
        "e3_max": float(np.nanmax(series["e3"])),
        "energy_drift_pct": float(np.nanmax(np.abs(series["e4"]))),
        "M_nnz": mass_nnz, "ops_forward_dynamics": operation_count(fd), "generated_c_bytes": _c_bytes(fd),
    }


def _integrate(rhs, y0, t_eval, integrator):
    build0 = time.perf_counter()
    integrator.prepare(rhs)
    build = time.perf_counter() - build0
    wall0 = time.perf_counter()
    run = integrator.integrate(rhs, t_eval, y0, params=np.zeros(6))
    return run, time.perf_counter() - wall0, build


def run_configuration(cs, x0, t_eval, integrator):
    """Free fall of the configuration-space model (18 coordinates, no constraint enforcement)."""
    fd = cs.functions["forward_dynamics"]
    run, wall, build = _integrate(second_order_rhs("configuration_rhs", fd), np.concatenate(
        [cs.coordinates_of_pose(x0), np.zeros(18)]), t_eval, integrator)
    q, qd = run.y[:, :18], run.y[:, 18:]
    qdd = np.asarray(fd.map(len(q))(q.T, qd.T, np.zeros((6, len(q))))).T
    series = _checks_series(cs.system, q, qd, qdd)
    series["x"] = np.asarray(cs.functions["pose"].map(len(q))(q.T)).T
    return FormulationRun(_entry("configuration", 18, 12, run.t, series, wall, build, fd,
                                 int(cs.system.mass_matrix.nnz()), *_status(run), t_eval[-1]), run.t, series)


def run_configuration_task(cs, x0, t_eval, integrator):
    """Free fall of the configuration-space model mapped to task space through the IK."""
    red = cs.task
    fd = red.functions["forward_dynamics"]
    run, wall, build = _integrate(second_order_rhs("configuration_task_rhs", fd), np.concatenate([x0, np.zeros(6)]),
                                  t_eval, integrator)
    x, xd = run.y[:, :6], run.y[:, 6:]
    n = len(x)
    xdd = np.asarray(fd.map(n)(x.T, xd.T, np.zeros((6, n)))).T
    q = np.asarray(red.functions["coordinates"].map(n)(x.T)).T
    qd = np.asarray(red.functions["rates"].map(n)(x.T, xd.T)).T
    qdd = np.asarray(red.accelerations().map(n)(x.T, xd.T, xdd.T)).T
    series = _checks_series(cs.system, q, qd, qdd)
    series["x"] = x
    return FormulationRun(_entry("configuration_task", 6, 0, run.t, series, wall, build, fd,
                                 int(cs.system.mass_matrix.nnz()), *_status(run), t_eval[-1]), run.t, series)


def run_configuration_actuator(cs, x0, t_eval, integrator, tol=NEWTON.tol, max_iter=NEWTON.max_iter, threshold=1e-3):
    """Free fall in leg lengths with the passive angles by Newton-Raphson (stops near the singularity)."""
    red = cs.actuator
    tracker = NewtonTracker(red, tol, max_iter, "rcond", threshold)
    fd = red.functions["forward_dynamics"]
    q0 = cs.coordinates_of_pose(x0)
    y0 = np.concatenate([q0[:6], np.zeros(6)])
    rhs = NewtonRootTrackingRhs(red, tracker, q0[red.dependent])  # builds its Functions before the clock
    rhs(0.0, y0)
    wall0 = time.perf_counter()
    run = integrator.integrate(rhs, t_eval, y0)
    wall = time.perf_counter() - wall0
    q, qd, qdd = tracked_samples(red, run.y, q0[red.dependent], tol, max_iter)
    m = red.dependent.size
    jds = red.functions["dependent_jacobian"].map(len(q))(q.T).full()  # (m, m N): one J_d per block of columns
    cond = conditioning(jds.reshape(m, len(q), m).transpose(1, 0, 2), "rcond")
    series = _checks_series(cs.system, q, qd, qdd)
    series["x"] = np.asarray(cs.functions["pose"].map(len(q))(q.T)).T
    series["conditioning"] = cond
    return FormulationRun(_entry("configuration_actuator", 6, 12, run.t, series, wall, 0.0, fd,
                                 int(cs.system.mass_matrix.nnz()), *_status(run), t_eval[-1], run.t_last),
                          run.t, series)


def _status(run):
    if run.failure is None:
        return "completed", ""
    return ("stopped" if "singular" in str(run.failure) else "failed"), str(run.failure)


def run_extended(model, space, x0, t_eval, integrator, threshold=1e-3):
    """Free fall of the extended model mapped to ``space`` (the foundation's simulation)."""
    res = simulate_free_fall(model, x0, duration=t_eval[-1], output_steps=len(t_eval) - 1, space=space,
                             integrator=integrator, singularity_threshold=threshold if space == "actuator" else 0.0)
    fd = (model.task_functions if space == "task" else model.actuator.functions)["forward_dynamics"]
    series = {k: res[k] for k in ("e1", "e2", "e3", "e4", "energy", "x")}
    coordinates, constraints = ((model.n_task, 0) if space == "task"
                                else (model.n_actuators, model.n_q - model.n_actuators))
    entry = _entry(f"extended_{space}", coordinates, constraints, res.t, series,
                   res.summary["wall_time_s"], res.summary.get("build_s", 0.0), fd,
                   int(model.system.mass_matrix.nnz()), res.status, res.message, t_eval[-1],
                   (res.summary.get("stop") or {}).get("last_accepted_s"))
    return FormulationRun(entry, res.t, series)


def available_formulations(model):
    """The formulations :func:`compare` can run on ``model``: all five on a 6-UPS (the configuration-space ones
    are built for its legs), the extended model's two mappings on any other (the task-space one alone where
    the actuators are redundant: the actuator-space mapping needs them independent)."""
    if model.spec.mechanism == "ups" and not model.redundant:
        return FORMULATIONS
    return ("extended_task",) if model.redundant else ("extended_task", "extended_actuator")


def compare(model, out_dir=None, x0=None, duration=1.0, output_steps=100, rtol=1e-10,
            atol=1e-12, singularity_threshold=1e-3, formulations=None, plots=True, codegen=None):
    """Run the free fall in every formulation and write ``comparison.json``, ``comparison.md`` and figures.

    Parameters
    ----------
    model : Model
        An SRSPM for all five formulations; any model for the extended ones (:func:`available_formulations`).
    out_dir : str or Path, optional
    x0 : (n_task,) array, optional
        Initial pose (rest); default the model's home.
    duration : float
        [s].
    output_steps : int
    rtol, atol : float
        RKF45 tolerances, the same for every formulation.
    singularity_threshold : float
        The actuator-space formulations stop when rcond(J_d) falls below it.
    formulations : sequence of str, optional
        A subset of ``FORMULATIONS`` (default every one the model has, :func:`available_formulations`).
    plots : bool
    codegen : CodegenOptions, optional
        How the integration loops are compiled (the configuration-space Functions are large:
        compiling them takes about half a minute at ``-O3``; ``mode="off"`` uses the virtual machine).

    Returns
    -------
    list of FormulationRun
    """
    available = available_formulations(model)
    formulations = available if formulations is None else tuple(formulations)
    unknown = set(formulations) - set(FORMULATIONS)
    if unknown:
        raise InputError(f"unknown formulations {sorted(unknown)}; known: {list(FORMULATIONS)}",
                         argument="formulations")
    missing = [name for name in formulations if name not in available]
    if missing:
        raise InputError(f"{', '.join(missing)}: not for this model ({model.spec.mechanism}"
                         f"{', redundantly actuated' if model.redundant else ''}); it has {', '.join(available)}",
                         argument="formulations")
    x0 = np.asarray(model.mechanism.home if x0 is None else x0, dtype=float)
    t_eval = np.linspace(0.0, duration, int(output_steps) + 1)
    cs = ConfigurationSpace(model) if any(name.startswith("configuration") for name in formulations) else None
    runners = {
        "configuration": lambda integ: run_configuration(cs, x0, t_eval, integ),
        "configuration_actuator": lambda integ: run_configuration_actuator(cs, x0, t_eval, integ,
                                                                           threshold=singularity_threshold),
        "configuration_task": lambda integ: run_configuration_task(cs, x0, t_eval, integ),
        "extended_task": lambda integ: run_extended(model, "task", x0, t_eval, integ),
        "extended_actuator": lambda integ: run_extended(model, "actuator", x0, t_eval, integ, singularity_threshold),
    }
    runs = [runners[name](make_integrator("rkf45", rtol=rtol, atol=atol, codegen=codegen)) for name in formulations]
    if out_dir is not None:
        write_comparison(runs, model, cs, Path(out_dir), plots=plots)
    return runs


_COLUMNS = [("formulation", "{}"), ("coordinates", "{}"), ("constraints", "{}"), ("simulated_s", "{:.4f}"),
            ("wall_s", "{:.4f}"), ("e1_max", "{:.2e}"), ("e2_max", "{:.2e}"), ("e3_max", "{:.2e}"),
            ("energy_drift_pct", "{:.2e}"), ("M_nnz", "{}"), ("ops_forward_dynamics", "{}"),
            ("generated_c_bytes", "{}")]


def comparison_markdown(entries):
    """The comparison as a Markdown table."""
    head = "| " + " | ".join(c for c, _ in _COLUMNS) + " |"
    rule = "|" + "|".join("---" for _ in _COLUMNS) + "|"
    rows = ["| " + " | ".join(fmt.format(e[c]) if e[c] is not None else "-" for c, fmt in _COLUMNS) + " |"
            for e in entries]
    notes = [f"- {e['formulation']}: {e['status']}" + (f" ({e['message']})" if e["message"] else "") for e in entries]
    return "\n".join([head, rule, *rows, "", *notes]) + "\n"


def write_comparison(runs, model, cs, out, plots=True):
    """``comparison.json`` (a list), ``comparison.md``, per-formulation check plots, the sparsity figure, written
    as one output (``out`` new, empty or an earlier comparison: :func:`~srspm_ctrl.core.output.write_run`)."""
    entries = [r.entry for r in runs]
    return write_run(out, lambda folder: _write_comparison(runs, entries, model, cs, Path(folder), plots),
                     marker=MARKERS["compare"])


def _write_comparison(runs, entries, model, cs, out, plots):
    from ..viz.plotting import plot_checks, plot_sparsity

    (out / "comparison.json").write_text(json.dumps(jsonable(entries), indent=2) + "\n")
    (out / "comparison.md").write_text(comparison_markdown(entries))
    files = [out / "comparison.json", out / "comparison.md"]
    if plots:
        for r in runs:
            res = SimulationResult("free_fall", r.t, r.series, {"scenario": r.entry["formulation"],
                                                                 "model": model.spec.name})
            files += plot_checks(res, out, filename=f"checks_{r.entry['formulation']}.png")
        matrices, labels = [model.system.mass_matrix, model.system.coriolis_matrix], ["extended M", "extended C"]
        if cs is not None:
            matrices = [cs.system.mass_matrix, cs.system.coriolis_matrix, *matrices]
            labels = ["configuration M", "configuration C", *labels]
        files += plot_sparsity(matrices, labels, out, filename="sparsity_M_C.png")
    return files
