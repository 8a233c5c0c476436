"""Running a study's points: the same code in this process and in a Dask worker.

A worker prepares each group once (models built, compiled code loaded from its machine's cache)
and keeps it between tasks; a point never raises, its failure is its row.
"""

import time

from ..errors import SpecError, SrspmError, short
from ..scenarios.base import scenario_from_dict

__all__ = ["run_points", "warm", "share_prepared"]


_PREPARED = {}  # group key -> PreparedRuns, per process (a worker keeps its groups between tasks)


def _prepared(group):
    if group["key"] not in _PREPARED:
        spec = scenario_from_dict(group["data"], file=group["file"])
        _PREPARED[group["key"]] = spec.kind_object().prepare(spec, set(group["runtime"]))
    return _PREPARED[group["key"]]


def warm(groups):
    """Prepare ``groups`` (payloads) in this process: what a worker does before its first task."""
    for group in groups:
        _prepared(group)
    return len(_PREPARED)


def run_points(group, points):
    """Run points of one group; never raises for a point (its failure is its row).

    Parameters
    ----------
    group : dict
        :meth:`~srspm_ctrl.studies.sweep_plan.Group.payload`.
    points : list of (int, dict)
        Point index and scenario mapping.

    Returns
    -------
    list of dict
        Per point ``index``, ``status``, ``message``, ``summary`` (JSON types) and ``wall_s``.
    """
    prepared = _prepared(group)
    out = []
    for index, data in points:
        start = time.perf_counter()
        summary = None
        try:
            checked = prepared.check(data, group["file"])
            result = prepared.run(checked)
            summary = result.summary_dict()
            status, message = result.status, result.message
        except SpecError as exc:
            status, message = "invalid", str(exc)
        except SrspmError as exc:
            status, message = "failed", str(exc)
        except Exception as exc:  # noqa: BLE001 - a bug in one point is that point's row, not the study's end
            status, message = "failed", f"internal error {type(exc).__name__}: {short(str(exc), 200)}"
        out.append({"index": index, "status": status, "message": message, "summary": summary,
                    "wall_s": time.perf_counter() - start})
    return out




def share_prepared(payload, prepared):
    """Let this process reuse a group prepared while planning (no second build)."""
    _PREPARED.setdefault(payload["key"], prepared)
