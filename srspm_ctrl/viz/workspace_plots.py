"""Figures of a workspace map: heat maps of its slices, and a 3-D page of the reachable region.

Both take a :class:`~srspm_ctrl.analysis.workspace.WorkspaceMap` (any object with its attributes).
"""

import json
from pathlib import Path

import numpy as np

from .frames import skeleton_function
from .viewer import _ERRORS, _escape, _ring

__all__ = ["plot_workspace_slices", "write_workspace_page", "plot_slice", "PAGE_MAX_POINTS"]

PAGE_MAX_POINTS = 60000
"""Feasible points drawn on the 3-D page at most (an even subsample of them beyond)."""

_INDEX_LABELS = {"dexterity": "dexterity [-]", "gain": "gain-type measure [-]",
                 "configuration": "configuration-space measure [-]", "effort": "holding effort",
                 "transmission": "velocity transmission"}


def _planes(grid):
    """The slices drawn: every pair of a 2-D or 3-D map's axes; a 6-D map's x-y, x-z and roll-pitch."""
    n = len(grid.shape)
    if n == 6:
        return [(0, 1), (0, 2), (3, 4)]
    return [(a, b) for a in range(n) for b in range(a + 1, n)][:3]


def plot_slice(wmap, quantity, axes=(0, 1), centre=None, ax=None, path=None):
    """One heat map of a slice: a constraint's margin (``"stroke"``, ...), an index (``"dexterity"``, ...) or
    ``"binding"`` (the constraint binding first at each point), the feasible region outlined.

    Parameters
    ----------
    wmap : WorkspaceMap
    quantity : str
    axes : (2,) int
        Which varied axes of the grid span the slice.
    centre : sequence, optional
        A point of the slice in the grid's coordinates (default the safe zone's centre).
    ax : matplotlib Axes, optional
    path : optional
        Draw onto ``ax``, or a new figure (returned).

    Returns
    -------
    matplotlib Axes
    """
    import matplotlib.pyplot as plt

    cut = wmap.slice_through(centre, axes)
    if ax is None:
        _, ax = plt.subplots(figsize=(4.6, 3.8))
    u, v = cut["axes"]
    extent = [u[0] - (u[1] - u[0]) / 2, u[-1] + (u[1] - u[0]) / 2, v[0] - (v[1] - v[0]) / 2, v[-1] + (v[1] - v[0]) / 2]
    feasible = cut["feasible"].T.astype(float)
    if quantity == "binding":
        values = np.ma.masked_where(feasible > 0, cut["binding"].T.astype(float))
        cmap = plt.get_cmap("tab10", max(len(wmap.constraints), 2))
        image = ax.imshow(values, origin="lower", extent=extent, aspect="auto", cmap=cmap,
                          vmin=-0.5, vmax=len(wmap.constraints) - 0.5, interpolation="nearest")
        bar = plt.colorbar(image, ax=ax, ticks=range(len(wmap.constraints)))
        bar.ax.set_yticklabels(list(wmap.constraints), fontsize=7)
        ax.set_title("binding constraint (outside)", fontsize=9)
    else:
        if quantity in cut["indices"]:
            values = np.ma.masked_where(feasible == 0, cut["indices"][quantity].T)
            unit = wmap.summary.get("units", {}).get(quantity, "")
            title = _INDEX_LABELS.get(quantity, quantity) + (f" [{unit}]" if quantity in ("effort", "transmission")
                                                             else "")
        else:
            values = np.ma.masked_invalid(cut["margins"][quantity].T)
            unit = wmap.summary.get("units", {}).get(f"{quantity}_margin", "")
            title = f"{quantity} margin [{unit}]"
        image = ax.imshow(values, origin="lower", extent=extent, aspect="auto", cmap="viridis",
                          interpolation="nearest")
        plt.colorbar(image, ax=ax)
        ax.set_title(title, fontsize=9)
    if 0 < feasible.sum() < feasible.size:
        ax.contour(u, v, feasible, levels=[0.5], colors="k", linewidths=0.8)
    ax.set_xlabel(cut["labels"][0])
    ax.set_ylabel(cut["labels"][1])
    if path is not None:
        ax.figure.savefig(path, dpi=110, bbox_inches="tight")
    return ax


def plot_workspace_slices(wmap, folder):
    """One PNG per slice through the safe zone's centre: the binding constraint, every index and every margin.

    Returns
    -------
    list of Path
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    quantities = ["binding", "dexterity", "gain", "configuration", "effort", "transmission"]
    quantities += [name for name in wmap.constraints if name not in ("reach",) and not name.endswith("singularity")]
    written = []
    for axes in _planes(wmap.grid):
        columns = 3
        rows = -(-len(quantities) // columns)
        fig, grid_axes = plt.subplots(rows, columns, figsize=(4.6 * columns, 3.8 * rows), squeeze=False)
        for ax, quantity in zip(grid_axes.ravel(), quantities):
            plot_slice(wmap, quantity, axes, ax=ax)
        for ax in grid_axes.ravel()[len(quantities):]:
            ax.axis("off")
        cut = wmap.slice_through(None, axes)
        at = ", ".join(f"{k} = {v:.4g}" for k, v in cut["at"].items())
        fig.suptitle(f"{wmap.summary['model']}: slice {cut['labels'][0]}-{cut['labels'][1]} at {at}")
        fig.tight_layout()
        path = Path(folder) / f"slice_{cut['labels'][0]}_{cut['labels'][1]}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        written.append(path)
    return written


def write_workspace_page(wmap, folder, index="dexterity", max_points=PAGE_MAX_POINTS):
    """``workspace.html``: the feasible poses as a 3-D point cloud coloured by an index, the machine drawn at home.

    Self-contained and offline (plotly's JavaScript inside), like ``viewer.html``; ``window.srspmWorkspace``
    holds ``points`` (drawn), ``feasible`` (in the map) and ``index``; ``document.body.dataset.ready`` is
    ``"1"`` once drawn. A map of orientations draws roll, pitch and yaw [deg] instead of positions (a task's
    map its varied coordinates, positions in space when only positions vary).

    Returns
    -------
    Path
    """
    import plotly.graph_objects as go

    grid = wmap.grid
    rows = np.flatnonzero(wmap.feasible)
    drawn = rows if rows.size <= max_points else rows[np.linspace(0, rows.size - 1, max_points).astype(int)]
    coords = grid.coordinates_of(drawn)
    # positions in space where only positions vary (a task's held or determined ones at their values), else
    # the varied coordinates themselves (a third axis of zeros for a 2-D map)
    positions = all(v < 3 for v in grid.varied) if grid.kind == "task" else grid.kind != "orientation"
    shown = (0, 1, 2) if positions else grid.varied if grid.kind == "task" else (3, 4, 5)
    xyz = np.column_stack([coords[:, list(shown)], np.zeros((len(coords), 3 - len(shown)))])
    values = wmap.indices[index][drawn]
    fig = go.Figure()
    fig.add_trace(go.Scatter3d(x=xyz[:, 0], y=xyz[:, 1], z=xyz[:, 2], mode="markers", name=f"feasible ({index})",
                               marker=dict(size=2, color=values, colorscale="Viridis", opacity=0.5,
                                           colorbar=dict(title=index))))
    if positions:
        model = wmap.model
        _, skeleton = skeleton_function(model)
        home = model.mechanism.home
        parts = skeleton(np.asarray(model.task_functions["inverse_kinematics"](home), dtype=float))
        parts = [np.asarray(p, dtype=float) for p in (parts if isinstance(parts, (list, tuple)) else [parts])]
        if parts:
            for leg in range(parts[0].shape[0]):
                pts = np.array([p[leg] for p in parts])
                fig.add_trace(go.Scatter3d(x=pts[:, 0], y=pts[:, 1], z=pts[:, 2], mode="lines", showlegend=False,
                                           line=dict(color="#444", width=5)))
            for ring in (parts[0], parts[-1]):
                x, y, z = _ring(ring)
                fig.add_trace(go.Scatter3d(x=x, y=y, z=z, mode="lines", showlegend=False,
                                           line=dict(color="#c33", width=6)))
    labels = [f"{name.removesuffix('_deg')} [deg]" if v >= 3 else f"{name} [m]"
              for v, name in zip(shown, (grid.names[v] for v in shown))] + ["-"] * (3 - len(shown))
    summary = wmap.summary
    fig.update_layout(title=f"{summary['model']}: {summary['map']} workspace, volume {summary['volume']:.4g} "
                            f"{summary['volume_unit']}",
                      scene=dict(xaxis_title=labels[0], yaxis_title=labels[1], zaxis_title=labels[2],
                                 aspectmode="data"), margin=dict(l=0, r=0, t=40, b=0))
    html = fig.to_html(include_plotlyjs=True, full_html=True, div_id="workspace")
    interface = ("<script>window.srspmWorkspace = " + json.dumps({"points": int(drawn.size),
                                                                  "feasible": int(rows.size), "index": index})
                 + "; document.body.dataset.ready = '1';</script>")
    html = html.replace("<head>", "<head>" + _ERRORS, 1).replace("</body>", interface + "</body>", 1)
    html = html.replace("<title>", "<title>" + _escape(summary["model"]) + " workspace ", 1) if "<title>" in html \
        else html
    path = Path(folder) / "workspace.html"
    path.write_text(html)
    return path

