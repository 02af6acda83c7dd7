"""Blocks of work on a thread pool, for the abstraction's passes over the pairs (docs/abstraction.md).

numpy releases the GIL inside its kernels (sorts, searches, gathers and
scatters, arithmetic on large arrays), so the fill pass and the
predecessor-index build run their blocks of pairs on threads. Every block
writes its own rows of the result, computed exactly as one thread would
compute them: the results do not depend on the number of threads.

The number of threads is :func:`threads`: the last :func:`set_threads`, else
``$TLTCHECK_THREADS``, else the cores this process may run on that are not
already busy (the cores less the whole part of the 1-minute load average, at
least one): on a shared machine whose cores are all taken, a second thread
only adds its overhead (measured on the vehicle at load 6 on 2 cores: the
index build took 1.30 s CPU on 2 threads against 0.95 s on one, for the same
wall time).

Examples
--------
>>> run_blocks(lambda a, b: list(range(a, b)), [(0, 2), (2, 5)], n_threads=2)
[[0, 1], [2, 3, 4]]
"""

from __future__ import annotations

import os
from typing import Callable, Sequence, TypeVar

from ..errors import InvalidArgument

__all__ = ["threads", "set_threads", "run_blocks", "split_range"]

T = TypeVar("T")

_THREADS: int | None = None


def _cores() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def threads() -> int:
    """Threads the abstraction's passes use (see the module text)."""
    if _THREADS is not None:
        return _THREADS
    env = os.environ.get("TLTCHECK_THREADS")
    if env:
        try:
            n = int(env)
        except ValueError:
            raise InvalidArgument(f"TLTCHECK_THREADS must be a positive integer, not {env!r}") from None
        if n < 1:
            raise InvalidArgument(f"TLTCHECK_THREADS must be a positive integer, not {env!r}")
        return n
    cores = _cores()
    try:
        busy = int(os.getloadavg()[0])
    except OSError:
        busy = 0
    return max(1, cores - busy)


def set_threads(n: int | None) -> None:
    """Use ``n`` threads from now on (``None``: back to the default)."""
    global _THREADS
    if n is not None and (not isinstance(n, int) or n < 1):
        raise InvalidArgument(f"--threads must be a positive integer, not {n!r}")
    _THREADS = n


def split_range(start: int, stop: int, parts: int, align: int = 1) -> list[tuple[int, int]]:
    """``[start, stop)`` cut into at most ``parts`` contiguous non-empty ranges whose
    inner bounds are multiples of ``align`` (from ``start``).

    >>> split_range(0, 10, 3), split_range(0, 10, 3, align=4), split_range(0, 0, 2)
    ([(0, 3), (3, 6), (6, 10)], [(0, 4), (4, 8), (8, 10)], [])
    """
    n = stop - start
    if n <= 0:
        return []
    units = -(-n // align)
    parts = max(1, min(parts, units))
    cuts = [start + min(n, (units * i // parts) * align) for i in range(parts + 1)]
    cuts[-1] = stop
    return [(a, b) for a, b in zip(cuts, cuts[1:]) if b > a]


def run_blocks(fn: Callable[[int, int], T], blocks: Sequence[tuple[int, int]], n_threads: int | None = None) -> list[T]:
    """``[fn(a, b) for (a, b) in blocks]``, on ``n_threads`` threads (default
    :func:`threads`); the first exception raised by a block is raised here."""
    n = threads() if n_threads is None else n_threads
    if n <= 1 or len(blocks) <= 1:
        return [fn(a, b) for a, b in blocks]
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=min(n, len(blocks))) as pool:
        futures = [pool.submit(fn, a, b) for a, b in blocks]
        return [f.result() for f in futures]
