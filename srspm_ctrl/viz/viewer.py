"""``viewer.html``: the run in 3-D, self-contained and offline (plotly's HTML with its JavaScript inside).

Play and pause, a time slider, orbit and zoom; the reference and the path travelled so far; the time
and the error of each frame. Open it from ``file://``: no server, no network. The page also exposes a
small interface for scripts and tests: ``window.srspmViewer`` (``legs``, ``frames``, ``show(k)``),
``#frame=K`` in the address shows frame ``K``, ``document.body.dataset.ready`` is ``"1"`` once drawn,
and ``window.srspmErrors`` lists any script error.
"""

import json
from pathlib import Path

import numpy as np

from ..errors import InputError, OutputError
from .frames import DEFAULT_FPS, motion_frames

__all__ = ["viewer_figure", "write_viewer", "VIEWER_MAX_FRAMES"]

VIEWER_MAX_FRAMES = 240

_ERRORS = ("<script>window.srspmErrors = [];"
           "window.addEventListener('error', function (e) { window.srspmErrors.push(String(e.message)); });"
           "</script>")

_INTERFACE = """
var gd = document.getElementById('{div}');
window.srspmViewer = {{
  legs: {legs}, frames: {frames}, div: gd,
  show: function (k) {{
    return Plotly.animate(gd, [String(k)], {{mode: 'immediate', frame: {{duration: 0, redraw: true}},
                                           transition: {{duration: 0}}}});
  }}
}};
function srspmReady() {{ document.body.dataset.ready = '1'; }}
var match = /frame=(\\d+)/.exec(window.location.hash);
if (match) {{ window.srspmViewer.show(Math.min(parseInt(match[1], 10), {frames} - 1)).then(srspmReady); }}
else {{ srspmReady(); }}
"""


def _ring(points):
    closed = np.vstack([points, points[:1]])
    return closed[:, 0], closed[:, 1], closed[:, 2]


def _moving(f, i, go):
    """The traces that change in frame ``i``: travelled path, legs, base ring, platform ring."""
    chain = [c[i] for c in f.chain]
    upto = f.path[:f.sample_of_frame[i] + 1]
    traces = [go.Scatter3d(x=upto[:, 0], y=upto[:, 1], z=upto[:, 2])]
    for leg in range(f.legs):
        pts = np.array([p[leg] for p in chain])
        traces.append(go.Scatter3d(x=pts[:, 0], y=pts[:, 1], z=pts[:, 2]))
    for points in (chain[0], chain[-1]):
        x, y, z = _ring(points)
        traces.append(go.Scatter3d(x=x, y=y, z=z))
    return traces


def viewer_figure(result, model=None, *, speed=1.0, max_frames=VIEWER_MAX_FRAMES, frames=None):
    """``(figure, frames)``: the plotly Figure of :func:`write_viewer` (frames, slider, play/pause) and its
    :class:`~srspm_ctrl.viz.frames.Frames`."""
    try:
        import plotly.graph_objects as go
    except ImportError:  # pragma: no cover - plotly is a dependency
        raise InputError("the viewer needs plotly (pip install plotly)", argument="viewer") from None
    f = frames or motion_frames(result, model, speed=speed, fps=DEFAULT_FPS, max_frames=max_frames)
    first = _moving(f, 0, go)
    data = []
    if f.reference is not None:
        data.append(go.Scatter3d(x=f.reference[:, 0], y=f.reference[:, 1], z=f.reference[:, 2], mode="lines",
                                 line={"color": "#1f77b4", "width": 2, "dash": "dot"}, name="reference"))
    else:
        data.append(go.Scatter3d(x=[], y=[], z=[], mode="lines", name="reference", showlegend=False))
    styles = ([{"mode": "lines", "line": {"color": "#d62728", "width": 3}, "name": "travelled"}]
              + [{"mode": "lines+markers", "line": {"color": "#404040", "width": 6},
                  "marker": {"size": 3, "color": "#404040"}, "name": f"leg {i + 1}", "showlegend": i == 0,
                  "legendgroup": "legs"} for i in range(f.legs)]
              + [{"mode": "lines", "line": {"color": "#7f7f7f", "width": 7}, "name": f.names[0]},
                 {"mode": "lines", "line": {"color": "#ff7f0e", "width": 7}, "name": f.names[-1]}])
    for trace, style in zip(first, styles):
        trace.update(**style)
        data.append(trace)
    moving = list(range(1, len(data)))
    frame_objects = [go.Frame(data=_moving(f, i, go), traces=moving, name=str(i),
                              layout={"annotations": [_annotation(f.label[i])]}) for i in range(len(f.t))]
    lo, hi = f.bounds()
    duration_ms = 1000.0 / f.fps
    fig = go.Figure(data=data, frames=frame_objects)
    fig.update_layout(
        title={"text": f.title, "x": 0.5},
        scene={"xaxis": {"range": [lo[0], hi[0]], "title": "x [m]"},
               "yaxis": {"range": [lo[1], hi[1]], "title": "y [m]"},
               "zaxis": {"range": [lo[2], hi[2]], "title": "z [m]"}, "aspectmode": "cube",
               "camera": {"eye": {"x": 1.5, "y": -1.5, "z": 0.9}}},
        annotations=[_annotation(f.label[0])],
        margin={"l": 0, "r": 0, "t": 40, "b": 0},
        legend={"x": 0.01, "y": 0.98},
        updatemenus=[{"type": "buttons", "direction": "left", "x": 0.02, "y": 0.06, "xanchor": "left",
                      "buttons": [
                          {"label": "play", "method": "animate",
                           "args": [None, {"frame": {"duration": duration_ms, "redraw": True}, "fromcurrent": True,
                                           "transition": {"duration": 0}}]},
                          {"label": "pause", "method": "animate",
                           "args": [[None], {"frame": {"duration": 0, "redraw": False}, "mode": "immediate",
                                             "transition": {"duration": 0}}]}]}],
        sliders=[{"active": 0, "x": 0.15, "len": 0.83, "y": 0.06, "currentvalue": {"prefix": "t = ", "suffix": " s"},
                  "steps": [{"label": f"{t:.3f}", "method": "animate",
                             "args": [[str(i)], {"mode": "immediate", "frame": {"duration": 0, "redraw": True},
                                                 "transition": {"duration": 0}}]} for i, t in enumerate(f.t)]}],
    )
    return fig, f


def _annotation(text):
    return {"text": text, "x": 0.01, "y": 0.13, "xref": "paper", "yref": "paper", "showarrow": False,
            "font": {"family": "monospace", "size": 12}, "xanchor": "left"}


def write_viewer(result, folder, model=None, *, speed=1.0, max_frames=VIEWER_MAX_FRAMES):
    """Write ``viewer.html`` of a run into ``folder`` (self-contained: plotly's JavaScript inside); returns its path.

    Raises
    ------
    OutputError
        The file cannot be written.
    """
    fig, f = viewer_figure(result, model, speed=speed, max_frames=max_frames)
    div = "srspm-viewer"
    html = fig.to_html(include_plotlyjs=True, full_html=True, div_id=div, auto_play=False,
                       config={"displaylogo": False, "responsive": True},
                       post_script=_INTERFACE.format(div=div, legs=f.legs, frames=len(f.t)))
    html = html.replace("<head>", "<head><meta charset=\"utf-8\"><title>" + _escape(f.title) + "</title>" + _ERRORS, 1)
    path = Path(folder) / "viewer.html"
    tmp = path.with_name(".viewer.html.writing")
    try:
        tmp.write_text(html, encoding="utf-8")
        tmp.replace(path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise OutputError(f"cannot write the viewer: {exc.strerror or exc}", path=path) from None
    return path


def _escape(text):
    return json.dumps(str(text))[1:-1].replace("<", "&lt;").replace(">", "&gt;")
