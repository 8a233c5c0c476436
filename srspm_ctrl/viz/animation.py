"""An animation of a run: the mechanism moving, the reference and the path so far, time and error (matplotlib).

MP4 (H.264) when ``imageio-ffmpeg`` is installed (``pip install "srspm_ctrl[animate]"``: it ships its
own ffmpeg), an animated GIF otherwise (Pillow, which matplotlib already needs). Playback is real
time by default; long runs are capped at a number of frames and played faster (the title says so).
"""

from pathlib import Path

import numpy as np

from ..errors import InputError, OutputError, short
from .frames import DEFAULT_FPS, DEFAULT_MAX_FRAMES, motion_frames

__all__ = ["animation", "write_animation", "video_encoder", "notebook_animation", "FORMATS"]

FORMATS = ("auto", "mp4", "gif")


def video_encoder():
    """The ffmpeg executable of ``imageio-ffmpeg``, or None when it is not installed."""
    try:
        import imageio_ffmpeg
    except ImportError:
        return None
    try:
        return imageio_ffmpeg.get_ffmpeg_exe()
    except RuntimeError:
        return None


def animation(result, model=None, *, speed=1.0, fps=DEFAULT_FPS, max_frames=DEFAULT_MAX_FRAMES, frames=None):
    """A matplotlib ``FuncAnimation`` of a run (for notebooks: ``HTML(anim.to_jshtml())``).

    Parameters
    ----------
    result : SimulationResult
    model : Model, optional
        Default: the result's plant.
    speed, fps, max_frames
        See :func:`~srspm_ctrl.viz.frames.motion_frames`.
    frames : Frames, optional
        Precomputed frames.

    Returns
    -------
    matplotlib.animation.FuncAnimation
        Its figure is ``anim._fig``; close it when done.
    """
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation

    f = frames or motion_frames(result, model, speed=speed, fps=fps, max_frames=max_frames)
    fig = plt.figure(figsize=(6.4, 6.0), dpi=100)
    ax = fig.add_subplot(projection="3d")
    lo, hi = f.bounds()
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.view_init(elev=22, azim=-60)
    if f.reference is not None:
        ax.plot(*f.reference.T, ":", color="C0", lw=1.2, label="reference")
    travelled, = ax.plot([], [], [], "-", color="C3", lw=1.2, label="travelled")
    legs = [ax.plot([], [], [], "-o", color="0.25", lw=2.0, ms=3)[0] for _ in range(f.legs)]
    base, = ax.plot([], [], [], "-", color="0.45", lw=2.5)
    platform, = ax.plot([], [], [], "-", color="C1", lw=2.5)
    text = ax.text2D(0.02, 0.95, "", transform=ax.transAxes, fontsize=9, family="monospace")
    ax.set_title(f.title, fontsize=10)
    if f.reference is not None:
        ax.legend(loc="upper right", fontsize=8)

    def ring(points):
        closed = np.vstack([points, points[:1]])
        return closed[:, 0], closed[:, 1], closed[:, 2]

    def draw(i):
        chain = [c[i] for c in f.chain]
        for leg, line in enumerate(legs):
            pts = np.array([p[leg] for p in chain])
            line.set_data_3d(pts[:, 0], pts[:, 1], pts[:, 2])
        base.set_data_3d(*ring(chain[0]))
        platform.set_data_3d(*ring(chain[-1]))
        upto = f.path[:f.sample_of_frame[i] + 1]
        travelled.set_data_3d(upto[:, 0], upto[:, 1], upto[:, 2])
        text.set_text(f.label[i])
        return [*legs, base, platform, travelled, text]

    anim = FuncAnimation(fig, draw, frames=len(f.t), interval=1000.0 / f.fps, blit=False)
    anim.frames_info = f
    return anim


def write_animation(result, folder, model=None, *, speed=1.0, fps=DEFAULT_FPS, max_frames=DEFAULT_MAX_FRAMES,
                    fmt="auto"):
    """Write ``animation.mp4`` (or ``animation.gif``) of a run into ``folder``; returns its path.

    Parameters
    ----------
    fmt : {"auto", "mp4", "gif"}
        ``auto``: MP4 when imageio-ffmpeg is installed, else GIF; ``mp4`` without it is refused.

    Raises
    ------
    InputError
        ``fmt`` unknown, or ``mp4`` asked for without an encoder.
    OutputError
        The file cannot be written.
    """
    if fmt not in FORMATS:
        raise InputError(f"expected one of {list(FORMATS)}, got {short(fmt)}", argument="format")
    encoder = video_encoder()
    if fmt == "mp4" and encoder is None:
        raise InputError("MP4 needs an encoder: pip install imageio-ffmpeg (or srspm_ctrl[animate]); GIF works "
                         "without", argument="format")
    use_mp4 = fmt == "mp4" or (fmt == "auto" and encoder is not None)
    import matplotlib
    import matplotlib.pyplot as plt
    from matplotlib.animation import FFMpegWriter, PillowWriter

    anim = animation(result, model, speed=speed, fps=fps, max_frames=max_frames)
    f = anim.frames_info
    path = Path(folder) / ("animation.mp4" if use_mp4 else "animation.gif")
    tmp = path.with_name(f".{path.stem}.writing{path.suffix}")
    try:
        if use_mp4:
            matplotlib.rcParams["animation.ffmpeg_path"] = encoder
            writer = FFMpegWriter(fps=f.fps, codec="libx264", bitrate=-1,
                                  extra_args=["-pix_fmt", "yuv420p", "-preset", "veryfast"])
        else:
            writer = PillowWriter(fps=min(f.fps, 50.0))
        anim.save(str(tmp), writer=writer, dpi=100)
        tmp.replace(path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise OutputError(f"cannot write the animation: {exc.strerror or exc}", path=path) from None
    finally:
        plt.close(anim._fig)
    return path


def notebook_animation(result, model=None, *, speed=1.0, max_frames=120):
    """The animation for a notebook cell: an HTML5 video (MP4, small) with imageio-ffmpeg, else JavaScript frames.

    Returns
    -------
    IPython.display.HTML
    """
    import matplotlib
    import matplotlib.pyplot as plt
    from IPython.display import HTML

    anim = animation(result, model, speed=speed, max_frames=max_frames)
    try:
        encoder = video_encoder()
        if encoder is not None:
            matplotlib.rcParams["animation.ffmpeg_path"] = encoder
            return HTML(anim.to_html5_video())
        return HTML(anim.to_jshtml(default_mode="once"))
    finally:
        plt.close(anim._fig)
