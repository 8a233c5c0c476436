"""Report chapter 3 side by side: the root trackers and the angular-velocity formulations on one free fall.

The report's reference fall (rest at the model's home pose, ``tau = 0``) in the extended model
mapped to actuator space, once per root tracker (:data:`~srspm_ctrl.dynamics.trackers.TRACKERS`) and
once more with Newton on the other angular-velocity formulation. Per method: the loop-closure error
``e1`` over time, its largest value, the wall time per accepted step, where the run stopped (the
gain-type singularity), the branch switches and how far its poses are from Newton's. The branch
switches are counted independently of the trackers: at every output sample, every assembly mode of
the sample's actuator values is found; a switch is a sample whose pose is nearest a different mode
than the one continuing the previous sample's (modes matched from sample to sample by distance).

:func:`compare_root_tracking` runs it; ``srspm-ctrl compare MODEL --root-tracking --out DIR`` writes
``root_tracking.json`` (one entry per method), ``root_tracking.md`` and the figure of ``e1`` against
time for every method.
"""

import json

import numpy as np

from ..core.json_values import jsonable
from ..core.output import MARKERS, write_run
from ..dynamics.model import load_model
from ..dynamics.trackers import TRACKERS, branch_distance
from ..errors import InputError
from ..simulation.free_fall import simulate_free_fall
from ..simulation.integrators import IntegratorSettings
from ..spec.model_spec import ANGULAR_VELOCITY_FORMULATIONS

__all__ = ["compare_root_tracking", "root_tracking_markdown", "DRIFT_TOLERANCES"]

DRIFT_TOLERANCES = (1e-6, 1e-8, 1e-10)
"""Relative tolerances of the first-order method's drift study (absolute ones 100 times smaller)."""


def _branch_switches(model, result):
    """Samples where the run's pose leaves the assembly mode it followed (found independently, every mode per sample)."""
    theta, x = result.series["theta"], result.series["x"]
    switches, previous = 0, None
    for k in range(len(result.t)):
        if not (np.all(np.isfinite(theta[k])) and np.all(np.isfinite(x[k]))):
            continue
        modes = [m.x for m in model.forward_kinematics_all(theta[k])]
        if not modes:
            continue
        chosen = min(range(len(modes)), key=lambda i: branch_distance(modes[i], x[k]))
        if previous is not None:
            continued = min(range(len(modes)), key=lambda i: branch_distance(modes[i], previous))
            switches += int(chosen != continued)
        previous = modes[chosen]
    return switches


def _entry(method, tracker, angular_velocity, result, reference=None, switches=None):
    s = result.summary
    stop = s.get("stop") or {}
    entry = {
        "method": method,
        "tracker": tracker,
        "angular_velocity": angular_velocity,
        "status": result.status,
        "message": result.message,
        "e1_max": s["e1_max"],
        "e1_final": float(result.series["e1"][-1]),
        "energy_drift_pct": s["energy_drift_pct"],
        "steps": s["steps"],
        "wall_time_s": s["wall_time_s"],
        "us_per_step": 1e6 * s["wall_time_s"] / max(s["steps"], 1),
        "compiled_code": s["compiled_code"],
        "simulated_s": s["simulated_s"],
        "stopped_at_s": stop.get("last_accepted_s") if not result.completed else None,
        "singularity_detected_at_s": stop.get("detected_at_s") if stop.get("reason") == "SingularityError" else None,
        "stop_reason": stop.get("reason"),
        "branch_switches": switches,
        "branch_fallbacks": s.get("branch_fallbacks"),
        "branch_searches": s.get("branch_searches"),
        "max_pose_difference_from_newton": None,
    }
    if reference is not None:
        n = min(len(reference.t), len(result.t))
        diff = np.abs(result.series["x"][:n] - reference.series["x"][:n])
        entry["max_pose_difference_from_newton"] = float(np.nanmax(diff)) if n else None
    return entry


def compare_root_tracking(model, out_dir=None, x0=None, duration=1.0, output_steps=100, rtol=1e-10, atol=1e-12,
                          singularity_threshold=1e-3, trackers=TRACKERS, angular_velocity=True, drift_study=True,
                          branch_check=True, plots=True, progress=None):
    """The free fall followed by each root tracker (and Newton on each angular-velocity formulation).

    Parameters
    ----------
    model : Model
        Any mechanism.
    out_dir : str or Path, optional
        Where ``root_tracking.json``, ``root_tracking.md`` and ``root_tracking_e1.png`` go (written
        together into a fresh folder; nothing is written without it).
    x0 : (n_task,) array, optional
        The start pose, at rest (default the model's home pose; the SRSPM's is the report's).
    duration : float
        [s]; the actuator-space fall stops earlier at the gain-type singularity.
    output_steps : int
        Output intervals (the ``e1`` series and the branch check are on them).
    rtol, atol : float
        RKF45 tolerances of every run.
    singularity_threshold : float
        Every run stops when ``rcond(J_d)`` falls below it.
    trackers : sequence of str
        A subset of :data:`~srspm_ctrl.dynamics.trackers.TRACKERS`.
    angular_velocity : bool
        Also run Newton on the model's other angular-velocity formulation(s) (the three-point one only where a
        body declares three points).
    drift_study : bool
        Also run the first-order method at each of :data:`DRIFT_TOLERANCES` (its drift against the tolerance).
    branch_check : bool
        Count branch switches (every assembly mode at every output sample: about 10 ms a sample).
    plots : bool
    progress : callable, optional
        ``progress(message)`` before each run.

    Returns
    -------
    dict
        Method name -> entry (the content of ``root_tracking.json``): ``e1_max``, ``us_per_step``,
        ``stopped_at_s``, ``status``, ``branch_switches``, ... and, for ``first_order`` with the drift
        study, ``drift_by_rtol``.
    """
    unknown = [t for t in trackers if t not in TRACKERS]
    if unknown:
        raise InputError(f"unknown tracker {unknown[0]!r}; known: {list(TRACKERS)}", argument="trackers")
    x0 = np.asarray(model.mechanism.home if x0 is None else x0, dtype=float)
    say = progress or (lambda message: None)

    def fall(m, tracker, tol=(rtol, atol)):
        return simulate_free_fall(m, x0, space="actuator", tracker=tracker, duration=duration,
                                  output_steps=output_steps, singularity_threshold=singularity_threshold,
                                  integrator=IntegratorSettings(rtol=tol[0], atol=tol[1]), name=f"root_tracking_{tracker}")

    own = model.spec.angular_velocity
    results, entries = {}, {}
    ordered = sorted(trackers, key=lambda t: t != "newton")  # Newton first: the others are compared with it
    for tracker in ordered:
        say(f"free fall, tracker {tracker}")
        results[tracker] = fall(model, tracker)
    reference = results.get("newton")
    for tracker in ordered:
        r = results[tracker]
        switches = _branch_switches(model, r) if branch_check else None
        entries[tracker] = _entry(tracker, tracker, own, r, reference if tracker != "newton" else None, switches)
    # the three-point formulation needs a body that declares three points (a platform; a linkage's has none)
    pointed = any(body.points is not None for body in model.mechanism.bodies)
    if angular_velocity:
        for other in (f for f in ANGULAR_VELOCITY_FORMULATIONS if f != own and (pointed or f == "rotation_derivative")):
            say(f"free fall, tracker newton, angular velocity {other}")
            variant = load_model(model.spec.with_overrides({"angular_velocity": other}))
            name = f"newton_{other}"
            results[name] = r = fall(variant, "newton")
            entries[name] = _entry(name, "newton", other, r, reference,
                                   _branch_switches(variant, r) if branch_check else None)
    if drift_study and "first_order" in entries:
        study = []
        for tol in DRIFT_TOLERANCES:
            say(f"first-order drift at rtol {tol:g}")
            r = fall(model, "first_order", (tol, tol * 1e-2))
            study.append({"rtol": tol, "atol": tol * 1e-2, "e1_max": r.summary["e1_max"], "steps": r.summary["steps"]})
        entries["first_order"]["drift_by_rtol"] = study
    if out_dir is not None:
        def write(folder):
            (folder / "root_tracking.json").write_text(json.dumps(jsonable(entries), indent=2) + "\n")
            (folder / "root_tracking.md").write_text(root_tracking_markdown(entries, model, x0, rtol, atol))
            files = [folder / "root_tracking.json", folder / "root_tracking.md"]
            if plots:
                from ..viz.plotting import plot_series_together

                files += plot_series_together(
                    {name: (r.t, r.series["e1"]) for name, r in results.items()}, folder,
                    title=f"{model.spec.name}: loop-closure error of each root tracker (free fall, actuator space)",
                    ylabel=r"$e_1 = \max|\eta|$ [m]", filename="root_tracking_e1.png", log=True)
            return files

        write_run(out_dir, write, marker=MARKERS["compare --root-tracking"])
    return entries


_COLUMNS = [("method", "{}"), ("status", "{}"), ("e1_max", "{:.2e}"), ("us_per_step", "{:.1f}"), ("steps", "{}"),
            ("stopped_at_s", "{:.4f}"), ("singularity_detected_at_s", "{:.4f}"), ("branch_switches", "{}"),
            ("branch_fallbacks", "{}"), ("max_pose_difference_from_newton", "{:.1e}"), ("energy_drift_pct", "{:.1e}")]


def root_tracking_markdown(entries, model=None, x0=None, rtol=None, atol=None):
    """The comparison as Markdown: the table, the first-order drift study and what the numbers say."""
    lines = []
    if model is not None:
        lines += [f"# Root tracking: {model.spec.name}, free fall in actuator space", "",
                  f"Start {np.round(x0, 6).tolist()} at rest; RKF45 rtol {rtol:g}, atol {atol:g}.", ""]
    lines += ["| " + " | ".join(c for c, _ in _COLUMNS) + " |", "|" + "|".join("---" for _ in _COLUMNS) + "|"]
    for e in entries.values():
        lines.append("| " + " | ".join("-" if e.get(c) is None else fmt.format(e[c]) for c, fmt in _COLUMNS) + " |")
    study = entries.get("first_order", {}).get("drift_by_rtol")
    if study:
        lines += ["", "First-order method: the drift against the integrator's tolerance", "",
                  "| rtol | e1_max [m] | steps |", "|---|---|---|"]
        lines += [f"| {s['rtol']:g} | {s['e1_max']:.2e} | {s['steps']} |" for s in study]
    newton = entries.get("newton")
    if newton is not None:
        lines += ["", "What the numbers say:", ""]
        lines.append(f"- Newton-Raphson keeps e1 at {newton['e1_max']:.1e} m for {newton['us_per_step']:.0f} us a step.")
        for name, e in entries.items():
            if name == "newton":
                continue
            ratio = e["us_per_step"] / max(newton["us_per_step"], 1e-12)
            lines.append(f"- {name}: e1 up to {e['e1_max']:.1e} m, {ratio:.1f} times Newton's time per step"
                         + (f", poses within {e['max_pose_difference_from_newton']:.1e} of Newton's"
                            if e.get("max_pose_difference_from_newton") is not None else "") + ".")
    notes = [f"- {e['method']}: {e['message']}" for e in entries.values() if e.get("message")]
    if notes:
        lines += ["", "Where each run ended:", "", *notes]
    return "\n".join(lines) + "\n"
