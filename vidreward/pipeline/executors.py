"""Ordered, bounded parallel map over a stream: in-process, a local process pool, or Ray.

Results come back in input order with at most ``window`` tasks in flight, so memory stays flat however
long the input stream is, and a given input always lands at the same place in the output.
"""

from __future__ import annotations

import multiprocessing as mp
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from typing import Any


def ordered_map(
    fn: Callable[[Any], Any],
    items: Iterable[Any],
    executor: str = "local",
    workers: int = 1,
    ray_address: str | None = None,
) -> Iterator[Any]:
    if executor == "ray":
        yield from _ray_map(fn, items, workers, ray_address)
    elif workers <= 1:
        yield from map(fn, items)
    else:
        yield from _pool_map(fn, items, workers)


def _pool_map(fn, items, workers: int) -> Iterator[Any]:
    ctx = mp.get_context("spawn")  # no fork of a process that may hold decoder or GL threads
    with ctx.Pool(workers) as pool:
        pending: deque = deque()
        for item in items:
            pending.append(pool.apply_async(fn, (item,)))
            if len(pending) >= 2 * workers:
                yield pending.popleft().get()
        while pending:
            yield pending.popleft().get()


def _ray_map(fn, items, workers: int, address: str | None) -> Iterator[Any]:
    import ray

    started = False
    if not ray.is_initialized():
        if address:
            ray.init(address=address, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(num_cpus=max(1, workers), include_dashboard=False, log_to_driver=False)
        started = True
    try:
        remote = ray.remote(num_cpus=1)(_apply)
        fn_ref = ray.put(fn)
        window = 2 * max(1, workers if not address else int(ray.cluster_resources().get("CPU", workers)))
        pending: deque = deque()
        for item in items:
            pending.append(remote.remote(fn_ref, item))
            if len(pending) >= window:
                yield ray.get(pending.popleft())
        while pending:
            yield ray.get(pending.popleft())
    finally:
        if started:
            ray.shutdown()


def _apply(fn: Callable[[Any], Any], item: Any) -> Any:
    return fn(item)
