"""Reading YAML files safely, and finding model and scenario files by name or path.

:func:`load_yaml` refuses, by name and in one line, everything that is not a plain YAML
mapping of reasonable size: bytes that are not UTF-8, nesting deeper than
:data:`MAX_DEPTH`, aliases that expand past :data:`MAX_NODES` nodes (or into themselves),
non-scalar or duplicated keys, and files larger than :data:`MAX_BYTES`.
"""

import os
import re
from pathlib import Path

import yaml

from ..errors import InputTypeError, SpecError, short

__all__ = [
    "load_yaml",
    "parse_yaml",
    "MAX_BYTES",
    "MAX_DEPTH",
    "MAX_NODES",
    "model_search_path",
    "scenario_search_path",
    "find_resource",
    "list_resources",
    "is_path_like",
]

MAX_BYTES = 8 * 1024 * 1024
MAX_DEPTH = 32
MAX_NODES = 200_000


class _Refused(Exception):
    """Raised inside the loader; turned into a SpecError with the file name."""

    def __init__(self, message, mark=None):
        super().__init__(message)
        self.mark = mark


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader with a depth bound, scalar keys only and no duplicated keys."""

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise _Refused(f"nested deeper than {MAX_DEPTH} levels", self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


def _construct_mapping(loader, node, deep=False):
    seen = set()
    for key_node, _ in node.value:
        if not isinstance(key_node, yaml.ScalarNode):
            raise _Refused("a key must be a plain value (a string or a number), not a list or a mapping",
                           key_node.start_mark)
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            raise _Refused(f"duplicated key {short(key)}", key_node.start_mark)
        seen.add(key)
    return loader.construct_mapping(node, deep=deep)


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
# numbers as YAML 1.2 reads them: PyYAML's YAML 1.1 rule wants a dot and a signed exponent, so ``2.5e4`` and
# ``1e5`` would be strings; with this rule they are floats in every file and every position
_StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?$"),
    list("-+0123456789."))


def _expanded_size(root):
    """Nodes of the document with every alias expanded; refuses cycles and sizes past MAX_NODES."""
    sizes, active = {}, set()

    def size(node):
        key = id(node)
        if key in sizes:
            return sizes[key]
        if key in active:
            raise _Refused("an alias refers to the node that contains it (infinite expansion)", node.start_mark)
        active.add(key)
        total = 1
        if isinstance(node, yaml.SequenceNode):
            for child in node.value:
                total += size(child)
                if total > MAX_NODES:
                    break
        elif isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                total += size(k) + size(v)
                if total > MAX_NODES:
                    break
        active.discard(key)
        if total > MAX_NODES:
            raise _Refused(f"aliases expand to more than {MAX_NODES} values", node.start_mark)
        sizes[key] = total
        return total

    size(root)


def parse_yaml(text, file=None):
    """Parse YAML text into a mapping with the checks of :func:`load_yaml` (``file`` for messages)."""
    try:
        loader = _StrictLoader(text)
        try:
            node = loader.get_single_node()
            if node is None:
                raise SpecError("the file is empty: it must hold a YAML mapping", file=file)
            _expanded_size(node)
            data = loader.construct_document(node)
        finally:
            loader.dispose()
    except _Refused as exc:
        line = f" at line {exc.mark.line + 1}, column {exc.mark.column + 1}" if exc.mark else ""
        raise SpecError(f"refused YAML{line}: {exc}", file=file) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or type(exc).__name__
        raise SpecError(f"malformed YAML{line}: {short(problem, 120)}", file=file) from None
    except RecursionError:
        raise SpecError(f"refused YAML: nested too deeply (the limit is {MAX_DEPTH} levels)", file=file) from None
    if not isinstance(data, dict):
        raise SpecError(f"the file must hold a YAML mapping at the top level, not {type(data).__name__}", file=file)
    return data


def load_yaml(path):
    """Parse a YAML file into a mapping; every refusal is a :class:`SpecError` naming the file.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    dict
    """
    path = Path(path)
    try:
        if path.is_dir():
            raise SpecError("is a folder, not a YAML file", file=path)
        size = path.stat().st_size
        if size > MAX_BYTES:
            raise SpecError(f"file of {size} bytes is larger than the {MAX_BYTES} allowed", file=path)
        raw = path.read_bytes()
    except OSError as exc:
        raise SpecError(f"cannot read file: {exc.strerror or exc}", file=path) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SpecError(f"not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start})", file=path) from None
    if "\x00" in text:
        raise SpecError("not a text file (it holds NUL bytes)", file=path)
    return parse_yaml(text, file=path)


_PACKAGE_DIR = Path(__file__).resolve().parent.parent


def _search_path(env_var, repo_dir, package_dir):
    dirs = []
    env = os.environ.get(env_var)
    if env:
        dirs.extend(Path(p) for p in env.split(os.pathsep) if p)
    dirs.append(_PACKAGE_DIR.parent / repo_dir)  # a clone or an editable install
    dirs.append(_PACKAGE_DIR / package_dir)  # an installed wheel
    return [d for d in dirs if d.is_dir()]


def model_search_path():
    """Directories searched for model names: ``$SRSPM_CTRL_MODELS``, the clone's and the wheel's."""
    return _search_path("SRSPM_CTRL_MODELS", "models", "_models")


def scenario_search_path():
    """Directories searched for scenario names: ``$SRSPM_CTRL_SCENARIOS``, the clone's and the wheel's."""
    return _search_path("SRSPM_CTRL_SCENARIOS", "scenarios", "_scenarios")


def is_path_like(reference):
    """True when ``reference`` names a file (has a folder part or a YAML suffix), not a shipped name."""
    text = os.fspath(reference)
    return os.sep in text or "/" in text or Path(text).suffix in (".yaml", ".yml")


def find_resource(reference, search_path, what, *, base=None, argument=None):
    """Resolve a file path or a bare name (``srspm``) to a file.

    A path (with a folder part or a ``.yaml``/``.yml`` suffix) is taken relative to ``base``
    (a scenario file's folder) or the working directory, and must exist: it never falls back
    to a shipped file of the same name. A bare name is looked up in ``base``, then on
    ``search_path``.

    Parameters
    ----------
    reference : str or Path
    search_path : list of Path
    what : str
        ``model`` or ``scenario``, for messages.
    base : Path, optional
        Folder that relative paths are relative to.
    argument : str, optional
        Name of the Python argument ``reference`` came from, for a type error.

    Returns
    -------
    Path

    Raises
    ------
    SpecError
        No such file or name.
    InputTypeError
        ``reference`` is not a string or path.
    """
    if not isinstance(reference, (str, os.PathLike)) or isinstance(reference, bytes):
        raise InputTypeError(f"expected a {what} name or a path, got {short(reference)}",
                             argument=argument or what)
    text = os.fspath(reference)
    if not text.strip():
        raise SpecError(f"empty {what} name")
    if is_path_like(text):
        path = Path(text).expanduser()
        if not path.is_absolute() and base is not None:
            path = Path(base) / path
        if path.is_file():
            return path
        raise SpecError(f"no {what} file {short(text)} (looked for {short(str(path), 120)})")
    folders = ([Path(base)] if base is not None else []) + list(search_path)
    for directory in folders:
        path = directory / f"{text}.yaml"
        if path.is_file():
            return path
    known = sorted({p.stem for d in search_path for p in d.glob("*.yaml")})
    raise SpecError(f"no {what} named {short(text)}; known: {known}")


def list_resources(search_path):
    """Names and paths of the YAML files on a search path, earlier directories first."""
    found = {}
    for directory in search_path:
        for path in sorted(directory.glob("*.yaml")):
            found.setdefault(path.stem, path)
    return found
