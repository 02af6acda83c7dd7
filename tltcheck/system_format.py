"""The explicit system format ``tltcheck.cts/1``: reading and validation.

A system file is a JSON object::

    {"format": "tltcheck.cts/1", "name": "...",
     "states": 3 | ["hall", ...], "inputs": 2 | ["left", ...],
     "ap": ["a", ...], "labels": {"a": [2, "hall"]},
     "transitions": [[state, input, [successor, ...]], ...],
     "initial": [...]}

States and inputs are counts or lists of names; wherever a state or an input
is expected, an index or a declared name may be given. Every mistake — a
missing or unknown field, a wrong type, an index out of range, an undeclared
name, a second entry for the same (state, input) pair — is one
:class:`~tltcheck.errors.SystemFormatError` that names the file and the field
(``labels.c``, ``transitions[0][2][0]``). :meth:`CTS.to_dict
<tltcheck.system.CTS.to_dict>` writes the format.

Examples
--------
>>> parse_system({"format": "tltcheck.cts/1", "states": 2, "inputs": 1, "ap": [],
...               "transitions": [[0, 0, [1]], [0, 0, [0]]]}, "s.json")
Traceback (most recent call last):
...
tltcheck.errors.SystemFormatError: s.json: field 'transitions[1]': ...
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .arguments import CONTROL
from .errors import SystemFormatError
from .system import CTS, FORMAT_TAG, MAX_PAIRS, _is_int

__all__ = ["parse_system", "read_system", "FIELDS"]


def _count_or_names(data: dict, key: str, source: str) -> tuple[int, list[str] | None]:
    if key not in data:
        raise SystemFormatError("missing required field", source=source, field=key)
    v = data[key]
    if _is_int(v):
        if v < 0:
            raise SystemFormatError(f"must be a non-negative count, got {v}", source=source, field=key)
        return v, None
    if isinstance(v, list):
        for i, s in enumerate(v):
            if not isinstance(s, str):
                raise SystemFormatError(f"names must be strings, got {s!r}", source=source, field=f"{key}[{i}]")
            m = CONTROL.search(s)
            if m is not None:  # it would reach the terminal and the reports as it is
                raise SystemFormatError(f"name {s!r} holds the control character U+{ord(m.group()):04X}",
                                        source=source, field=f"{key}[{i}]")
        if len(set(v)) != len(v):
            dup = next(s for s in v if v.count(s) > 1)
            raise SystemFormatError(f"duplicate name {dup!r}", source=source, field=key)
        return len(v), list(v)
    raise SystemFormatError(f"must be a count or a list of names, got {type(v).__name__}", source=source, field=key)


def _index(v: Any, bound: int, what: str, source: str, fld: str, names: Mapping[str, int] | None = None) -> int:
    """An index in ``[0, bound)``, or a declared name (when ``names`` is given) turned into its index."""
    if isinstance(v, str):
        plural = "states" if what == "state" or what == "successor" else "inputs"
        if names is None:
            raise SystemFormatError(f"{what} {v!r} is a name, but {plural!r} is a count: declare names with "
                                    f"\"{plural}\": [\"...\", ...] or use an index", source=source, field=fld)
        if v not in names:
            known = list(names)
            shown = ", ".join(map(repr, known[:8])) + (", ..." if len(known) > 8 else "")
            raise SystemFormatError(f"unknown {what} name {v!r} (declared: {shown})", source=source, field=fld)
        return names[v]
    if not _is_int(v):
        raise SystemFormatError(f"{what} must be an integer index or a name, got {v!r}", source=source, field=fld)
    if v < 0:
        raise SystemFormatError(f"{what} must be non-negative, got {v}", source=source, field=fld)
    if v >= bound:
        raise SystemFormatError(f"{what} {v} is out of range (there are {bound})", source=source, field=fld)
    return v


#: the fields of a ``tltcheck.cts/1`` record; anything else is a mistake (a typo such as
#: ``"intial"`` would otherwise be ignored silently)
FIELDS = ("format", "name", "states", "inputs", "ap", "labels", "transitions", "initial")


def parse_system(data: Any, source: str) -> CTS:
    """Validate a parsed ``tltcheck.cts/1`` record and build the system; every
    error is a :class:`~tltcheck.errors.SystemFormatError` naming ``source`` and the field."""
    if not isinstance(data, dict):
        raise SystemFormatError(f"the top level must be a JSON object, got {type(data).__name__}", source=source)
    if "format" not in data:
        raise SystemFormatError(f"missing required field (expected {FORMAT_TAG!r})", source=source, field="format")
    if data["format"] != FORMAT_TAG:
        raise SystemFormatError(f"unsupported format tag {data['format']!r} (expected {FORMAT_TAG!r})", source=source, field="format")
    for k in data:
        if k not in FIELDS:
            raise SystemFormatError(f"unknown field (allowed: {', '.join(FIELDS)})", source=source, field=str(k))
    n, state_names = _count_or_names(data, "states", source)
    m, input_names = _count_or_names(data, "inputs", source)
    if n * m > MAX_PAIRS:
        raise SystemFormatError(f"{n} states × {m} inputs = {n * m} pairs is more than tltcheck handles ({MAX_PAIRS})",
                                source=source, field="states")
    from .limits import SizeLimitError, check_size

    try:  # before the labels and the CSR are allocated
        check_size("states", n, "max_states")
        check_size(f"(state, input) pairs ({n} states x {m} inputs)", n * m, "max_system_pairs")
    except SizeLimitError as exc:
        raise SystemFormatError(str(exc), source=source, field="states") from None
    snames = {s: i for i, s in enumerate(state_names)} if state_names is not None else None
    inames = {s: i for i, s in enumerate(input_names)} if input_names is not None else None
    ap = data.get("ap", [])
    if not isinstance(ap, list):
        raise SystemFormatError("must be a list of proposition names", source=source, field="ap")
    seen: set[str] = set()
    for i, a in enumerate(ap):
        if not isinstance(a, str) or not a:
            raise SystemFormatError(f"a proposition name must be a non-empty string, got {a!r}", source=source, field=f"ap[{i}]")
        if CONTROL.search(a):
            raise SystemFormatError(f"proposition name {a!r} holds a control character", source=source, field=f"ap[{i}]")
        if a in seen:
            raise SystemFormatError(f"duplicate proposition name {a!r}", source=source, field=f"ap[{i}]")
        seen.add(a)
    labels = data.get("labels", {})
    if not isinstance(labels, dict):
        raise SystemFormatError("must be an object mapping propositions to lists of states", source=source, field="labels")
    mat = np.zeros((n, len(ap)), dtype=bool)
    for a, states in labels.items():
        if a not in seen:
            raise SystemFormatError(f"proposition {a!r} is not declared in 'ap'", source=source, field=f"labels.{a}")
        if not isinstance(states, list):
            raise SystemFormatError("must be a list of states (indices or names)", source=source, field=f"labels.{a}")
        col = ap.index(a)
        for j, x in enumerate(states):
            mat[_index(x, n, "state", source, f"labels.{a}[{j}]", snames), col] = True
    if "transitions" not in data:
        raise SystemFormatError("missing required field", source=source, field="transitions")
    trans = data["transitions"]
    if not isinstance(trans, list):
        raise SystemFormatError("must be a list of [state, input, [successors]]", source=source, field="transitions")
    src: list[int] = []
    inp: list[int] = []
    dst: list[int] = []
    first: dict[tuple[int, int], int] = {}
    for i, t in enumerate(trans):
        fld = f"transitions[{i}]"
        if not (isinstance(t, list) and len(t) == 3 and isinstance(t[2], list)):
            raise SystemFormatError("must be [state, input, [successors]]", source=source, field=fld)
        x = _index(t[0], n, "state", source, f"{fld}[0]", snames)
        u = _index(t[1], m, "input", source, f"{fld}[1]", inames)
        if (x, u) in first:
            # two entries for one pair would be merged silently; Post(x, u) is one list
            raise SystemFormatError(f"second entry for state {t[0]!r} and input {t[1]!r} (the first is "
                                    f"transitions[{first[x, u]}]): list all successors of a pair in one entry",
                                    source=source, field=fld)
        first[x, u] = i
        for j, y in enumerate(t[2]):
            dst.append(_index(y, n, "state", source, f"{fld}[2][{j}]", snames))
            src.append(x)
            inp.append(u)
    initial = None
    if "initial" in data:
        if not isinstance(data["initial"], list):
            raise SystemFormatError("must be a list of states (indices or names)", source=source, field="initial")
        initial = [_index(x, n, "state", source, f"initial[{j}]", snames) for j, x in enumerate(data["initial"])]
    # the file's stem names a system without a name; a control character in it is escaped, not refused
    stem = CONTROL.sub(lambda c: f"\\x{ord(c.group()):02x}", Path(source).stem)
    name = data.get("name", stem if source and not source.startswith("<") else "system")
    if not isinstance(name, str):
        raise SystemFormatError("must be a string", source=source, field="name")
    if CONTROL.search(name):
        raise SystemFormatError(f"{name!r} holds a control character", source=source, field="name")
    return CTS.from_edges(n, m, src, inp, dst, mat, ap, initial, name, state_names, input_names)


def read_system(path: str | Path) -> CTS:
    """Read a ``tltcheck.cts/1`` JSON file, or a built-in system by name (``example``);
    :func:`tltcheck.system.load_system` is the public name.

    Raises
    ------
    SystemFormatError
        if the file cannot be read, is not JSON, or any field is wrong; the
        message names the file and the field.
    """
    from .resources import resolve

    path = resolve("system", path)  # a path as given, else a built-in system of that name
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise SystemFormatError(f"cannot read file: {exc.strerror or exc}", source=str(path)) from None
    except UnicodeDecodeError:
        raise SystemFormatError("not a UTF-8 text file", source=str(path)) from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise SystemFormatError(f"not valid JSON: {exc.msg} at line {exc.lineno}, column {exc.colno}", source=str(path)) from None
    except RecursionError:
        raise SystemFormatError("not valid JSON: nested too deeply (tltcheck docs limits)", source=str(path)) from None
    except ValueError as exc:  # an integer of more than 4300 digits
        raise SystemFormatError(f"not valid JSON: {exc}", source=str(path)) from None
    return parse_system(data, str(path))
