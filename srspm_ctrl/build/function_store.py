"""Built CasADi Functions kept on disk, keyed by what they are built from, so a later process loads them.

Building a model's Functions (the reductions to task space, the laws, the plant) costs a command
about half its start: symbolic sweeps and common-subexpression elimination, tens of milliseconds
per Function. Loading the same Function serialized takes a millisecond or two. A
:class:`FunctionStore` keeps each Function under a key that hashes

- this package's code (every source file and C template: any edit starts a new store),
- CasADi's version (its serialization format),
- the store's *scope*: what the Functions are built from as a whole, for a model its spec digest
  and the source of a plug-in family's code, and
- the Function's label and the *parts* its builder reads besides the scope (a law's space, a
  tracker's tolerance, the atlas's length scale), given by the caller.

A caller names every input of its builder in the scope and the parts; a builder that reads
anything else must not be stored (the store cannot see what a builder reads). Functions with
free symbols (a parametric model's) are never stored: their symbols would not be the model's
after loading.

The store lives in the compile cache's folder (``functions/``, one sub-folder per code
fingerprint; the three newest kept). ``SRSPM_CTRL_FUNCTION_STORE=0`` turns it off; an unreadable or
damaged entry is built again, and a folder that cannot be written only costs the time.
"""

import hashlib
import json
import os
import shutil
import sys
import tempfile
from dataclasses import asdict, is_dataclass
from functools import lru_cache
from pathlib import Path

import casadi as ca
import numpy as np

__all__ = ["FunctionStore", "code_fingerprint", "source_fingerprint", "plugin_fingerprint", "store_enabled",
           "KEPT_FINGERPRINTS", "MAX_STORE_BYTES"]

_PACKAGE = Path(__file__).resolve().parent.parent
_SOURCE_SUFFIXES = (".py", ".in")
KEPT_FINGERPRINTS = 3
"""Store folders of earlier code kept beside the current one (a checkout switching branches reuses them)."""
MAX_STORE_BYTES = 2 * 1024**3
"""The current code's store folder is trimmed to half this, least recently used entries first, when a process
finds it larger (a study of many geometries stores each model's Functions: a few megabytes a model)."""
_TRIMMED = set()  # folders this process has checked


@lru_cache(maxsize=None)
def source_fingerprint(folder):
    """SHA-256 of every source file (``.py``, ``.in``) under ``folder``, by relative path and content."""
    folder = Path(folder)
    digest = hashlib.sha256()
    for path in sorted(p for p in folder.rglob("*") if p.suffix in _SOURCE_SUFFIXES and p.is_file()):
        digest.update(str(path.relative_to(folder)).encode())
        digest.update(b"\0")
        digest.update(path.read_bytes())
        digest.update(b"\0")
    return digest.hexdigest()


def code_fingerprint():
    """The fingerprint of this package's code and of CasADi's version (the first part of every key)."""
    return hashlib.sha256(f"{source_fingerprint(_PACKAGE)}|{ca.__version__}".encode()).hexdigest()


def plugin_fingerprint(obj):
    """The fingerprint of the code that defines ``obj`` when it is not this package's (a plug-in's), else ``""``.

    A plug-in module's whole top-level package (its source files), or the module's own file when it
    is not in a package; ``None`` when its source cannot be read (then nothing built from it may be
    stored).
    """
    module_name = getattr(obj, "__module__", None) or type(obj).__module__
    top = sys.modules.get(module_name.split(".")[0])
    if top is None:
        return None
    paths = getattr(top, "__path__", None)
    if paths:
        folder = Path(list(paths)[0]).resolve()
        return "" if folder == _PACKAGE else source_fingerprint(folder)
    try:
        return hashlib.sha256(Path(top.__file__).read_bytes()).hexdigest()
    except (OSError, TypeError, AttributeError):
        return None


def store_enabled():
    """False when ``SRSPM_CTRL_FUNCTION_STORE`` is ``0``, ``off`` or ``false``."""
    return os.environ.get("SRSPM_CTRL_FUNCTION_STORE", "1").strip().lower() not in ("0", "off", "false", "no")


def _canonical(value):
    """A JSON-able, exact form of a builder's part (floats by ``repr``, arrays in full, dataclasses by field)."""
    if is_dataclass(value) and not isinstance(value, type):
        return {"@": type(value).__qualname__, **{k: _canonical(v) for k, v in asdict(value).items()}}
    if isinstance(value, dict):
        return {str(k): _canonical(v) for k, v in sorted(value.items(), key=lambda kv: str(kv[0]))}
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    if isinstance(value, np.ndarray):
        return {"@": "array", "shape": list(value.shape), "values": [repr(float(v)) for v in value.ravel()]}
    if isinstance(value, (bool, str)) or value is None:
        return value
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    raise TypeError(f"a stored Function's part must be plain data, got {type(value).__name__}")


class FunctionStore:
    """Functions built once and loaded by later processes (see the module docstring).

    Parameters
    ----------
    scope : str or None
        What every Function of this store is built from (a model's digest and family code); None
        stores nothing (every call builds).
    folder : str or Path, optional
        The compile cache's folder (default :func:`~srspm_ctrl.build.codegen.cache_dir`).

    Attributes
    ----------
    hits, misses : int
        Functions loaded and built by this store (misses count every build, stored or not).
    """

    def __init__(self, scope, folder=None):
        self.scope = scope
        self._folder = folder
        self.hits = 0
        self.misses = 0

    @property
    def active(self):
        return self.scope is not None and store_enabled()

    def _path(self, label, parts):
        from .codegen import cache_dir

        fingerprint = code_fingerprint()
        payload = json.dumps([self.scope, label, _canonical(list(parts))], separators=(",", ":"))
        key = hashlib.sha256(f"{fingerprint}|{payload}".encode()).hexdigest()[:32]
        root = Path(self._folder) if self._folder is not None else cache_dir()
        return root / "functions" / fingerprint[:16] / f"{label}-{key}.casadi"

    def function(self, label, build, parts=()):
        """The Function ``build()`` returns, loaded when an earlier process built it.

        Parameters
        ----------
        label : str
            Which Function of the scope (a file-name-safe word).
        build : callable
            ``build() -> casadi.Function``; it may read only the scope and ``parts``.
        parts : sequence
            Plain data (numbers, strings, arrays, dataclasses of those) the builder reads.
        """
        return self.functions(label, lambda: {"f": build()}, parts)["f"]

    def functions(self, label, build, parts=()):
        """Like :meth:`function` for ``build() -> dict of str -> casadi.Function`` (None values kept as None)."""
        if not self.active:
            self.misses += 1
            return build()
        path = self._path(label, parts)
        loaded = _load(path)
        if loaded is not None:
            self.hits += 1
            return loaded
        self.misses += 1
        built = build()
        text = _save(path, built)
        # what a later process loads, not the built objects: a graph made from a loaded Function serializes
        # differently from one made from the built Function, and the compile cache's keys must not change
        return built if text is None else _deserialized(text)


def _deserialized(text):
    return {name: None if item is None else ca.Function.deserialize(item) for name, item in json.loads(text).items()}


def _load(path):
    try:
        loaded = _deserialized(path.read_text())
    except Exception:  # noqa: BLE001 - absent, damaged or from another build: built again
        return None
    try:
        os.utime(path)  # its time is its last use: trimming removes the entries no run has used for longest
    except OSError:
        pass
    return loaded


def _save(path, functions):
    """Write ``functions`` to ``path``; their text, or None when they cannot be stored (free symbols)."""
    if any(f is not None and f.has_free() for f in functions.values()):
        return None  # free symbols would be new ones after loading
    text = json.dumps({name: None if f is None else f.serialize() for name, f in functions.items()})
    try:
        first = not path.parent.is_dir()
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile("w", dir=path.parent, suffix=".part", delete=False) as stream:
            stream.write(text)
        os.replace(stream.name, path)
        if first:
            _prune(path.parent.parent, keep=path.parent)
        if path.parent not in _TRIMMED:
            _TRIMMED.add(path.parent)
            _trim(path.parent, MAX_STORE_BYTES)
    except OSError:  # a cache that cannot be written only costs the time
        pass
    return text


def _prune(root, keep):
    """Remove store folders of older code beyond the :data:`KEPT_FINGERPRINTS` newest."""
    try:
        others = sorted((p for p in root.iterdir() if p.is_dir() and p != keep), key=lambda p: p.stat().st_mtime,
                        reverse=True)
    except OSError:
        return
    for old in others[KEPT_FINGERPRINTS:]:
        shutil.rmtree(old, ignore_errors=True)


def _trim(folder, limit):
    """Remove ``folder``'s least recently used entries until it holds at most half of ``limit`` bytes, when it
    holds more than ``limit``."""
    entries = []
    for entry in os.scandir(folder):
        if entry.name.endswith(".casadi"):
            stat = entry.stat()
            entries.append((stat.st_mtime, stat.st_size, entry.path))
    total = sum(size for _, size, _ in entries)
    if total <= limit:
        return
    for _, size, path in sorted(entries):
        if total <= limit // 2:
            break
        try:
            os.remove(path)
            total -= size
        except OSError:
            pass
