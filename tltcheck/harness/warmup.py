"""Imported by the runner's fork server before it forks any case (``runner.PRELOAD``).

It runs every property once on a fixed two-state system, so that the
imports, the lazily built tables of Spot and BuDDy and the first
translations are paid once in the server, not once per case. The work is
the same in every server, so every case still starts from the same state
(the records stay a function of the case alone), only a warmer one. The
server's objects are then frozen out of the garbage collector
(:func:`gc.freeze`), so that a worker and its case processes do not copy them.
"""

from __future__ import annotations


def _warm() -> None:
    import spot

    from ..system import CTS
    from .properties import PROPERTIES, CaseContext, run_property

    system = CTS.from_edges(2, 2, [0, 0, 1, 1], [0, 1, 0, 1], [1, 0, 0, 1], {"a": [1], "b": [0]}, name="warmup")
    for text in ("G F a", "a U b", "F G !b | X a"):
        ctx = CaseContext(system, spot.formula(text))
        for name, spec in PROPERTIES.items():
            try:
                if spec.per_controller:
                    run_property(name, ctx, "set", "any")
                else:
                    run_property(name, ctx)
            except Exception:  # a warm-up never stops the server
                pass


_warm()
# what the server holds is never collected in a case process: a collection there would touch
# (and so copy, page by page) the whole inherited heap
import gc  # noqa: E402

gc.collect()
gc.freeze()
