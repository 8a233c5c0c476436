"""A streamed reference: the controller's reference read from a preview window of samples instead of generated.

A motion-cueing or CNC front end does not hand a controller a closed-form trajectory: it streams, every period,
the poses it wants next, with their rates and accelerations. :func:`streamed_reference` wraps a trajectory so
that a controller set up on it evaluates its reference through one C function, ``NAME_reference_at(t)``, which
interpolates a window of samples:

* sample ``j`` (``j = 0 .. samples - 1``) is the reference at ``t0 + j * spacing``: the pose (n_task), its
  rate and its acceleration, ``3 n_task`` numbers, samples one after another;
* between samples, the quintic Hermite polynomial through both samples' poses, rates and accelerations (exact
  for polynomials of degree five; on a grid point, the sample itself);
* before ``t0``, the first sample; past the last sample, its Taylor polynomial (constant acceleration).

In an export (:func:`~srspm_ctrl.deploy.library.export_library`) the window is the library's static array and
``NAME_step`` takes it as its ``reference_preview`` argument (``t0`` is the step's ``t``). In Python, the same C
(compiled into a small library once, in the cache) stands in, so that the controller builds as usual: its
window is filled with the wrapped trajectory's samples (:meth:`StreamedReference.fill`), and it records the
furthest look-ahead the controller asks for (:meth:`StreamedReference.lookahead`), which sizes the window.
"""

import ctypes
import hashlib
import subprocess
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..build.codegen import cache_dir, find_compiler
from ..errors import SrspmError
from ..trajectories.base import Trajectory

__all__ = ["StreamedReference", "streamed_reference", "preview_c", "PREVIEW_FIELDS", "PROBE_SAMPLES"]

PREVIEW_FIELDS = ("pose", "rate", "acceleration")
"""What each sample holds, in this order (n_task numbers each)."""

PROBE_SAMPLES = 4096
"""The Python stand-in's window [samples]: longer than any controller's look-ahead is expected to be (its
samples only supply values; the look-ahead is recorded whatever it is)."""

_PREVIEW_C = r"""
/* ---- the streamed reference: the preview window and its interpolation ---- */
#define {upper}_PV_N {n_task}
#define {upper}_PV_STRIDE (3 * {n_task})
#define {upper}_PV_CAPACITY {capacity}
static casadi_real {name}_pv_window[{upper}_PV_CAPACITY * {upper}_PV_STRIDE];
static casadi_real {name}_pv_t0, {name}_pv_ahead;
static const casadi_real {name}_pv_spacing = {spacing};
static int {name}_pv_count;

/* the reference (pose, rate, acceleration) at arg[0][0] from the window's samples: quintic Hermite between
 * two samples, the first sample before the window, the last sample's Taylor polynomial past it */
int {name}_reference_at(const casadi_real **arg, casadi_real **res, casadi_int *iw, casadi_real *w, int mem) {{
    const casadi_real h = {name}_pv_spacing, offset = arg[0][0] - {name}_pv_t0;
    casadi_real u = offset / h, s, s2, s3, s4, s5, d, dp, e0, e1, e2, e3, e4, e5, f0, f1, f2, f3, f4;
    casadi_real g0, g1, g2, g3, g4;
    const casadi_real *p0, *p1;
    int i, j;
    (void)iw; (void)w; (void)mem;
    if (offset > {name}_pv_ahead) {name}_pv_ahead = offset;
    if ({name}_pv_count < 1) return 1;
    if (u >= (casadi_real)({name}_pv_count - 1)) {{
        p0 = {name}_pv_window + ({name}_pv_count - 1) * {upper}_PV_STRIDE;
        d = offset - (casadi_real)({name}_pv_count - 1) * h;
        for (i = 0; i < {upper}_PV_N; ++i) {{
            const casadi_real v = p0[{upper}_PV_N + i], a = p0[2 * {upper}_PV_N + i];
            if (res[0]) res[0][i] = p0[i] + d * (v + (casadi_real)0.5 * d * a);
            if (res[1]) res[1][i] = v + d * a;
            if (res[2]) res[2][i] = a;
        }}
        return 0;
    }}
    if (u < 0) u = 0;
    j = (int)u;
    s = u - (casadi_real)j;
    s2 = s * s; s3 = s2 * s; s4 = s3 * s; s5 = s4 * s;
    p0 = {name}_pv_window + j * {upper}_PV_STRIDE;
    p1 = p0 + {upper}_PV_STRIDE;
    /* the basis of p0 (its complement is p1's), h v0, h v1, h^2 a0, h^2 a1 and their first and second
     * derivatives in s */
    e0 = 1 - 10 * s3 + 15 * s4 - 6 * s5;  f0 = -30 * s2 + 60 * s3 - 30 * s4;  g0 = -60 * s + 180 * s2 - 120 * s3;
    e1 = s - 6 * s3 + 8 * s4 - 3 * s5;    f1 = 1 - 18 * s2 + 32 * s3 - 15 * s4;  g1 = -36 * s + 96 * s2 - 60 * s3;
    e2 = -4 * s3 + 7 * s4 - 3 * s5;       f2 = -12 * s2 + 28 * s3 - 15 * s4;     g2 = -24 * s + 84 * s2 - 60 * s3;
    e3 = (s2 - 3 * s3 + 3 * s4 - s5) / 2; f3 = s - (casadi_real)4.5 * s2 + 6 * s3 - (casadi_real)2.5 * s4;
    g3 = 1 - 9 * s + 18 * s2 - 10 * s3;
    e4 = (s3 - 2 * s4 + s5) / 2;          f4 = (casadi_real)1.5 * s2 - 4 * s3 + (casadi_real)2.5 * s4;
    g4 = 3 * s - 12 * s2 + 10 * s3;
    e5 = 1 - e0;
    for (i = 0; i < {upper}_PV_N; ++i) {{
        const casadi_real v0 = p0[{upper}_PV_N + i], v1 = p1[{upper}_PV_N + i];
        const casadi_real a0 = p0[2 * {upper}_PV_N + i], a1 = p1[2 * {upper}_PV_N + i];
        dp = p0[i] - p1[i];
        if (res[0]) res[0][i] = e0 * p0[i] + e5 * p1[i] + h * (e1 * v0 + e2 * v1) + h * h * (e3 * a0 + e4 * a1);
        if (res[1]) res[1][i] = f0 * dp / h + f1 * v0 + f2 * v1 + h * (f3 * a0 + f4 * a1);
        if (res[2]) res[2][i] = g0 * dp / (h * h) + (g1 * v0 + g2 * v1) / h + g3 * a0 + g4 * a1;
    }}
    return 0;
}}

/* a new window: samples at t0 + j * spacing, j < count (count at most the capacity) */
static void {name}_take_preview(casadi_real t0, const casadi_real *preview, int count) {{
    int i;
    {name}_pv_t0 = t0;
    {name}_pv_count = count;
    for (i = 0; i < count * {upper}_PV_STRIDE; ++i) {name}_pv_window[i] = preview[i];
}}
"""

_STANDIN_C = r"""/* srspm_ctrl: the Python stand-in of a streamed reference (the export's interpolation, in double) */
typedef double casadi_real;
typedef long long int casadi_int;
{body}
static const casadi_int {name}_sparsity[] = {{{n_task}, 1, 0, {n_task}, {rows}}};
static const casadi_int {name}_scalar[] = {{1, 1, 0, 1, 0}};
casadi_int {name}_reference_at_n_in(void) {{ return 1; }}
casadi_int {name}_reference_at_n_out(void) {{ return 3; }}
const casadi_int *{name}_reference_at_sparsity_in(casadi_int i) {{ (void)i; return {name}_scalar; }}
const casadi_int *{name}_reference_at_sparsity_out(casadi_int i) {{ (void)i; return {name}_sparsity; }}
void {name}_standin_fill(double t0, const double *preview, int count) {{ {name}_take_preview(t0, preview, count); }}
double {name}_standin_ahead(void) {{ return {name}_pv_ahead; }}
void {name}_standin_reset_ahead(void) {{ {name}_pv_ahead = -1e300; }}
"""


def preview_c(name, n_task, spacing, capacity):
    """The C of the preview window and of ``NAME_reference_at`` (for a file that defines ``casadi_real``).

    The window holds ``capacity`` samples, at least two (interpolation reads a sample's successor; with one
    sample it is never reached, but a compiler's bounds analysis cannot know that)."""
    return _PREVIEW_C.format(name=name, upper=name.upper(), n_task=n_task, capacity=max(int(capacity), 2),
                             spacing=repr(float(spacing)))


@dataclass(frozen=True)
class StreamedReference(Trajectory):
    """A trajectory whose ``function`` reads a preview window (``NAME_reference_at``), for exports.

    Called or sampled from Python, it gives the wrapped trajectory's values (``source``), so a controller's
    initial memory is as with that trajectory; its ``function`` is the window's interpolation.

    Attributes
    ----------
    source : Trajectory
        What the window is filled from in Python (and what the export's harness streams).
    prefix : str
        The C prefix (``prefix_reference_at``).
    spacing : float
        Time between samples [s].
    """

    source: Trajectory = None
    prefix: str = ""
    spacing: float = 1e-3
    library: object = field(default=None, compare=False, repr=False)

    def __call__(self, t):
        return self.source(t)

    def sample(self, times):
        return self.source.sample(times)

    def fill(self, t0=0.0, samples=PROBE_SAMPLES):
        """Fill the stand-in's window with ``source`` at ``t0 + j * spacing`` and reset the recorded look-ahead."""
        times = t0 + self.spacing * np.arange(samples)
        window = np.ascontiguousarray(np.hstack(self.source.sample(times)), dtype=float)  # (samples, 3 n_task)
        self.library[f"{self.prefix}_standin_fill"](ctypes.c_double(t0), window.ctypes.data_as(
            ctypes.POINTER(ctypes.c_double)), ctypes.c_int(samples))
        self.reset_lookahead()

    def reset_lookahead(self):
        """Forget the times asked so far (:meth:`lookahead` then records from here)."""
        self.library[f"{self.prefix}_standin_reset_ahead"]()

    def lookahead(self):
        """The furthest time after ``t0`` [s] the reference was asked for since the last :meth:`fill`."""
        return float(self.library[f"{self.prefix}_standin_ahead"]())


def streamed_reference(trajectory, prefix, n_task, spacing, compiler=None):
    """``trajectory`` behind a preview window of samples ``spacing`` [s] apart (:class:`StreamedReference`).

    Raises
    ------
    SrspmError
        No C compiler (the stand-in is C), or its build failed.
    """
    body = preview_c(prefix, n_task, spacing, PROBE_SAMPLES)
    source = _STANDIN_C.format(name=prefix, n_task=n_task, rows=", ".join(str(i) for i in range(n_task)),
                               body=body)
    cc = find_compiler(compiler)
    if cc is None:
        raise SrspmError("streaming the reference builds its interpolation as C: no C compiler was found (set CC)")
    folder = cache_dir() / "preview"
    folder.mkdir(parents=True, exist_ok=True)
    digest = hashlib.sha256(source.encode()).hexdigest()[:16]
    path = folder / f"{prefix}_{digest}.so"
    if not path.is_file():
        c_path = path.with_suffix(".c")
        c_path.write_text(source)
        partial = path.with_suffix(f".so.{digest}.part")
        build = subprocess.run([cc, "-O2", "-fPIC", "-shared", str(c_path), "-o", str(partial)], capture_output=True,
                               text=True)
        if build.returncode != 0:
            raise SrspmError(f"the streamed reference's stand-in did not build: {build.stderr.strip()[:300]}")
        partial.replace(path)
    function = ca.external(f"{prefix}_reference_at", str(path))
    library = ctypes.CDLL(str(path))
    handles = {f"{prefix}_{what}": getattr(library, f"{prefix}_{what}")
               for what in ("standin_fill", "standin_ahead", "standin_reset_ahead")}
    handles[f"{prefix}_standin_ahead"].restype = ctypes.c_double
    reference = StreamedReference(name=f"{trajectory.name} (streamed)", function=function,
                                  duration=trajectory.duration, extends=True, info=trajectory.info,
                                  source=trajectory, prefix=prefix, spacing=float(spacing), library=handles)
    reference.fill()
    return reference
