"""``tltcheck bench campaign``: campaign throughput through the runner, against the raw work.

Two profiles, each a built-in campaign run the way ``tltcheck campaign``
runs it (:func:`~tltcheck.harness.campaign.run_campaign`: the same runner,
the same isolation, a results store in a temporary directory):

* ``smoke``: the CI campaign, the default property set (five properties,
  both until variants, both selections) on systems of at most 5 states;
* ``tree-game-check``: the tree, the exact game and one closed-loop check
  per case (systems of at most 10 states, formulas of size at most 12).

For each, in the same run and on the same cases: the runner's rate with 1
and 2 workers, and the *raw work* — :meth:`CampaignConfig.evaluate_case`
in 1 and 2 long-lived processes, no runner and no isolation. Reported:
cases per second, the runner's rate over the raw rate (``runner_vs_raw``),
two workers over one, and the runner's cost per case and worker
(``overhead_ms``). ``ratios`` holds the figures that
``tltcheck bench campaign --against RECORD`` compares with a committed
record (tltcheck docs campaigns, "Throughput").
"""

from __future__ import annotations

import os
import tempfile
import time

from . import benchmark

#: The profiles: a built-in campaign and the number of cases (full, quick).
PROFILES = {"smoke": ("smoke", 600, 200), "tree-game-check": ("tree-game-check", 1200, 300)}
#: Cases each raw process runs before its clock starts (imports, Spot's first translations).
WARM_CASES = 20


def _tree_cpu() -> float:
    """CPU seconds of this process and of every process it started that has ended: its own children
    (the raw work's pool) and the fork server's (workers, which reap their case processes)."""
    from ..harness import runner

    t = os.times()
    total = t.user + t.system + t.children_user + t.children_system
    try:
        with open(f"/proc/{runner._server_pid()}/stat") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        # utime, stime, cutime, cstime: fields 14-17 of proc(5), counted after the name
        total += sum(int(x) for x in fields[11:15]) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, AttributeError):  # no fork server: nothing of it to count
        pass
    return total


def _raw_chunk(args: tuple) -> int:
    cfg_data, lo, hi = args
    from ..harness.campaign import CampaignConfig

    cfg = CampaignConfig.from_snapshot(cfg_data)
    for i in range(lo, hi):
        cfg.evaluate_case(i)
    return hi - lo


def _raw_rate(cfg, n: int, processes: int) -> tuple[float, float]:
    """Cases/s of the raw work on cases ``0..n-1`` in ``processes`` long-lived processes, and its
    CPU milliseconds a case (the warm-up excluded)."""
    import multiprocessing as mp

    data = cfg.to_dict()
    warm = (data, 10**6, 10**6 + WARM_CASES)  # other cases: the same work, not the measured ones
    if processes == 1:
        _raw_chunk(warm)
        c0, t0 = _tree_cpu(), time.perf_counter()
        _raw_chunk((data, 0, n))
        return n / (time.perf_counter() - t0), 1000 * (_tree_cpu() - c0) / n
    chunks = [(data, lo, min(n, lo + 25)) for lo in range(0, n, 25)]
    c0 = _tree_cpu()
    with mp.get_context("fork").Pool(processes) as pool:
        pool.map(_raw_chunk, [warm] * processes, chunksize=1)
        t0 = time.perf_counter()
        done = sum(pool.map(_raw_chunk, chunks, chunksize=1))
        elapsed = time.perf_counter() - t0
    # the pool's processes are reaped when it closes: their CPU, less that of the warm-up, measured alone
    c1 = _tree_cpu()
    _raw_chunk(warm)
    warm_cpu = _tree_cpu() - c1
    return done / elapsed, 1000 * (c1 - c0 - processes * warm_cpu) / done


def _runner_rate(name: str, n: int, workers: int, out: str) -> tuple[float, float]:
    """Cases/s of ``tltcheck campaign NAME --cases n --workers W --fresh`` (the fork server already up),
    and the CPU milliseconds a case of every process of the run (its own, its workers' and their case
    processes', start and end of the workers included)."""
    from ..harness.campaign import load_config, run_campaign

    cfg = load_config(name, {"cases": n, "workers": workers, "output": out})
    c0, t0 = _tree_cpu(), time.perf_counter()
    summary = run_campaign(cfg, progress=False, fresh=True)
    elapsed = time.perf_counter() - t0
    cpu = _tree_cpu() - c0
    assert summary["cases_done"] == n, summary
    return n / elapsed, 1000 * cpu / n


def _profile(name: str, n: int, out: str) -> dict:
    from ..harness.campaign import load_config

    cfg = load_config(name, {"cases": n, "output": os.path.join(out, "raw")})
    # interleaved, so that a change of load hits both sides alike
    raw2, raw2_cpu = _raw_rate(cfg, n, 2)
    run2, run2_cpu = _runner_rate(name, n, 2, out)
    run1, run1_cpu = _runner_rate(name, n, 1, out)
    raw1, raw1_cpu = _raw_rate(cfg, n, 1)
    return {"cases": n, "raw_cases_per_s": {"1": round(raw1, 1), "2": round(raw2, 1)},
            "runner_cases_per_s": {"1": round(run1, 1), "2": round(run2, 1)},
            "runner_vs_raw": {"1": round(run1 / raw1, 3), "2": round(run2 / raw2, 3)},
            "two_over_one": {"runner": round(run2 / run1, 2), "raw": round(raw2 / raw1, 2)},
            # what the runner adds to a case, per worker: the time a worker spends on it beyond the raw work
            "overhead_ms": {"1": round(1000 * (1 / run1 - 1 / raw1), 2), "2": round(2000 * (1 / run2 - 1 / raw2), 2)},
            # CPU of all processes a case, which the load of other work inflates far less than the wall
            # clock: the runner's cost as CPU, and the ratio the rates would have on idle cores
            "cpu_ms_per_case": {"raw": {"1": round(raw1_cpu, 2), "2": round(raw2_cpu, 2)},
                                "runner": {"1": round(run1_cpu, 2), "2": round(run2_cpu, 2)}},
            "cpu_overhead_ms": {"1": round(run1_cpu - raw1_cpu, 2), "2": round(run2_cpu - raw2_cpu, 2)},
            "raw_cpu_over_runner_cpu": {"1": round(raw1_cpu / run1_cpu, 3), "2": round(raw2_cpu / run2_cpu, 3)}}


@benchmark("campaign")
def campaign_throughput(quick: bool = False) -> dict:
    """Campaign cases/s through the runner (1 and 2 workers) against the raw work of the same cases."""
    from ..harness import runner

    runner._context()  # the fork server's start (imports, warm-up) is paid once per run, not per case
    load = [os.getloadavg()[0]]
    out: dict = {"profiles": {}}
    with tempfile.TemporaryDirectory(prefix="tltcheck-bench-campaign-") as tmp:
        for key, (name, full, small) in PROFILES.items():
            out["profiles"][key] = _profile(name, small if quick else full, os.path.join(tmp, key))
            load.append(os.getloadavg()[0])
    out["load_1min"] = [round(x, 2) for x in load]
    # higher is better; --against fails when one falls below half of the committed record's
    out["ratios"] = {f"{k}/runner_vs_raw": v["runner_vs_raw"]["2"] for k, v in out["profiles"].items()}
    out["targets"] = {"runner_vs_raw": 0.9, "two_over_one": 1.7, "tree-game-check_cases_per_s": 250}
    return out
