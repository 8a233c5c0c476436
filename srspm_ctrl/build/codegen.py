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

import contextlib
import hashlib
import os
import shutil
import subprocess
import tempfile
import threading
import time
import warnings
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import casadi as ca

from ..core.casadi_tools import BufferedFunction
from ..notices import long_step
from ..errors import SrspmError

__all__ = [
    "build_seconds",
    "CodegenOptions",
    "CompiledFunctions",
    "CompilerWarning",
    "compile_functions",
    "Recipe",
    "find_compiler",
    "cache_dir",
    "default_options",
    "buffered",
    "selection_key",
    "solver_flags",
    "embeddable_solvers",
    "tuned_kernels",
    "KERNELS",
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
        Compiler flags (default ``DEFAULT_FLAGS``: ``-O3 -march=native -fno-math-errno``;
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


def selection_key(options=None):
    """What decides whether a Function runs compiled: the mode, the compiler found, the flags and the cache.

    Process-wide caches of built loops are keyed on it, so a run with the compiler switched off
    (or patched away in a test) never leaves a virtual-machine loop behind for later runs that
    have a compiler.
    """
    options = options or default_options()
    compiler = None if options.mode == "off" else find_compiler(options.compiler)
    return (options.mode, compiler, options.flags, str(cache_dir(options)))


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


def _definition(functions, name):
    """What decides a library's code, as text: the Functions' CasADi serialization (their whole graphs),
    cheaper than generating the C to hash it (measured: 17 against 34 ms for a closed-loop chunk). A
    Function that cannot be serialized (a plugin without serialization) is keyed by its generated source."""
    try:
        return "\0".join([name, *(fn.serialize() for fn in functions)])
    except RuntimeError:
        return _source(functions, name)


# CasADi's dense matrix product as it generates it: the innermost loop runs over the product's inner dimension
# with a stride through x and a store into z at every step (z may alias, so it is not kept in a register)
_DENSE_PRODUCT = """  if (tr) {
    for (i=0; i<ncol_y; ++i) {
      for (j=0; j<ncol_x; ++j) {
        for (k=0; k<nrow_x; ++k) {
          z[j + i*ncol_x] += x[k + j*nrow_x] * y[k + i*nrow_x];
        }
      }
    }
  } else {
    for (i=0; i<ncol_y; ++i) {
      for (j=0; j<nrow_x; ++j) {
        for (k=0; k<ncol_x; ++k) {
          z[j + i*nrow_x] += x[j + k*nrow_x] * y[k + i*ncol_x];
        }
      }
    }
  }"""
# the same sums, each entry's terms added in the same order: transposed, the dot product in a local; plain, the
# columns of x added into z's column one after another (contiguous in both)
_DENSE_PRODUCT_CONTIGUOUS = """  if (tr) {
    for (i=0; i<ncol_y; ++i) {
      for (j=0; j<ncol_x; ++j) {
        casadi_real s = z[j + i*ncol_x];
        for (k=0; k<nrow_x; ++k) s += x[k + j*nrow_x] * y[k + i*nrow_x];
        z[j + i*ncol_x] = s;
      }
    }
  } else {
    for (i=0; i<ncol_y; ++i) {
      for (k=0; k<ncol_x; ++k) {
        casadi_real yk = y[k + i*ncol_x];
        casadi_real* zi = z + i*nrow_x;
        const casadi_real* xk = x + k*nrow_x;
        for (j=0; j<nrow_x; ++j) zi[j] += xk[j] * yk;
      }
    }
  }"""
KERNELS = "dense-product-contiguous-1"
"""What :func:`tuned_kernels` changes in generated C (part of the compile cache's key)."""


def tuned_kernels(source):
    """CasADi's generated C with its dense matrix product's loops reordered for contiguous access.

    Every entry of a product is the same sum, its terms added in the same order: the same bits, except that
    where the compiler fuses multiplications and additions (``-march=native`` with FMA) it may fuse the two
    loops differently, a difference of round-off. The MPC's update, whose condensing is mostly dense products of
    small blocks, takes about a sixth fewer instructions. Source without that kernel is returned unchanged.
    """
    return source.replace(_DENSE_PRODUCT, _DENSE_PRODUCT_CONTIGUOUS)


def _source(functions, name):
    gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    for fn in functions:
        gen.add(fn)
    return tuned_kernels(gen.dump())


@dataclass(frozen=True)
class Recipe:
    """Functions :func:`compile_functions` builds only when their library is not cached yet.

    Attributes
    ----------
    names : tuple of str
        The Functions' names (what the library exports).
    definition : str
        Text that decides the Functions' whole graphs, as their serialization would (for a Function
        made from another, that one's serialization and what is done to it): the cache key hashes it.
    build : callable
        ``build() -> list of casadi.Function`` with ``names``, called on a cache miss or without a compiler.
    """

    names: tuple
    definition: str
    build: object

    def functions(self):
        built = list(self.build())
        if tuple(fn.name() for fn in built) != tuple(self.names):
            raise ValueError(f"the recipe built {[fn.name() for fn in built]}, not {list(self.names)}")
        return built


_BUILD_CLOCK = {"seconds": 0.0}
_BUILD_CLOCK_LOCK = threading.Lock()
_BUILD_DEPTH = threading.local()  # calls of compile_functions in progress on this thread


def build_seconds():
    """Seconds this process has spent in :func:`compile_functions` (generating, compiling, loading), cumulative.

    A run reads it before and after its loop: what a library compiled on first use cost is then
    reported as build time, not as the loop's (``build_s`` and ``loop_s`` of the summaries).
    """
    return _BUILD_CLOCK["seconds"]


def compile_functions(functions, name, options=None, spec_digest=""):
    """Compile Functions to one shared library (cached) and load them with ``casadi.external``.

    The time it takes is added to :func:`build_seconds`.

    Parameters
    ----------
    functions : sequence of casadi.Function, or Recipe
        Distinct names; SX or MX (MX calls to other Functions are generated too). A :class:`Recipe`
        builds them only when the library is not cached (or no compiler is found).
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
    depth = getattr(_BUILD_DEPTH, "value", 0)
    _BUILD_DEPTH.value = depth + 1
    start = time.perf_counter()
    try:
        return _compile_functions(functions, name, options, spec_digest)
    finally:
        _BUILD_DEPTH.value = depth
        if not depth:  # a call from inside another is already counted by it
            with _BUILD_CLOCK_LOCK:
                _BUILD_CLOCK["seconds"] += time.perf_counter() - start


def _compile_functions(functions, name, options, spec_digest):
    options = options or default_options()
    recipe = functions if isinstance(functions, Recipe) else None
    built = {}

    def listed():  # the Functions themselves, built from a recipe on first need
        if "functions" not in built:
            built["functions"] = recipe.functions() if recipe is not None else list(functions)
        return built["functions"]

    def vm():
        return CompiledFunctions({fn.name(): fn for fn in listed()}, compiled=False)

    if options.mode == "off":
        return vm()
    compiler = find_compiler(options.compiler)
    if compiler is None:
        if options.mode == "on":
            raise SrspmError("codegen mode 'on' but no C compiler found (set SRSPM_CTRL_CC or CC)")
        _warn_once("srspm_ctrl: no C compiler found; using CasADi's virtual machine (slower)")
        return vm()
    definition = "\0".join([name, "recipe", recipe.definition]) if recipe is not None else _definition(listed(), name)
    digest = hashlib.sha256()
    for part in (definition, spec_digest, " ".join(options.flags), _compiler_identity(compiler), _cpu_identity(),
                 ca.__version__, KERNELS):
        digest.update(part.encode())
        digest.update(b"\0")
    key = digest.hexdigest()[:20]
    folder = cache_dir(options)
    library = folder / f"{name}_{key}.so"
    cached, compile_s = library.exists(), 0.0
    if not cached:
        with _compile_lock(library):  # another process compiling the same library: wait for it instead
            cached = library.exists()
            if not cached:
                source = _source(listed(), name)
                flags = tuple(options.flags) + solver_flags(source)
                try:
                    with long_step(f"compiling {name} (first use; cached in {folder})"):
                        compile_s = _build(compiler, flags, source, name, library)
                except SrspmError as exc:
                    if options.mode == "on":
                        raise
                    _warn_once(f"srspm_ctrl: compiling {name} failed ({exc}); using CasADi's virtual machine")
                    return vm()
    if library not in _LOADED:
        names = recipe.names if recipe is not None else [fn.name() for fn in listed()]
        try:
            _LOADED[library] = {fn_name: ca.external(fn_name, str(library)) for fn_name in names}
        except RuntimeError as exc:
            if options.mode == "on":
                raise SrspmError(f"cannot load {library}: {exc}") from None
            _warn_once(f"srspm_ctrl: loading {library.name} failed; using CasADi's virtual machine")
            return vm()
    return CompiledFunctions(dict(_LOADED[library]), compiled=True, cached=cached, library=library,
                             compile_s=compile_s, key=key)


_BUFFERED = {}


def buffered(function, name=None, spec_digest="", options=None):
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
    options : CodegenOptions, optional
        How to compile (default from the environment); part of the process-wide key.

    Returns
    -------
    BufferedFunction
    """
    key = (id(function), selection_key(options))
    if key not in _BUFFERED:
        ins = function.sx_in() if function.is_a("SXFunction") else function.mx_in()
        dense = ca.Function(function.name(), ins, [ca.densify(o) for o in function.call(ins)], function.name_in(),
                            function.name_out())
        lib = compile_functions([dense], name or function.name(), options, spec_digest=spec_digest)
        _BUFFERED[key] = (function, BufferedFunction(lib[function.name()]))  # holds function: its id stays unique
    return _BUFFERED[key][1]


_EMBEDDED_SOLVERS = {"daqp": ("daqp", "libdaqpstat.a")}  # header folder, static library in the CasADi wheel


def solver_flags(source):
    """Compiler arguments for the QP solvers the generated ``source`` calls (their headers and static libraries
    ship in the CasADi wheel), e.g. ``-I.../casadi/include .../libdaqpstat.a`` for DAQP; empty when none."""
    root = Path(ca.__file__).resolve().parent
    extra = []
    for header, library in _EMBEDDED_SOLVERS.values():
        if f"#include <{header}/" in source:
            extra += [f"-I{root / 'include'}", str(root / library)]
    return tuple(dict.fromkeys(extra))


def embeddable_solvers():
    """QP solvers (CasADi ``conic`` plugins) whose calls compile into standalone C here: ``qrqp`` always,
    ``daqp`` when the CasADi wheel ships its header and static library."""
    root = Path(ca.__file__).resolve().parent
    found = ["qrqp"]
    for name, (header, library) in _EMBEDDED_SOLVERS.items():
        if (root / "include" / header).is_dir() and (root / library).is_file():
            found.append(name)
    return tuple(found)


@contextlib.contextmanager
def _compile_lock(library):
    """Hold an exclusive lock on ``library``'s lock file while it is compiled: processes sharing a cache (test
    workers, Dask workers, two runs at once) compile each library once, the others wait and load it. Where
    locks are not available (no ``fcntl``, a read-only cache) it holds none; the compile's atomic rename
    keeps a library whole either way."""
    try:
        import fcntl

        library.parent.mkdir(parents=True, exist_ok=True)
        handle = open(library.with_suffix(".lock"), "a")
    except (ImportError, OSError):
        yield
        return
    try:
        fcntl.flock(handle, fcntl.LOCK_EX)
        yield
    finally:
        handle.close()  # closing releases the lock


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
        libraries = [f for f in flags if f.endswith(".a")]  # after the source, for the linker
        cmd = [compiler, *[f for f in flags if f not in libraries], "-shared", "-fPIC", str(c_file), "-o", str(out),
               *libraries, "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise SrspmError(f"{' '.join(cmd)} exited with {proc.returncode}: {proc.stderr.strip()[:500]}")
        os.replace(out, library)  # atomic: a concurrent run sees the whole library or none
    return time.perf_counter() - start
