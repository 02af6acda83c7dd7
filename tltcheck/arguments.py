"""Checking the public API's arguments at the boundary.

The public functions (``CTS``'s constructors and queries, ``load_system``,
``build_tree``, ``TreeController``, ``solve_game``, ``check_closed_loop``,
``simulate``) check their arguments first, with the helpers below, so that a
wrong type or shape is one clear error naming the argument, never an
``AttributeError`` from deep inside or a value silently truncated (``2.5``
states, index ``0.5``). A wrong type raises :class:`ArgumentTypeError`
(a :class:`~tltcheck.errors.TltcheckError` and a ``TypeError``), a wrong value
:class:`~tltcheck.errors.InvalidArgument` (a ``ValueError``).

Examples
--------
>>> count("n_states", 3)
3
>>> count("n_states", 2.5)
Traceback (most recent call last):
...
tltcheck.errors.ArgumentTypeError: n_states must be an integer, not float (2.5)
>>> indices("starts", [0, 2], 3).tolist()
[0, 2]
>>> indices("starts", [0.5], 3)
Traceback (most recent call last):
...
tltcheck.errors.ArgumentTypeError: starts must hold integer state indices, not 0.5
>>> indices("states", [-1], 3)
Traceback (most recent call last):
...
tltcheck.errors.InvalidArgument: states: index -1 is out of range [0, 3)
"""

from __future__ import annotations

import os
import re
from typing import Any, Sequence

import numpy as np

from .errors import ArgumentTypeError, InvalidArgument

__all__ = ["did_you_mean", "type_error", "count", "indices", "system", "formula", "choice", "path", "names", "check_printable",
           "controller", "flag", "CONTROL"]


def did_you_mean(word: str, known: Sequence[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``known`` to a misspelt ``word`` (difflib), or ``""``.

    >>> did_you_mean("room", ["rooms", "fork"])
    " (did you mean 'rooms'?)"
    >>> did_you_mean("zzz", ["rooms"])
    ''
    """
    import difflib

    near = difflib.get_close_matches(str(word), list(known), n=1, cutoff=0.6)
    return f" (did you mean {near[0]!r}?)" if near else ""


def _shown(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def type_error(name: str, value: Any, expected: str) -> ArgumentTypeError:
    """The error for argument ``name`` holding ``value`` where ``expected`` was wanted."""
    kind = type(value).__name__
    shown = "" if value is None else f" ({_shown(value)})"
    return ArgumentTypeError(f"{name} must be {expected}, not {kind}{shown}")


def _is_int(v: Any) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def count(name: str, value: Any) -> int:
    """A non-negative integer (a Python or numpy integer; not a bool, not a float)."""
    if not _is_int(value):
        raise type_error(name, value, "an integer")
    if value < 0:
        raise InvalidArgument(f"{name} must be non-negative, not {int(value)}")
    return int(value)


def indices(name: str, value: Any, bound: int, what: str = "state") -> np.ndarray:
    """A 1-D int64 array of indices in ``[0, bound)`` from a sequence or array of integers
    (floats only when they are whole numbers, as a numpy array of them may be)."""
    if isinstance(value, (str, bytes, dict)) or value is None or np.isscalar(value) and not _is_int(value):
        raise type_error(name, value, f"a sequence of {what} indices")
    if _is_int(value):
        raise type_error(name, value, f"a sequence of {what} indices (for one {what}, [{int(value)}])")
    try:
        arr = np.asarray(value if isinstance(value, np.ndarray) else list(value))
    except (TypeError, ValueError):
        raise type_error(name, value, f"a sequence of {what} indices") from None
    if arr.size == 0:
        return np.zeros(0, dtype=np.int64)
    if arr.ndim != 1:
        raise InvalidArgument(f"{name} must be one-dimensional, not of shape {arr.shape}")
    if arr.dtype.kind == "f":
        bad = ~np.isfinite(arr) | (arr != np.floor(arr))
        if bad.any():
            raise ArgumentTypeError(f"{name} must hold integer {what} indices, not {arr[bad][0].item()!r}")
    elif arr.dtype.kind not in "iu" and not (arr.dtype.kind == "O" and all(_is_int(v) for v in arr)):
        bad = next((v for v in arr.tolist() if not _is_int(v)), arr[0])
        raise ArgumentTypeError(f"{name} must hold integer {what} indices, not {_shown(bad)}")
    out = arr.astype(np.int64)
    if out.min() < 0 or out.max() >= bound:
        v = int(out.min()) if out.min() < 0 else int(out.max())
        raise InvalidArgument(f"{name}: index {v} is out of range [0, {bound})")
    return out


def system(value: Any, name: str = "system") -> Any:
    """A :class:`~tltcheck.system.CTS`."""
    from .system import CTS

    if not isinstance(value, CTS):
        raise type_error(name, value, "a CTS (tltcheck.load_system or CTS.from_edges makes one)")
    return value


def formula(value: Any, name: str = "formula") -> Any:
    """A formula: a string or a ``spot.formula`` (parsed later, with its own errors)."""
    import spot

    if not isinstance(value, (str, spot.formula)):
        raise type_error(name, value, "a string or a spot.formula")
    return value


def choice(name: str, value: Any, choices: Sequence[str]) -> str:
    """One of ``choices`` (strings)."""
    if not isinstance(value, str):
        raise type_error(name, value, f"one of {tuple(choices)}")
    if value not in choices:
        raise InvalidArgument(f"{name} must be one of {tuple(choices)}, not {value!r}")
    return value


def path(value: Any, name: str = "path") -> str | os.PathLike:
    """A file path (``str`` or ``os.PathLike``)."""
    if not isinstance(value, (str, os.PathLike)):
        raise type_error(name, value, "a file path (str or pathlib.Path)")
    return value


#: Characters no name may hold: they would reach a terminal or a report as they are (ESC
#: starts a terminal escape sequence; NUL and BEL are not text).
CONTROL = re.compile("[\x00-\x1f\x7f-\x9f]")


def check_printable(name: str, text: str, what: str = "name") -> None:
    """Refuse a control character in ``text`` (the value of ``name``), naming it."""
    m = CONTROL.search(text)
    if m is not None:
        raise InvalidArgument(f"{name}: {what} {text!r} holds the control character U+{ord(m.group()):04X}")


def names(name: str, value: Any, n: int | None = None, what: str = "name") -> tuple[str, ...]:
    """Distinct, non-empty strings without control characters (``n`` of them when given)."""
    if isinstance(value, (str, bytes)) or value is None:
        raise type_error(name, value, f"a sequence of {what}s (strings)")
    try:
        out = tuple(value)
    except TypeError:
        raise type_error(name, value, f"a sequence of {what}s (strings)") from None
    for i, v in enumerate(out):
        if not isinstance(v, str):
            raise type_error(f"{name}[{i}]", v, f"a {what} (a string)")
        if not v:
            raise InvalidArgument(f"{name}[{i}]: a {what} must not be empty")
    if CONTROL.search("".join(out)):  # one scan of all of them; then find which
        i = next(i for i, v in enumerate(out) if CONTROL.search(v))
        check_printable(f"{name}[{i}]", out[i], what)
    if len(set(out)) != len(out):
        dup = next(v for v in out if out.count(v) > 1)
        raise InvalidArgument(f"{name}: duplicate {what} {dup!r}")
    if n is not None and len(out) != n:
        raise InvalidArgument(f"{name} must have {n} entries, not {len(out)}")
    return out


def controller(value: Any, sys_: Any, name: str = "controller") -> Any:
    """An object with the controller protocol's methods, built for a system of the shape of ``sys_``
    (when it says which system it was built for)."""
    for m in ("initial_memory", "control", "update"):
        if not callable(getattr(value, m, None)):
            raise type_error(name, value, "a controller (initial_memory, control, update: tltcheck.TreeController)")
    own = getattr(value, "system", None)
    from .system import CTS

    if isinstance(own, CTS) and own is not sys_ and (own.n_states, own.n_inputs) != (sys_.n_states, sys_.n_inputs):
        raise InvalidArgument(f"{name} was built for a system of {own.n_states} states and {own.n_inputs} inputs "
                              f"({own.name!r}), not this one of {sys_.n_states} and {sys_.n_inputs} ({sys_.name!r})")
    return value


def flag(name: str, value: Any) -> bool:
    """A bool (numpy's too)."""
    if not isinstance(value, (bool, np.bool_)):
        raise type_error(name, value, "True or False")
    return bool(value)
