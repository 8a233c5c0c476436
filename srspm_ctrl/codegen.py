"""Compiled code: CasADi's C code generator, the system C compiler, and a disk cache.

:func:`compile_functions` turns ``casadi.Function`` objects (SX or MX) into functions of a
shared library loaded with ``casadi.external``. The library is cached on disk under a key
that hashes the generated C source (which holds every model parameter as a constant), the
model spec digest, the compiler and its flags, and the CasADi version, so a second run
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
]

MODES = ("auto", "on", "off")


class CompilerWarning(RuntimeWarning):
    """No C compiler was found (or it failed) and the virtual machine is used instead."""


def _env_flags():
    flags = os.environ.get("SRSPM_CTRL_CFLAGS")
    return tuple(flags.split()) if flags else ("-O3",)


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
        Compiler flags (``-O3`` by default).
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
    for part in (source, spec_digest, " ".join(options.flags), _compiler_identity(compiler), ca.__version__):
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
        _LOADED[library] = {fn.name(): ca.external(fn.name(), str(library)) for fn in functions}
    return CompiledFunctions(dict(_LOADED[library]), compiled=True, cached=cached, library=library,
                             compile_s=compile_s, key=key)


def _build(compiler, flags, source, name, library):
    """Compile ``source`` into ``library`` atomically; returns the compile time [s]."""
    library.parent.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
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
