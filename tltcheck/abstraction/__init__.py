"""Sound finite abstractions of continuous dynamics with bounded disturbance.

``dynamics``    the models (growth bounds, image boxes)
``grid``        uniform grids (SCOTS's rule or tiling) and input sets
``regions``     regions, their inner/outer labels, the polarised reading of formulas
``transitions`` the fill pass: the abstract transition relation, model evaluated in chunks
``relation``    Post as one index box per pair, and what the solvers read from it
                (counts, predecessor index, pull counts, the forward lists on demand)
``store``       the :class:`Abstraction` (transitions + labels + CTS), persistence and the cache
``scenario``    scenario files (``tltcheck.scenario/1``)
``simulation``  the concrete closed loop on the continuous model

The main names are importable from the package itself, e.g.
``from tltcheck.abstraction import Abstraction, Grid, InputSet, Region``.
"""

from __future__ import annotations

_NAMES = {
    "Grid": "grid", "InputSet": "grid", "scots_points": "grid",
    "Region": "regions", "polarize": "regions", "region_props": "regions",
    "build_transitions": "transitions", "build_boxes": "transitions", "GridRelation": "relation",
    "Abstraction": "store", "cached_transitions": "store", "cache_dir": "store",
    "Model": "dynamics", "GrowthBoundModel": "dynamics", "get_model": "dynamics", "register_model": "dynamics",
    "Scenario": "scenario", "load_scenario": "scenario",
}

__all__ = sorted(_NAMES)


def __getattr__(name: str):
    # lazy, so that importing one submodule does not import them all
    if name in _NAMES:
        from importlib import import_module

        return getattr(import_module(f".{_NAMES[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
