"""The local process pool: `workers` processes of this machine, replaced when one dies."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from executors.base import ExecutorError

_SHARED: Any = None  # in a worker process: the `shared` argument, set once by the pool's initializer


def _set_shared(shared: Any) -> None:
    global _SHARED
    _SHARED = shared


def _call(fn: Callable[[Any, Any], Any], item: Any) -> Any:
    return fn(_SHARED, item)


class LocalPool:
    def __init__(self, workers: int, say: Callable[[str], None] | None = None, max_restarts: int = 3) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ExecutorError(f"workers: {workers!r} must be an integer >= 1")
        self.workers = workers
        self.description = f"a local pool of {workers} process{'es' if workers > 1 else ''}"
        self._say = say or (lambda _msg: None)
        self._max_restarts = max_restarts

    def map_unordered(
        self, fn: Callable[[Any, Any], Any], shared: Any, items: Mapping[Any, Any]
    ) -> Iterator[tuple[Any, Any]]:
        pending = dict(items)
        restarts = 0
        while pending:
            pool = ProcessPoolExecutor(
                max_workers=min(self.workers, len(pending)), initializer=_set_shared, initargs=(shared,)
            )
            try:
                futures = {pool.submit(_call, fn, item): key for key, item in pending.items()}
                for fut in as_completed(futures):
                    result = fut.result()
                    key = futures[fut]
                    del pending[key]
                    yield key, result
            except BrokenProcessPool:
                restarts += 1
                if restarts > self._max_restarts:
                    raise ExecutorError(f"a worker process died {restarts} times") from None
                self._say(
                    f"a worker process died; running its {len(pending)} unfinished runs again "
                    f"(restart {restarts} of {self._max_restarts})"
                )
            finally:
                pool.shutdown(wait=False, cancel_futures=True)

    def close(self) -> None:
        pass

    def __enter__(self) -> LocalPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
