"""Compiled code: CasADi's C code generator, the system C compiler, and a disk cache.

:func:`compile_functions` turns ``casadi.Function`` objects (SX or MX) into functions of a
shared library loaded with ``casadi.external``. The library is cached on disk under a key
that hashes the generated C source (which holds every model parameter as a constant), the
model spec digest, the compiler and its flags, the CPU model and the CasADi version, so a second run
starts without compiling and any change to the model or the code builds a new library.

Without a C compiler the functions are returned as they are (CasADi's virtual machine)
with a one-line warning. Settings come from :class:`CodegenOptions`; the environment
variables ``SRSPM_CTRL_CODEGEN`` (``auto``, ``on``, ``off``), ``SRSPM_CTRL_CC`` (compiler),
``SRSPM_CTRL_CFLAGS`` and ``SRSPM_CTRL_CACHE`` (cache folder) set the defaults.
"""

import hashlib
import os
import shutil
import subprocess
import tempfile
import time
import warnings
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import casadi as ca

from .errors import SrspmError

__all__ = [
    "CodegenOptions",
    "CompiledFunctions",
    "CompilerWarning",
    "compile_functions",
    "find_compiler",
    "cache_dir",
    "export_c",
    "default_options",
    "buffered",
]

MODES = ("auto", "on", "off")
# -march=native: the cache key holds the CPU model; -fno-math-errno only stops libm setting errno
DEFAULT_FLAGS = ("-O3", "-march=native", "-fno-math-errno")


class CompilerWarning(RuntimeWarning):
    """No C compiler was found (or it failed) and the virtual machine is used instead."""


def _env_flags():
    flags = os.environ.get("SRSPM_CTRL_CFLAGS")
    return tuple(flags.split()) if flags else DEFAULT_FLAGS


@dataclass(frozen=True)
class CodegenOptions:
    """How to compile.

    Attributes
    ----------
    mode : {"auto", "on", "off"}
        ``auto`` compiles when a C compiler is found and otherwise falls back to the
        virtual machine with a warning; ``on`` makes a missing compiler an error; ``off``
        never compiles.
    flags : tuple of str
        Compiler flags (default :data:`DEFAULT_FLAGS`: ``-O3 -march=native -fno-math-errno``;
        none of them changes a result: no fast-math).
    compiler : str or None
        Compiler command; default ``$SRSPM_CTRL_CC``, ``$CC``, then ``cc``, ``gcc``, ``clang``.
    cache : str or Path or None
        Cache folder; default :func:`cache_dir`.
    """

    mode: str = field(default_factory=lambda: os.environ.get("SRSPM_CTRL_CODEGEN", "auto"))
    flags: tuple = field(default_factory=_env_flags)
    compiler: str = None
    cache: str = None

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f"codegen mode must be one of {MODES}, got {self.mode!r}")
        object.__setattr__(self, "flags", tuple(self.flags))


def default_options():
    """Options from the environment (read at each call, so tests can change it)."""
    return CodegenOptions()


def find_compiler(preferred=None):
    """Path of a C compiler, or None.

    Parameters
    ----------
    preferred : str, optional
        A command to try first.
    """
    candidates = [preferred, os.environ.get("SRSPM_CTRL_CC"), os.environ.get("CC"), "cc", "gcc", "clang"]
    for cmd in candidates:
        if cmd:
            path = shutil.which(cmd)
            if path:
                return path
    return None


@lru_cache(maxsize=None)
def _compiler_identity(path):
    try:
        out = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=30)
        return out.stdout.splitlines()[0] if out.stdout else path
    except (OSError, subprocess.SubprocessError):
        return path


@lru_cache(maxsize=None)
def _cpu_identity():
    import platform

    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return platform.machine() + " " + line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.machine() + " " + platform.processor()


def cache_dir(options=None):
    """Folder of compiled libraries: ``options.cache``, ``$SRSPM_CTRL_CACHE``, or the user cache."""
    if options is not None and options.cache:
        return Path(options.cache)
    if os.environ.get("SRSPM_CTRL_CACHE"):
        return Path(os.environ["SRSPM_CTRL_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "srspm_ctrl"


@dataclass
class CompiledFunctions:
    """Functions from :func:`compile_functions`, by name, and how they were obtained.

    Attributes
    ----------
    functions : dict of str -> casadi.Function
    compiled : bool
        False when the virtual machine is used (no compiler, or mode ``off``).
    cached : bool
        True when the library was loaded from the cache without compiling.
    library : Path or None
    compile_s : float
        Time spent compiling [s] (0 when cached).
    key : str
    """

    functions: dict
    compiled: bool
    cached: bool = False
    library: Path = None
    compile_s: float = 0.0
    key: str = ""

    def __getitem__(self, name):
        return self.functions[name]


_WARNED = set()
_LOADED = {}


def _warn_once(message):
    if message not in _WARNED:
        _WARNED.add(message)
        warnings.warn(message, CompilerWarning, stacklevel=3)


def _source(functions, name):
    gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    for fn in functions:
        gen.add(fn)
    return gen.dump()


def compile_functions(functions, name, options=None, spec_digest=""):
    """Compile Functions to one shared library (cached) and load them with ``casadi.external``.

    Parameters
    ----------
    functions : sequence of casadi.Function
        Distinct names; SX or MX (MX calls to other Functions are generated too).
    name : str
        Library stem, e.g. ``"srspm_freefall"``.
    options : CodegenOptions, optional
        Default :func:`default_options`.
    spec_digest : str
        Digest of the model spec, part of the cache key.

    Returns
    -------
    CompiledFunctions

    Raises
    ------
    SrspmError
        Mode ``on`` and no compiler, or the compiler failed in mode ``on``.
    """
    options = options or default_options()
    functions = list(functions)
    vm = CompiledFunctions({fn.name(): fn for fn in functions}, compiled=False)
    if options.mode == "off":
        return vm
    compiler = find_compiler(options.compiler)
    if compiler is None:
        if options.mode == "on":
            raise SrspmError("codegen mode 'on' but no C compiler found (set SRSPM_CTRL_CC or CC)")
        _warn_once("srspm_ctrl: no C compiler found; using CasADi's virtual machine (slower)")
        return vm
    source = _source(functions, name)
    digest = hashlib.sha256()
    for part in (source, spec_digest, " ".join(options.flags), _compiler_identity(compiler), _cpu_identity(),
                 ca.__version__):
        digest.update(part.encode())
        digest.update(b"\0")
    key = digest.hexdigest()[:20]
    folder = cache_dir(options)
    library = folder / f"{name}_{key}.so"
    cached, compile_s = library.exists(), 0.0
    if not cached:
        try:
            compile_s = _build(compiler, options.flags, source, name, library)
        except SrspmError as exc:
            if options.mode == "on":
                raise
            _warn_once(f"srspm_ctrl: compiling {name} failed ({exc}); using CasADi's virtual machine")
            return vm
    if library not in _LOADED:
        try:
            _LOADED[library] = {fn.name(): ca.external(fn.name(), str(library)) for fn in functions}
        except RuntimeError as exc:
            if options.mode == "on":
                raise SrspmError(f"cannot load {library}: {exc}") from None
            _warn_once(f"srspm_ctrl: loading {library.name} failed; using CasADi's virtual machine")
            return vm
    return CompiledFunctions(dict(_LOADED[library]), compiled=True, cached=cached, library=library,
                             compile_s=compile_s, key=key)


_BUFFERED = {}


def buffered(function, name=None, spec_digest=""):
    """``function`` compiled (when a compiler is found) and wrapped for buffered calls, built once per Function.

    Sparse outputs are densified first. The result's output buffers are shared by every
    caller of the same Function: copy what you keep.

    Parameters
    ----------
    function : casadi.Function
        An SX Function.
    name : str, optional
        Library stem (default the Function's name).
    spec_digest : str
        Part of the cache key (the model the Function belongs to).

    Returns
    -------
    BufferedFunction
    """
    from .casadi_tools import BufferedFunction

    key = id(function)
    if key not in _BUFFERED:
        ins = function.sx_in()
        dense = ca.Function(function.name(), ins, [ca.densify(o) for o in function.call(ins)], function.name_in(),
                            function.name_out())
        lib = compile_functions([dense], name or function.name(), spec_digest=spec_digest)
        _BUFFERED[key] = (function, BufferedFunction(lib[function.name()]))  # holds function: its id stays unique
    return _BUFFERED[key][1]


def _build(compiler, flags, source, name, library):
    """Compile ``source`` into ``library`` atomically; returns the compile time [s]."""
    start = time.perf_counter()
    try:
        library.parent.mkdir(parents=True, exist_ok=True)
        return _build_in(compiler, flags, source, name, library, start)
    except OSError as exc:
        raise SrspmError(f"cannot write the compile cache {library.parent}: {exc}") from None


def _build_in(compiler, flags, source, name, library, start):
    with tempfile.TemporaryDirectory(dir=library.parent) as tmp:
        c_file = Path(tmp) / f"{name}.c"
        c_file.write_text(source)
        out = Path(tmp) / library.name
        cmd = [compiler, *flags, "-shared", "-fPIC", str(c_file), "-o", str(out), "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise SrspmError(f"{' '.join(cmd)} exited with {proc.returncode}: {proc.stderr.strip()[:500]}")
        os.replace(out, library)  # atomic: a concurrent run sees the whole library or none
    return time.perf_counter() - start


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
    casadi_real x0[6] = {{{x0_c}}};
    casadi_real zero[6] = {{0}}, kp[6], kd[6], q_e[{n_q}], theta[6], x_guess[6], tau[6], x[6];
    casadi_real residual, iterations, tau_id[6];
    for (int i = 0; i < 6; ++i) {{ kp[i] = {kp}; kd[i] = {kd}; x_guess[i] = x0[i] + 1e-3; }}

    const casadi_real *ik_arg[] = {{x0}};
    casadi_real *ik_res[] = {{q_e}};
    EVAL({prefix}inverse_kinematics, ik_arg, ik_res);
    for (int i = 0; i < 6; ++i) theta[i] = q_e[{act0} + i];

    const casadi_real *up_arg[] = {{x0, zero, zero, kp, kd, theta, zero, x_guess}};
    casadi_real *up_res[] = {{tau, x, &residual, &iterations}};
    EVAL({prefix}update, up_arg, up_res);

    const casadi_real *id_arg[] = {{x0, zero, zero}};
    casadi_real *id_res[] = {{tau_id}};
    EVAL({prefix}inverse_dynamics, id_arg, id_res);

    printf("FK: %g Newton steps, residual %.3e\n", iterations, residual);
    for (int i = 0; i < 6; ++i) printf("tau[%d] = %.12g  (inverse dynamics %.12g) {unit}\n", i, tau[i], tau_id[i]);
    return 0;
}}
"""


def export_model_c(model, out_dir, space="actuator", fk_tol=1e-12, fk_steps=8, x0=None, gains=(2000.0, None)):
    """Standalone C for a model's controller and dynamics, with a small example program.

    Writes ``srspm_<model>.c`` / ``.h`` holding ``srspm_update`` (FK + computed-torque law,
    reference and gains as inputs, see :func:`~srspm_ctrl.control.embedded_update`),
    ``srspm_forward_dynamics``, ``srspm_inverse_dynamics``, ``srspm_inverse_kinematics`` and
    ``srspm_energy`` (task space, SI units), plus ``example.c`` and ``README.md``.

    Returns
    -------
    list of Path
    """
    import numpy as np

    from .control import embedded_update

    out = Path(out_dir)
    prefix = "srspm_"
    stem = f"srspm_{model.spec.name}"
    fns = [embedded_update(model, space, fk_tol, fk_steps)]
    for name in ("forward_dynamics", "inverse_dynamics", "inverse_kinematics", "energy"):
        fn = model.task_functions[name]
        args = fn.sx_in()
        fns.append(ca.Function(prefix + name, args, fn.call(args), fn.name_in(), fn.name_out()))
    c_file, h_file = export_c(fns, out, stem)
    if x0 is None:
        x0 = np.array([0.0, 0.0, 1.1 if model.spec.mechanism == "ups" else 0.3, 0.0, 0.0, 0.0])
    kp = float(gains[0])
    kd = float(gains[1]) if gains[1] is not None else 2 * float(np.sqrt(kp))
    example = out / "example.c"
    example.write_text(_EXAMPLE_C.format(
        model=model.spec.name, stem=stem, prefix=prefix, x0=list(map(float, x0)),
        x0_c=", ".join(repr(float(v)) for v in x0), n_q=model.system.n, act0=int(model.mechanism.actuators[0]),
        kp=repr(kp), kd=repr(kd), unit=model.mechanism.actuator_unit))
    readme = out / "README.md"
    readme.write_text(
        f"# Generated C for model `{model.spec.name}` ({space}-space computed torque)\n\n"
        f"Generated by srspm_ctrl with CasADi {ca.__version__}. Functions (CasADi calling convention,\n"
        f"see `{stem}.h`; work sizes from each `*_work`):\n\n"
        + "".join(f"- `{fn.name()}({', '.join(fn.name_in())}) -> ({', '.join(fn.name_out())})`\n" for fn in fns)
        + f"\nBuild and run the example: `cc -O2 example.c {stem}.c -o example -lm && ./example`\n\n"
        "Units: metres, Gibbs vectors, seconds; efforts in N (prismatic) or N m (revolute).\n"
        f"`srspm_update` takes at most {fk_steps} Newton steps; `residual > {fk_tol:g}` means the FK did not\n"
        "converge and the efforts must not be applied.\n")
    return [c_file, h_file, example, readme]
