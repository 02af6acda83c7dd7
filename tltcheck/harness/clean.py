"""The clean state a case starts from, and how a case process gets back to it (docs/campaigns.md, "Throughput").

A case's record must be a function of the case alone. A case process that
has run a case runs the next one only if it is back in the clean state its
worker was in when it forked it. What an earlier case can leave behind, and
what is done about each:

* **Spot's formulas.** Spot numbers formulas in creation order and orders
  the operands of ``& | <-> xor`` by that number; a formula that outlives
  its case would keep its old number into the next one. Check: no formula
  but an atomic proposition is alive (:func:`spot.fnode_instances_check`).
  Atomic propositions live in a table of their own that this check does not
  read, so the common names (``a``-``z``, ``p0``-``p63``, ``v0``-``v63``) are
  made once in the clean state and kept: a case finds them there whatever
  ran before. The counter is *not* set back between cases: a proposition
  that outlived its case unseen would then share its number with a new
  formula, and Spot's table of formulas, ordered by those numbers, could
  return a wrong formula. (A reset was tried: on a comparison pair it gave
  a wrong verdict.) So numbers in a reused process are larger than in a
  fresh one, in the same order within the case.
* **BuDDy's node table.** Spot sorts edges by BDD identifier, and an
  identifier is a node's index in BuDDy's table, taken from its free list.
  After a garbage collection (``bdd_gbc``) the free list is every unused
  node in index order, and the hash chains are rebuilt from the live nodes:
  the table is then a function of its size, its number of variables and its
  live nodes. Check: after a collection, the same size, the same number of
  variables and the same number of live nodes as the clean state (whose
  live nodes — the constants and the variables — nothing can free). The
  collection also empties BuDDy's operation caches. The worker starts
  BuDDy with a small table (:func:`start_buddy`) so that this collection is
  cheap.
* **Python's state.** The ``functools.lru_cache`` tables of tltcheck and of
  the plug-ins (they hold formulas and automata) are emptied; the random
  generators (:mod:`random`, numpy's global one, Spot's) are set to fixed
  states; the garbage collector starts every case with empty generations
  and zero counts (:func:`gc.freeze` then :func:`gc.collect`), so its
  collections — and the destruction of Spot objects they cause — fall at
  the same points of the case. Check: no object of a Spot, BuDDy, tltcheck
  or plug-in type outlives the case; no module was imported; no tltcheck or
  plug-in module gained a global, and none of the dicts, lists and sets its
  globals name (registries, tables) changed size.
* **Addresses and absolute formula numbers** differ from process to
  process (addresses between two runs anyway). Nothing may depend on them;
  ``tests/test_clean.py`` compares the records of cases run in reused
  processes with those of fresh ones, and ``runner.run_local(reuse=False)``
  (``--one-case-per-process``) runs every case in a fresh process.

A process whose check fails is not given another case (its worker forks a
fresh one from the clean state); :meth:`CleanState.restore` says why.

Examples
--------
>>> state = CleanState.take()        # in a worker; a process that holds formulas is not reusable
>>> state.reusable == (state.reason is None)
True
"""

from __future__ import annotations

import ctypes
import functools
import gc
import os
import random
import sys
from typing import Any

__all__ = ["CleanState"]

#: Atomic propositions made in the clean state and kept alive (Spot's check of live formulas does
#: not see propositions, so a case should find the names it uses already there).
_COMMON_NAMES = ([chr(c) for c in range(ord("a"), ord("z") + 1)] + [f"p{i}" for i in range(64)]
                 + [f"v{i}" for i in range(64)])

#: BuDDy variables the clean state declares: a case that needs more makes BuDDy declare them (new
#: nodes), and its process is then not reused.
VARIABLES = 64

#: A case process that grew by more than this (resident MiB) since it was forked is not reused.
MAX_GROWTH_MIB = 512


def _loaded(prefix: str) -> list[str]:
    """Paths of the shared libraries mapped into this process whose file name starts with ``prefix``."""
    seen: list[str] = []
    with open("/proc/self/maps") as fh:
        for line in fh:
            parts = line.split()
            if len(parts) >= 6 and os.path.basename(parts[5]).startswith(prefix) and parts[5] not in seen:
                seen.append(parts[5])
    return seen


class _Spot:
    """Spot's formula check and BuDDy's table, reached through the library the bindings use.

    A wheel may map two copies of BuDDy (one unused); the live one is the one
    whose table exists once an automaton is made.
    """

    def __init__(self) -> None:
        import spot

        tables = []
        for path in _loaded("libbddx"):
            try:
                lib = ctypes.CDLL(path)
                for fn in ("bdd_getnodenum", "bdd_getallocnum", "bdd_varnum", "bdd_gbc"):
                    getattr(lib, fn).restype = ctypes.c_int
                tables.append(lib)
            except (OSError, AttributeError):
                continue
        aut = spot.translate("G F tltcheck_probe_p & F G tltcheck_probe_q")
        live = [lib for lib in tables if lib.bdd_getallocnum() > 0]
        del aut
        if len(live) != 1:
            raise LookupError(f"cannot find BuDDy's table in the loaded libraries ({len(live)} found)")
        self.bdd = live[0]
        self.srand = spot.srand
        self.no_formula_alive = _quiet(spot.fnode_instances_check)
        # declared once here, so that a case rarely declares new ones
        if self.bdd.bdd_varnum() < VARIABLES:
            owner = spot.make_bdd_dict()  # any object: only its address is the owner's key
            spot._bdd_dict.register_anonymous_variables(VARIABLES, owner)
            spot._bdd_dict.unregister_all_my_variables(owner)

    def table(self) -> tuple[int, int, int]:
        """(size, variables, live nodes) of BuDDy's table, after a garbage collection."""
        self.bdd.bdd_gbc()
        return self.bdd.bdd_getallocnum(), self.bdd.bdd_varnum(), self.bdd.bdd_getnodenum()


def _quiet(check):
    """``check()`` with file descriptor 2 sent to /dev/null (Spot lists the live formulas on stderr)."""

    @functools.wraps(check)
    def run() -> Any:
        sys.stderr.flush()
        saved = os.dup(2)
        null = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(null, 2)
            return check()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            os.close(null)

    return run


def _own_modules() -> list[str]:
    """Modules whose state can reach a record: tltcheck's and the plug-ins' (loaded from files)."""
    from .. import plugins

    own = [n for n in sys.modules if n == "tltcheck" or n.startswith("tltcheck.")]
    # a plug-in's package is its own too (its module may be one of several)
    roots = {p.module.split(".")[0] for p in plugins._LOADED.values()}
    own += [n for n in sys.modules if n.split(".")[0] in roots and n not in own]
    return own


def _own_types(modules: list[str]) -> tuple[str, ...]:
    return tuple(sorted({"spot", "buddy"} | {m.split(".")[0] for m in modules}))


def _caches(modules: list[str]) -> list:
    """The ``lru_cache`` tables of these modules: module-level functions and methods of their classes."""
    found: dict[int, Any] = {}
    for name in modules:
        for v in list(vars(sys.modules[name]).values()):
            inner = vars(v).values() if isinstance(v, type) and v.__module__ == name else ()
            for o in (v, *inner):
                o = getattr(o, "__func__", o)  # static and class methods
                if isinstance(o, functools._lru_cache_wrapper):
                    found[id(o)] = o
    return list(found.values())


def _containers(modules: list[str]) -> list:
    """The namespaces of these modules and the dicts, lists and sets they hold (registries, tables)."""
    found: dict[int, Any] = {}
    for name in modules:
        d = vars(sys.modules[name])
        found[id(d)] = d
        for v in d.values():
            if type(v) in (dict, list, set):
                found[id(v)] = v
    return list(found.values())


_PAGE_MIB = os.sysconf("SC_PAGE_SIZE") / 2**20


def _resident_mib(fd: int | None = None) -> float:
    """This process's resident size; ``fd``, if given, is ``/proc/self/statm`` opened by this process
    (read again from its start: opening it costs more than the read)."""
    if fd is None:
        with open("/proc/self/statm", "rb") as fh:
            return int(fh.read().split()[1]) * _PAGE_MIB
    return int(os.pread(fd, 128, 0).split()[1]) * _PAGE_MIB


class CleanState:
    """What a clean worker holds (taken once, before it forks any case process).

    Attributes
    ----------
    reusable : bool
        Whether a case process can be brought back to this state after a
        case (False when Spot's internals cannot be reached, or when
        formulas are alive in the clean state: the job or a plug-in holds
        some, and their leak could not be told from theirs).
    reason : str or None
        Why not.
    """

    def __init__(self) -> None:
        self.reusable = False
        self.reason: str | None = None
        self._spot: _Spot | None = None
        self._statm: int | None = None  # /proc/self/statm, opened by the case process (fork_started)

    @classmethod
    def take(cls) -> "CleanState":
        """Bring this process to its clean state and remember it."""
        import numpy as np

        self = cls()
        try:
            self._spot = _Spot()
        except LookupError as exc:
            self.reason = str(exc)
        self._modules = _own_modules()
        self._types = _own_types(self._modules)
        self._caches = _caches(self._modules)
        self._empty()
        random.seed(0)
        np.random.seed(0)
        self._random, self._np_random = random.getstate(), np.random.get_state()
        if self._spot is not None:
            import spot

            self._spot.srand(0)
            # atomic propositions are not seen by Spot's check: the common ones stay alive from here
            self._names = tuple(spot.formula.ap(n) for n in _COMMON_NAMES)
            self._table = self._spot.table()
            if not self._spot.no_formula_alive():
                self.reason = "formulas are alive in the clean worker (the job or a plug-in holds some)"
        self._module_names = set(sys.modules)
        self._sizes = [(c, len(c)) for c in _containers(self._modules)]
        self._start_mib = _resident_mib()
        self.reusable = self.reason is None
        return self

    def _empty(self) -> None:
        for cache in self._caches:
            cache.cache_clear()
        gc.collect()

    def prepare(self) -> None:
        """Just before a case: the generators at their clean states, the collector's generations empty."""
        import numpy as np

        random.setstate(self._random)
        np.random.set_state(self._np_random)
        if self._spot is not None:
            self._spot.srand(0)
        gc.freeze()
        gc.collect()

    def fork_started(self) -> None:
        """In a freshly forked case process: growth is counted from here."""
        # /proc/self names the process that opens it: the case process opens its own
        self._statm = os.open("/proc/self/statm", os.O_RDONLY | os.O_CLOEXEC)
        self._start_mib = _resident_mib(self._statm)

    def restore(self) -> str | None:
        """After a case: empty what the case filled and check this process is back to the clean state.

        Returns None when it is (the process may run another case), or why not.
        """
        if not self.reusable:
            return self.reason
        self._empty()
        spot_ = self._spot
        assert spot_ is not None
        if not spot_.no_formula_alive():
            return "a formula outlived the case"
        table = spot_.table()
        if table != self._table:
            return f"BuDDy's table (size, variables, live nodes) is {table}, not {self._table}"
        left = [o for o in gc.get_objects() if type(o).__module__.startswith(self._types)]
        if left:
            return f"{len(left)} objects outlived the case (one of type {type(left[0]).__qualname__})"
        if len(sys.modules) != len(self._module_names):
            new = sorted(set(sys.modules) - self._module_names)
            return f"the case imported {new[0] if new else 'or removed a module'}"
        for c, n in self._sizes:
            if len(c) != n:
                return "the case added to a module's globals or to a table a module holds"
        if _resident_mib(self._statm) - self._start_mib > MAX_GROWTH_MIB:
            return f"the process grew by more than {MAX_GROWTH_MIB} MiB"
        return None


#: Nodes of the BuDDy table a worker starts with (Spot's own start is 2**19 nodes): the
#: collection that ends every case scans the whole table, and a small one is scanned in a
#: tenth of the time. A case that needs more makes BuDDy grow it (and its process is then
#: not reused).
TABLE_NODES = 1 << 16


def start_buddy(nodes: int = TABLE_NODES) -> bool:
    """Start BuDDy with a table of ``nodes`` nodes before Spot starts it (Spot keeps a table it
    finds running, and sets the rest as it would: cache ratio 40, two variables, growth by
    2**19 nodes, no collection messages). Call it before :mod:`spot` is imported; returns
    whether it did (False when Spot is already loaded or its BuDDy cannot be found)."""
    import importlib.util

    if "spot" in sys.modules:
        return False
    spec = importlib.util.find_spec("spot")
    if spec is None or not spec.submodule_search_locations:
        return False
    package = list(spec.submodule_search_locations)[0]
    # the library the bindings link against (a wheel's copy beside the package), not another copy
    libs = os.path.join(os.path.dirname(package), "spottl.libs")
    names = sorted(n for n in os.listdir(libs) if n.startswith("libbddx")) if os.path.isdir(libs) else []
    if len(names) != 1:
        return False
    lib = ctypes.CDLL(os.path.join(libs, names[0]))
    if lib.bdd_isrunning():
        return False
    if lib.bdd_init(int(nodes), 2) != 0:
        return False
    lib.bdd_setcacheratio(40)
    lib.bdd_setvarnum(2)
    lib.bdd_setmaxincrease(1 << 19)
    lib.bdd_gbc_hook(None)
    return True
