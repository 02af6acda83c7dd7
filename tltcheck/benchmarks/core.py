"""Benchmarks of the core: the fixpoint operators on a large random CTS."""

from __future__ import annotations

import time

import numpy as np

from . import benchmark
from ..tlt.operators import live, reach, rci
from ..system import CTS


def random_cts(n_states: int, n_inputs: int, n_transitions: int, seed: int = 0) -> CTS:
    """A random CTS with about ``n_transitions`` transitions (uniform successors)."""
    rng = np.random.default_rng(seed)
    P = n_states * n_inputs
    pair = rng.integers(0, P, n_transitions)
    dst = rng.integers(0, n_states, n_transitions)
    key = np.unique(pair * n_states + dst)
    counts = np.bincount(key // n_states, minlength=P)
    indptr = np.zeros(P + 1, dtype=np.int64)
    np.cumsum(counts, out=indptr[1:])
    return CTS.from_csr(n_states, n_inputs, indptr, (key % n_states).astype(np.int32), check=False)


def _best_of(fn, repeat: int) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


@benchmark("reach-rci")
def bench_reach_rci(quick: bool = False) -> dict:
    """R and RCI on a random CTS with 10^7 transitions (transitions per second)."""
    n, m, e = (10**5, 4, 10**6) if quick else (10**6, 4, 10**7)
    t0 = time.perf_counter()
    s = random_cts(n, m, e)
    build = time.perf_counter() - t0
    t0 = time.perf_counter()
    s.reverse  # noqa: B018 - the reverse CSR is built once per system and shared by every fixpoint
    reverse = time.perf_counter() - t0
    rng = np.random.default_rng(1)
    omega1 = rng.random(n) < 0.9
    omega2 = rng.random(n) < 0.05
    omega = rng.random(n) < 0.97
    repeat = 3
    t_reach, r = _best_of(lambda: reach(s, omega1, omega2), repeat)
    t_rci, z = _best_of(lambda: rci(s, omega), repeat)
    t_live, lv = _best_of(lambda: live(s), repeat)
    E = s.n_transitions
    return {
        "states": n, "inputs": m, "transitions": E,
        "build_seconds": build, "reverse_csr_seconds": reverse,
        "reach_seconds": t_reach, "reach_transitions_per_second": E / t_reach,
        "reach_size": int(r.mask.sum()), "reach_layers": r.depth,
        "rci_seconds": t_rci, "rci_transitions_per_second": E / t_rci, "rci_size": int(z.sum()),
        "live_seconds": t_live, "live_size": int(lv.sum()),
        "repeat": f"best of {repeat}",
        "target_transitions_per_second": 1e8,
    }
