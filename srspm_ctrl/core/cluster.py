"""A Dask client for the work that spreads over processes: a local cluster by default, or the scheduler given."""

import re

from ..errors import ClusterError, InputError, short

__all__ = ["dask_client", "check_scheduler_address"]

_ADDRESS = re.compile(r"^(?:(tcp|tls|ucx|ws|wss|inproc)://)?(\[[0-9a-fA-F:.]+\]|[^\s:/\[\]]+):(\d{1,5})$")


def check_scheduler_address(address, argument="scheduler"):
    """Refuse a scheduler address that is not ``[PROTOCOL://]HOST:PORT`` (InputError naming ``argument``)."""
    if address is None or not isinstance(address, str):
        return address
    match = _ADDRESS.match(address.strip())
    if match is None or not 0 < int(match.group(3)) < 65536:
        raise InputError(f"expected a Dask scheduler address tcp://HOST:PORT, got {short(address)}",
                         argument=argument)
    return address.strip()


def dask_client(workers, scheduler=None):
    """``(client, cluster or None, workers, owned)``: a LocalCluster of ``workers`` processes, or the given scheduler."""
    import logging

    from dask.distributed import Client, LocalCluster

    if scheduler is not None:
        if isinstance(scheduler, Client):
            client, owned = scheduler, False
        else:
            owned = True
            scheduler = check_scheduler_address(scheduler)
            try:
                client = Client(scheduler, timeout="30s")
            except (OSError, ValueError, TimeoutError) as exc:
                raise ClusterError(f"cannot reach the Dask scheduler {short(str(scheduler))}: {short(str(exc), 160)}")\
                    from None
        n = len(client.scheduler_info().get("workers", {}))
        if not n:
            if owned:
                client.close()
            raise ClusterError(f"the Dask scheduler {short(str(scheduler))} has no workers")
        return client, None, n, owned
    try:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=logging.ERROR)
    except (OSError, RuntimeError, TimeoutError) as exc:
        raise ClusterError(f"cannot start a local Dask cluster of {workers} worker processes: "
                           f"{short(str(exc), 160)}") from None
    return Client(cluster), cluster, workers, True
