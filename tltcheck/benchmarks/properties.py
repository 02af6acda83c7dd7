"""``tltcheck bench exactness-cost``: what the exactness properties add per case.

The cases of the ``exactness`` campaign (the default profile), each
evaluated twice in the same process — with every registered property
but the four exactness properties, and with every registered property —
each time on a fresh :class:`~tltcheck.harness.properties.CaseContext`
(so nothing is shared between the two), alternating which goes first so
that the machine's load drifts equally over both. Reported: seconds per case
for each set, their ratio, and the statuses the full set gave.
"""

from __future__ import annotations

import time
from collections import Counter

from . import benchmark

#: The exactness properties whose cost is measured.
EXACTNESS_PROPERTIES = ("control_sets_match_reference", "time_optimal_cost_matches_reference",
                        "certified_equals_root_on_exact_fragment", "relabel_matches_fresh_builder")


def _evaluate(case, runs) -> tuple[float, list[dict]]:
    from ..harness.properties import CaseContext, run_property

    t0 = time.perf_counter()
    ctx = CaseContext(case.system, case.formula)
    out = [run_property(p, ctx, u, s).to_dict() for p, u, s in runs]
    return time.perf_counter() - t0, out


@benchmark("exactness-cost")
def exactness_cost(quick: bool = False) -> dict:
    """Seconds per case: the default property set without and with the exactness properties (same cases, same run)."""
    from ..harness.campaign import _runs, generate_case, load_config
    from ..harness.properties import PROPERTIES
    from ..resources import resolve

    cfg = load_config(resolve("campaign", "exactness"))
    n = 60 if quick else 400
    old_runs = [r for r in _runs(cfg) if r[0] not in EXACTNESS_PROPERTIES]
    all_runs = _runs(cfg)
    t_old = t_all = 0.0
    statuses: Counter = Counter()
    for i in range(n):
        case = generate_case(cfg, i)
        if i % 2:
            a, _ = _evaluate(case, old_runs)
            b, recs = _evaluate(case, all_runs)
        else:
            b, recs = _evaluate(case, all_runs)
            a, _ = _evaluate(case, old_runs)
        t_old += a
        t_all += b
        statuses.update(f"{r['property']}:{r['status']}" for r in recs)
    return {"cases": n, "campaign": cfg.name, "old_properties": sorted({r[0] for r in old_runs}),
            "all_properties": list(PROPERTIES), "old_s_per_case": round(t_old / n, 4),
            "all_s_per_case": round(t_all / n, 4), "ratio": round(t_all / t_old, 3) if t_old else None,
            "statuses": dict(sorted(statuses.items()))}
