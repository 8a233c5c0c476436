"""What a study shows: ``sweep.md`` (best, worst and median points) and its figures.

Figures by the study's shape: a metric against the one varied key (failed points marked); a
heat map over two grid keys (with the sampled-data stability boundary python-control's model
predicts when the keys are a computed-torque gain and the control rate); histograms with
percentiles for a random study; otherwise each metric against each key.
"""

from pathlib import Path

import numpy as np

from ..errors import SpecError
from ..simulation.results import RAN_TO_END
from ..spec.keys import get_key

__all__ = ["write_report", "prediction_agreement", "predicted_radius_grid"]

_GAIN_KEYS = ("controller.kp", "controller.natural_frequency")
_RATE_KEY = "controller.rate"


def _numbers(rows, name):
    out = []
    for r in rows:
        v = r.get(name)
        out.append(float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else np.nan)
    return np.array(out)


def _geometric(values):
    values = np.asarray([v for v in values if np.isfinite(v)])
    return values.size > 1 and np.all(values > 0) and values.max() / values.min() > 5


def _edges(values, geometric):
    v = np.log(values) if geometric else np.asarray(values, dtype=float)
    if v.size == 1:
        e = np.array([v[0] - 0.5, v[0] + 0.5])
    else:
        mid = (v[1:] + v[:-1]) / 2
        e = np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])
    return np.exp(e) if geometric else e


def _label(key):
    return key


# -- the sampled-data prediction of a controller that offers one ---------------------------------------------
def _controller_class(sweep):
    """The base scenario's controller class, for kinds that run one (None otherwise)."""
    return sweep.base.parts.get("controller_class")


def _prediction_keys(sweep):
    """``(gain key, rate key)`` when the study's grid is a gain by the control rate of a controller that
    offers a prediction (:meth:`~srspm_ctrl.control.base.Controller.predicted_spectral_radius`)."""
    cls = _controller_class(sweep)
    if cls is None or not cls.offers_prediction():
        return None
    gain = next((k for k in _GAIN_KEYS if k in sweep.grid), None)
    if gain is None or _RATE_KEY not in sweep.grid or len(sweep.grid) != 2:
        return None
    return gain, _RATE_KEY


def predicted_radius_grid(sweep, gain_key, gains, rates, delay=0):
    """The predicted spectral radius of the sampled loop (ZOH, ``delay`` periods) at each (rate, gain).

    The controller's own :meth:`~srspm_ctrl.control.base.Controller.predicted_spectral_radius` at the
    settings each grid value gives it (so a ``kd`` left to its default follows ``2 sqrt(kp)``, a fixed
    ``kd`` stays fixed).

    Returns
    -------
    (len(rates), len(gains)) ndarray
    """
    from ..scenarios.tracking import controller_from_dict

    model = sweep.base.model()
    out = np.full((len(rates), len(gains)), np.nan)
    for j, gain in enumerate(gains):
        data = sweep.point_data({gain_key: float(gain)}, 0)
        try:
            cls, settings = controller_from_dict(data["controller"], model, tracker=data.get("tracker"))
        except SpecError:
            continue
        for i, rate in enumerate(rates):
            radius = cls.predicted_spectral_radius(settings, model, float(rate), delay)
            out[i, j] = np.nan if radius is None else radius
    return out


def _initial_error(point, base):
    try:
        offset = get_key(point.data, "initial.offset")
    except KeyError:
        offset = base.data["initial"]["offset"]
    return float(np.linalg.norm(np.asarray(offset, dtype=float)[:3]))


def prediction_agreement(result, plan):
    """Points where the linear sampled-data prediction and the nonlinear simulation agree.

    A simulation *diverged* when it failed or ended with a larger position error than it started
    with; the prediction says *unstable* when a pole of the sampled loop is outside the unit circle.

    Returns
    -------
    dict or None
        ``agree`` (fraction), the 2x2 ``table`` and the ``disagreements`` (point, values); None
        when the runs carry no prediction.
    """
    rows = [r for r in result.rows if r["status"] != "invalid" and r.get("predicted_stable") is not None]
    if not rows:
        return None
    points = {p.index: p for p in plan.points}
    table = {"stable_bounded": 0, "stable_diverged": 0, "unstable_bounded": 0, "unstable_diverged": 0}
    disagreements = []
    for r in rows:
        final = r.get("final_error_m")
        diverged = r["status"] == "failed" or (final is not None and final > _initial_error(points[r["point"]],
                                                                                              result.sweep.base))
        stable = bool(r["predicted_stable"])
        table[f"{'stable' if stable else 'unstable'}_{'diverged' if diverged else 'bounded'}"] += 1
        if stable == diverged:
            disagreements.append({"point": r["point"], **{k: r.get(k) for k in result.sweep.keys},
                                  "predicted_spectral_radius": r.get("predicted_spectral_radius"),
                                  "status": r["status"], "final_error_m": final})
    agree = (table["stable_bounded"] + table["unstable_diverged"]) / len(rows)
    return {"points": len(rows), "agree": agree, "table": table, "disagreements": disagreements}


# -- figures ------------------------------------------------------------------------------------------------
def _save(fig, path):
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _figure_metric_vs_key(result, key, path):
    import matplotlib.pyplot as plt

    metrics = list(result.sweep.metrics)[:4]
    rows = result.rows
    x = _numbers(rows, key)
    fig, axes = plt.subplots(len(metrics), 1, figsize=(7, 2.4 * len(metrics) + 0.6), sharex=True, squeeze=False)
    failed = np.array([r["status"] == "failed" for r in rows])
    for ax, metric in zip(axes[:, 0], metrics):
        y = _numbers(rows, metric)
        good = ~failed & np.isfinite(y) & np.isfinite(x)
        order = np.argsort(x[good])
        ax.plot(x[good][order], y[good][order], "o-", ms=4, lw=1, label="completed")
        if failed.any():
            ymark = np.nanmax(y[good]) if good.any() else 1.0
            ax.plot(x[failed], np.full(failed.sum(), ymark), "x", color="C3", ms=8, label="failed")
        if good.any() and np.all(y[good] > 0) and y[good].max() / max(y[good].min(), 1e-300) > 20:
            ax.set_yscale("log")
        ax.set_ylabel(metric, fontsize=8)
        ax.grid(True, alpha=0.3)
    if _geometric(x):
        axes[-1, 0].set_xscale("log")
    axes[-1, 0].set_xlabel(_label(key))
    axes[0, 0].legend(fontsize=8)
    axes[0, 0].set_title(f"{result.sweep.name}: {result.counts.get('completed', 0)} completed, "
                         f"{result.counts.get('failed', 0)} failed", fontsize=9)
    return _save(fig, path)


def _figure_heat_map(result, plan, path):
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    sweep = result.sweep
    kx, ky = list(sweep.grid)
    prediction = _prediction_keys(sweep)
    if prediction is not None:  # the gain along x, the rate along y
        kx, ky = prediction
    xs, ys = np.array(sweep.grid[kx], dtype=float), np.array(sweep.grid[ky], dtype=float)
    xs_sorted, ys_sorted = np.unique(xs), np.unique(ys)
    metric = sweep.metrics[0]
    grid = np.full((ys_sorted.size, xs_sorted.size), np.nan)
    state = np.zeros_like(grid)  # 0 completed, 1 failed, 2 invalid
    for r in result.rows:
        if sweep.samples > 1 and r["point"] % sweep.samples:
            continue  # one sample per cell: the first
        i = np.searchsorted(ys_sorted, float(r[ky]))
        j = np.searchsorted(xs_sorted, float(r[kx]))
        value = r.get(metric)
        grid[i, j] = value if isinstance(value, (int, float)) and not isinstance(value, bool) else np.nan
        state[i, j] = {"completed": 0, "limits_exceeded": 0, "stopped": 0, "failed": 1, "invalid": 2}[r["status"]]
    gx, gy = _geometric(xs_sorted), _geometric(ys_sorted)
    fig, ax = plt.subplots(figsize=(7.5, 5.5))
    ax.set_facecolor("0.85")  # cells without a completed run
    shown = np.where(state == 0, grid, np.nan)
    finite = shown[np.isfinite(shown)]
    norm = LogNorm(finite[finite > 0].min(), finite.max()) if finite.size and np.all(finite > 0) else None
    mesh = ax.pcolormesh(_edges(xs_sorted, gx), _edges(ys_sorted, gy), np.ma.masked_invalid(shown), norm=norm,
                         cmap="viridis", shading="flat")
    fig.colorbar(mesh, ax=ax, label=metric)
    for (i, j), s in np.ndenumerate(state):
        if s:
            ax.plot(xs_sorted[j], ys_sorted[i], "x" if s == 1 else ".", color="C3" if s == 1 else "0.5", ms=9)
    if gx:
        ax.set_xscale("log")
    if gy:
        ax.set_yscale("log")
    title = f"{sweep.name}: {metric} (x: failed run)"
    if prediction is not None:
        ex, ey = _edges(xs_sorted, gx), _edges(ys_sorted, gy)
        fine_x = (np.geomspace if gx else np.linspace)(ex[0], ex[-1], 160)
        fine_y = (np.geomspace if gy else np.linspace)(ey[0], ey[-1], 160)
        for delay, colour, style in ((0, "k", "-"), (1, "C1", "--")):
            radius = predicted_radius_grid(sweep, kx, fine_x, fine_y, delay)
            if np.nanmin(radius) < 1.0 < np.nanmax(radius):
                ax.contour(fine_x, fine_y, radius, levels=[1.0], colors=colour, linestyles=style, linewidths=2)
        ax.plot([], [], "k-", lw=2, label="predicted stability boundary (ZOH, as simulated)")
        ax.plot([], [], "--", color="C1", lw=2, label="the same with one period of delay")
        ax.legend(loc="lower right", fontsize=8)
        title += "\nlines: python-control's sampled-loop model (stable above them)"
    ax.set_xlabel(_label(kx))
    ax.set_ylabel(_label(ky))
    ax.set_title(title, fontsize=9)
    return _save(fig, path)


def _figure_histograms(result, path):
    import matplotlib.pyplot as plt

    metrics = [m for m in result.sweep.metrics if np.isfinite(_numbers(result.rows, m)).any()][:6]
    if not metrics:
        return None
    cols = 2 if len(metrics) > 1 else 1
    nrows = int(np.ceil(len(metrics) / cols))
    fig, axes = plt.subplots(nrows, cols, figsize=(5.5 * cols, 3.0 * nrows), squeeze=False)
    done = [r for r in result.rows if r["status"] in RAN_TO_END]
    for ax, metric in zip(axes.ravel(), metrics):
        values = _numbers(done, metric)
        values = values[np.isfinite(values)]
        ax.hist(values, bins=max(10, min(60, values.size // 5)), color="C0", alpha=0.8)
        for q, style in ((5, ":"), (50, "-"), (95, ":")):
            v = np.percentile(values, q)
            ax.axvline(v, color="C3", ls=style, lw=1.2)
            ax.text(v, ax.get_ylim()[1] * 0.95, f" p{q}\n {v:.3g}", fontsize=7, va="top", color="C3")
        ax.set_xlabel(metric, fontsize=8)
        ax.set_ylabel("points")
    for ax in axes.ravel()[len(metrics):]:
        ax.set_visible(False)
    fig.suptitle(f"{result.sweep.name}: {len(done)} completed of {len(result.rows)}", fontsize=9)
    return _save(fig, path)


def _figures(result, plan, out):
    sweep = result.sweep
    files = []
    if len(sweep.grid) == 2:
        files.append(_figure_heat_map(result, plan, out / "heatmap.png"))
    if sweep.distributions:
        files.append(_figure_histograms(result, out / "histograms.png"))
    if len(sweep.keys) == 1 or (len(sweep.grid) != 2 and not sweep.distributions):
        for key in sweep.keys:
            name = key.replace(".", "_")
            files.append(_figure_metric_vs_key(result, key, out / f"metrics_vs_{name}.png"))
    return [f for f in files if f is not None]


# -- sweep.md -----------------------------------------------------------------------------------------------
def _fmt(value):
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, list):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    return str(value)


def _markdown(result, agreement):
    sweep = result.sweep
    metric = sweep.metrics[0]
    counts = ", ".join(f"{n} {s}" for s, n in result.counts.items() if n)
    lines = [f"# {sweep.name}", ""]
    if sweep.description:
        lines += [sweep.description, ""]
    lines += [f"{len(result.rows)} points ({counts}); base scenario `{sweep.base.name}`; varied: "
              + ", ".join(f"`{k}`" for k in sweep.keys) + f"; seed {sweep.seed}.", ""]
    done = [r for r in result.rows if r["status"] in RAN_TO_END and isinstance(r.get(metric), (int, float))]
    columns = ["point", *sweep.keys, *sweep.metrics[:4], "status"]
    if done:
        ranked = sorted(done, key=lambda r: r[metric])
        picks = [("best", ranked[0]), ("median", ranked[len(ranked) // 2]), ("worst", ranked[-1])]
        lines += [f"By `{metric}` (completed points):", "", "| | " + " | ".join(columns) + " |",
                  "|---|" + "---|" * len(columns)]
        for label, row in picks:
            lines.append(f"| {label} | " + " | ".join(_fmt(row.get(c)) for c in columns) + " |")
        values = np.array([r[metric] for r in done], dtype=float)
        p5, p50, p95 = np.percentile(values, [5, 50, 95])
        lines += ["", f"`{metric}`: p5 {p5:.4g}, median {p50:.4g}, p95 {p95:.4g}, max {values.max():.4g}.", ""]
    failed = [r for r in result.rows if r["status"] in ("failed", "invalid")]
    if failed:
        lines += [f"{len(failed)} point{'s' if len(failed) > 1 else ''} did not complete; the first ones:", ""]
        for r in failed[:5]:
            values = ", ".join(f"{k} = {_fmt(r.get(k))}" for k in sweep.keys)
            lines.append(f"- point {r['point']} ({values}): {r['status']}: {r['message']}")
        lines.append("")
    if agreement is not None:
        t = agreement["table"]
        lines += ["## The sampled-data prediction against the simulations", "",
                  "Per axis the computed-torque error `e'' = -Kp e - Kd e'` on the double integrator with a "
                  "zero-order hold (as simulated: no computation delay); a run *diverged* when it failed or ended "
                  "with more position error than it started with.", "",
                  "| | simulation bounded | simulation diverged |", "|---|---|---|",
                  f"| predicted stable | {t['stable_bounded']} | {t['stable_diverged']} |",
                  f"| predicted unstable | {t['unstable_bounded']} | {t['unstable_diverged']} |", "",
                  f"They agree on {agreement['agree'] * 100:.1f} % of {agreement['points']} points."]
        for d in agreement["disagreements"][:8]:
            values = ", ".join(f"{k} = {_fmt(d.get(k))}" for k in sweep.keys)
            lines.append(f"- point {d['point']} ({values}): predicted spectral radius "
                         f"{_fmt(d['predicted_spectral_radius'])}, simulation {d['status']}, final error "
                         f"{_fmt(d['final_error_m'])} m")
        lines.append("")
    lines += [f"Wall time {result.wall_s:.2f} s (preparing {result.timings.get('prepare_s', 0):.2f} s, cluster "
              f"start {result.timings.get('cluster_s', 0):.2f} s). Table: `sweep.csv`; each point's summary: "
              "`points/ID/summary.json`.", ""]
    return "\n".join(lines)


def write_report(result, plan, plots=True):
    """Write ``sweep.md`` (and the figures) into the study's folder; returns the files written."""
    out = Path(result.out)
    agreement = prediction_agreement(result, plan)
    files = []
    if plots and result.rows:
        import matplotlib

        matplotlib.use("Agg", force=False)
        files += _figures(result, plan, out)
    if agreement is not None:
        import json

        from ..core.json_values import jsonable

        (out / "prediction.json").write_text(json.dumps(jsonable(agreement), indent=2) + "\n", encoding="utf-8")
        files.append(out / "prediction.json")
    (out / "sweep.md").write_text(_markdown(result, agreement), encoding="utf-8")
    return [out / "sweep.md", *files]
