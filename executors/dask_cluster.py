"""A Dask cluster: the client of a running scheduler (`dask scheduler` + `dask worker`, or any deployment).

The shared argument is scattered to every worker once; each item is one task. A task whose worker is
lost is rescheduled by the scheduler itself; after `distributed.scheduler.allowed-failures` losses of
the same task it fails with KilledWorker, reported here as an ExecutorError. Exceptions raised by the
work itself reach the caller unchanged.
"""

from __future__ import annotations

import socket
from collections.abc import Callable, Iterator, Mapping
from typing import Any

from executors.base import SCHEDULER_ENV, ExecutorError

CONNECT_TIMEOUT_S = 20.0
WAIT_FOR_WORKERS_S = 60.0


def _probe(address: str, timeout_s: float) -> None:
    """A tcp:// scheduler that refuses the connection is reported at once (Dask's client would retry
    until its timeout); other schemes (tls://, ucx://) are left to the client."""
    if not address.startswith("tcp://"):
        return
    host, _, port = address[len("tcp://") :].rstrip("/").rpartition(":")
    host = host.strip("[]")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ExecutorError(f"{address!r} is not a scheduler address; expected tcp://HOST:PORT")
    try:
        socket.create_connection((host, int(port)), timeout=min(timeout_s, 5.0)).close()
    except OSError as err:
        raise ExecutorError(
            f"cannot reach the Dask scheduler at {address!r} (from --scheduler or "
            f"${SCHEDULER_ENV}): {err.strerror or err}"
        ) from None


class DaskCluster:
    def __init__(self, address: str, connect_timeout_s: float = CONNECT_TIMEOUT_S) -> None:
        try:
            from distributed import Client
        except ImportError:
            raise ExecutorError(
                f"a scheduler address ({address}) needs Dask distributed, which is not installed: "
                "pip install 'cmpio[cluster]'"
            ) from None
        _probe(address, connect_timeout_s)
        try:
            self._client = Client(address, timeout=f"{connect_timeout_s:g}s", set_as_default=False)
        except (OSError, TimeoutError, ValueError) as err:
            raise ExecutorError(
                f"cannot reach the Dask scheduler at {address!r} (from --scheduler or "
                f"${SCHEDULER_ENV}) within {connect_timeout_s:g} s: {err}"
            ) from None
        try:
            self._client.wait_for_workers(1, timeout=WAIT_FOR_WORKERS_S)
        except (OSError, TimeoutError) as err:
            self._client.close()
            raise ExecutorError(
                f"the Dask scheduler at {address!r} has no workers after {WAIT_FOR_WORKERS_S:g} s ({err})"
            ) from None
        self.workers = max(1, sum(self._client.nthreads().values()))
        self.description = f"the Dask cluster at {address} ({self.workers} worker threads)"

    def map_unordered(
        self, fn: Callable[[Any, Any], Any], shared: Any, items: Mapping[Any, Any]
    ) -> Iterator[tuple[Any, Any]]:
        from distributed import as_completed
        from distributed.scheduler import KilledWorker

        if not items:
            return
        # In a list: scatter takes a dict's items one by one, under the dict's keys (two calls with the same
        # keys would share, and cancel, each other's data).
        shared_f = self._client.scatter([shared], broadcast=True, hash=False)[0]
        futures = {self._client.submit(fn, shared_f, item, pure=False): key for key, item in items.items()}
        try:
            for fut in as_completed(list(futures), loop=self._client.loop):
                try:
                    result = fut.result()
                except KilledWorker as err:
                    raise ExecutorError(f"Dask workers died running one run repeatedly ({err})") from None
                yield futures[fut], result
                fut.release()
        finally:
            self._client.cancel(list(futures))
            self._client.cancel([shared_f])

    def close(self) -> None:
        self._client.close()

    def __enter__(self) -> DaskCluster:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
