"""Output folders that never mix two runs and never lose an earlier one by accident.

A run writes into a fresh staging folder beside its target and moves it into place only when
every file is written: the target then holds this run's files only (a failed run's too: what it
computed, with ``status: failed``). The folder it replaces is removed only after the new one is in
place, and only when it is an earlier output of the same command (it holds that command's marker
file, ``summary.json`` for ``run``, ``identification.json`` for ``identify``, ... and no sub-folders): a
run folder is never replaced by a map, an identification never replaces the log it read, and any other
existing, non-empty folder is refused before anything runs.

Layout (``srspm-ctrl run``): one scenario writes into ``--out`` itself (docs/conventions.md:
``DIR/summary.json``); several write one sub-folder each, named after the scenario (made safe for
a file name). Two scenarios of the same name in one call are refused.
"""

import os
import re
import shutil
import uuid
from pathlib import Path

from ..errors import OutputError, short

__all__ = ["safe_name", "plan_run_folders", "write_run", "is_run_folder", "MARKER", "MARKERS"]

MARKER = "summary.json"
MARKERS = {"run": MARKER, "compare --root-tracking": "root_tracking.json", "compare": "comparison.json",
           "excite": "excitation.json", "identify": "identification.json", "workspace": "workspace.json",
           "codegen": "controller.json", "codegen MODEL": "model_export.json", "calibrate": "calibration.json",
           "calibration-poses": "calibration_poses.json", "cue": "cueing.json"}
"""The file that marks a folder as one earlier output of each command (command -> file name)."""
_MAX_NAME = 80


def safe_name(name):
    """A file-system-safe folder name for a scenario name: ``[A-Za-z0-9._-]``, no leading dot, at most 80 chars."""
    text = re.sub(r"[^A-Za-z0-9._-]+", "_", str(name)).strip("._-")
    return (text or "scenario")[:_MAX_NAME]


_EXPORT_FOLDERS = {"solver", "cortex-m7"}
"""The sub-folders an exported controller holds (its QP solver, its cross-build)."""


def is_run_folder(path, marker=None):
    """True for a folder an earlier output wrote: it holds ``marker`` (any of :data:`MARKERS` when None) and no
    sub-folders (an exported controller's own excepted)."""
    path = Path(path)
    try:
        entries = list(path.iterdir())
    except OSError:
        return False
    allowed = _EXPORT_FOLDERS if (path / "controller.json").is_file() else set()
    markers = MARKERS.values() if marker is None else (marker,)
    return any((path / m).is_file() for m in markers) and not any(e.is_dir() and e.name not in allowed
                                                                   for e in entries)


def _command_of(marker):
    return next((command for command, m in MARKERS.items() if m == marker), "this command")


def _check_target(target, marker=MARKER):
    """Refuse a target that is a file, below a file, or a non-empty folder that is not an earlier output of the
    command whose marker is ``marker``."""
    target = Path(target)
    for parent in [target, *target.parents]:
        if parent.exists() and not parent.is_dir():
            what = "is a file" if parent == target else f"is below {parent}, which is a file"
            raise OutputError(f"cannot write a run here: it {what}", path=target)
    if target.is_dir():
        try:
            empty = not any(target.iterdir())
        except OSError as exc:
            raise OutputError(f"cannot read the folder: {exc.strerror or exc}", path=target) from None
        if not empty and not is_run_folder(target, marker):
            other = next((command for command, m in MARKERS.items() if is_run_folder(target, m)), None)
            what = (f"an earlier output of srspm-ctrl {other}, not of {_command_of(marker)}" if other else
                    f"files that are not an earlier output of srspm-ctrl {_command_of(marker)} (no {marker}, or "
                    "sub-folders)")
            raise OutputError(f"the folder holds {what}: choose a new or empty folder", path=target)


def plan_run_folders(out, names, *, marker=MARKER):
    """The folder of each scenario of one call, checked before anything runs.

    Parameters
    ----------
    out : str or Path
        The ``--out`` folder.
    names : sequence of str
        Scenario names, in order.
    marker : str
        The marker file of the command writing them (:data:`MARKERS`).

    Returns
    -------
    list of Path

    Raises
    ------
    OutputError
        ``out`` is a file or below one, two scenarios share a folder name, or a target folder holds
        something other than an earlier run.
    """
    out = Path(out)
    if len(names) == 1:
        targets = [out]
    else:
        for parent in [out, *out.parents]:
            if parent.exists() and not parent.is_dir():
                raise OutputError(f"cannot write runs here: {'it is' if parent == out else f'{parent} is'} a file",
                                  path=out)
        folders = [safe_name(n) for n in names]
        seen = {}
        for name, folder in zip(names, folders):
            if folder in seen:
                raise OutputError(f"scenarios {short(seen[folder])} and {short(name)} would share the folder "
                                  f"{folder!r}: give them different names", path=out)
            seen[folder] = name
        targets = [out / f for f in folders]
    for target in targets:
        _check_target(target, marker)
    return targets


def write_run(target, write, *, marker=MARKER):
    """Write a run's files through ``write(folder) -> list of Path`` into a staging folder, then move it to ``target``.

    ``target`` must be new, empty or an earlier output of the same command (it holds ``marker``, one of
    :data:`MARKERS`); ``write`` must write ``marker``.

    Returns
    -------
    list of Path
        The files, at their final place.

    Raises
    ------
    OutputError
        The target is unusable or writing failed (the earlier folder, if any, is kept).
    """
    target = Path(target)
    _check_target(target, marker)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create the folder: {exc.strerror or exc}", path=target.parent) from None
    token = uuid.uuid4().hex[:10]
    staging = target.parent / f".{target.name}.writing-{token}"
    try:
        staging.mkdir()
        written = write(staging)
    except OSError as exc:
        shutil.rmtree(staging, ignore_errors=True)
        raise OutputError(f"cannot write the run's files: {exc.strerror or exc}", path=target) from None
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    old = None
    try:
        if target.exists():
            if any(target.iterdir()):
                old = target.parent / f".{target.name}.replaced-{token}"
                os.replace(target, old)
            else:
                target.rmdir()
        os.replace(staging, target)
    except OSError as exc:
        if old is not None and not target.exists():
            os.replace(old, target)  # put the earlier run back
        shutil.rmtree(staging, ignore_errors=True)
        raise OutputError(f"cannot move the run into place: {exc.strerror or exc}", path=target) from None
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
    return [target / Path(p).relative_to(staging) for p in written]
