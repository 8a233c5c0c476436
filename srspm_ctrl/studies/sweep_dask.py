"""The Dask driver of a study: a local cluster (or the scheduler given), tasks of several points, rows as they complete.

Points travel as scenario mappings in tasks, never as compiled objects; every worker prepares
the groups it will run once, in parallel, before the first task. A task lost with its worker is
rerun by Dask on another; one Dask gives up on becomes failed rows saying why.
"""

import math
import time

from ..core.cluster import dask_client
from ..errors import short
from .sweep_worker import run_points, warm

__all__ = ["run_on_dask"]

_MAX_TASK_POINTS = 64


def _task_points(sweep, n_pending, workers):
    if sweep.task_points:
        return sweep.task_points
    return int(max(1, min(_MAX_TASK_POINTS, math.ceil(n_pending / (8 * max(workers, 1))))))


def run_on_dask(plan, pending, workers, scheduler, accept):
    """Submit the pending points in tasks and accept their rows as they complete.

    Returns
    -------
    startup_s, dispatch_s : float
        Starting the cluster and preparing its workers; sending the tasks to the last row [s].
    """
    from dask.distributed import as_completed

    start = time.perf_counter()
    client, cluster, n_workers, owned = dask_client(workers, scheduler)
    try:
        payloads = {key: g.payload(plan.sweep.base_file) for key, g in plan.groups.items()
                    if g.representative is not None}
        used = sorted({p.group for p in pending})
        client.run(warm, [payloads[k] for k in used])  # every worker prepares its groups in parallel
        startup = time.perf_counter() - start
        dispatch0 = time.perf_counter()
        size = _task_points(plan.sweep, len(pending), n_workers)
        futures = {}
        digest = plan.sweep.digest()[:10]
        for key in used:
            members = [p for p in pending if p.group == key]
            for i in range(0, len(members), size):
                chunk = members[i:i + size]
                future = client.submit(run_points, payloads[key], [(p.index, p.data) for p in chunk],
                                       pure=False, retries=2, key=f"srspm-sweep-{digest}-{chunk[0].index}")
                futures[future] = chunk
        for future in as_completed(list(futures)):
            chunk = futures[future]
            try:
                outcomes = future.result()
            except Exception as exc:  # noqa: BLE001 - a task Dask gave up on (its workers kept dying): its rows say so
                reason = f"{type(exc).__name__}: {short(str(exc), 160)}"
                outcomes = [{"index": p.index, "status": "failed", "message": f"the task was lost ({reason})",
                             "summary": None, "wall_s": None} for p in chunk]
            accept(outcomes)
        return startup, time.perf_counter() - dispatch0
    finally:
        if owned:
            client.close()
        if cluster is not None:
            cluster.close()
