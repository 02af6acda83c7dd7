"""Text of the reports: escaping, rounding and wording (no Python reprs reach a page).

Every number a report prints goes through one of these functions, so that it
is rounded to what it means: counts with thousands separators, fractions as
percentages or to three significant digits, times in s/ms/µs, and the speed
ratio as a sentence ("tree 4.7× faster").

The palette is Okabe and Ito's (distinguishable under the common forms of
colour blindness); :data:`VERDICT_COLOUR` maps each verdict to one of its
colours and :data:`VERDICT_TEXT` to a text colour readable on it.

Examples
--------
>>> speed_words(0.2136)
'tree 4.7× faster'
>>> speed_words(3.0)
'tree 3× slower'
>>> num(0.123456), num(1234567), num(1.0)
('0.123', '1,234,567', '1')
>>> pct(3, 7), seconds(0.000123), seconds(2.5)
('42.9%', '123 µs', '2.5 s')
>>> counts_text({"holds": 2232, "violated": 3})
'holds 2,232, violated 3'
>>> e('<script>')
'&lt;script&gt;'
"""

from __future__ import annotations

import html
import math
import re
from typing import Any, Mapping

__all__ = ["e", "num", "pct", "seconds", "speed_words", "counts_text", "statuses_text", "OKABE_ITO", "VERDICTS", "VERDICT_COLOUR",
           "VERDICT_TEXT", "phi_key"]

#: Okabe–Ito: orange, sky blue, bluish green, yellow, blue, vermillion, reddish purple, black.
OKABE_ITO = ["#E69F00", "#56B4E9", "#009E73", "#F0E442", "#0072B2", "#D55E00", "#CC79A7", "#000000"]
#: Verdicts, worst first.
VERDICTS = ("violated", "over-claims", "stuck", "sound")
VERDICT_COLOUR = {"violated": "#CC79A7", "over-claims": "#D55E00", "stuck": "#E69F00", "sound": "#009E73",
                  "holds": "#009E73", "skipped": "#999999", "error": "#000000", "timeout": "#000000"}
VERDICT_TEXT = {"violated": "#000", "over-claims": "#fff", "stuck": "#000", "sound": "#fff", "holds": "#fff",
                "skipped": "#000", "error": "#fff", "timeout": "#fff"}


#: Control characters but tab, newline and carriage return (the text's own layout).
_CONTROL = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x9f]")


def visible(s: Any) -> str:
    r"""``s`` as text with control characters (NUL, BEL, ESC, ...) written as escapes: a record
    edited by hand or of an older version may hold them, and a report shows, never sends, them.

    >>> visible("a\x1b[31m\x00")
    'a\\x1b[31m\\x00'
    """
    text = str(s)
    return _CONTROL.sub(lambda m: f"\\x{ord(m.group()):02x}", text) if _CONTROL.search(text) else text


def e(s: Any) -> str:
    """Escape text for HTML content and attributes (control characters made visible first)."""
    return html.escape(visible(s), quote=True)


def num(x: Any, digits: int = 3) -> str:
    """A count with thousands separators, or a real to ``digits`` significant digits; ``–`` for none."""
    if x is None:
        return "–"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        return f"{x:,}"
    x = float(x)
    if not math.isfinite(x):
        return str(x)
    if x == int(x) and abs(x) < 1e15:
        return f"{int(x):,}"
    return f"{x:.{digits}g}"


def pct(part: float, whole: float, digits: int = 1) -> str:
    """``part / whole`` as a percentage (``–`` when ``whole`` is 0)."""
    if not whole:
        return "–"
    return f"{100.0 * part / whole:.{digits}f}%"


def seconds(s: float | None) -> str:
    """A duration in s, ms or µs, three significant digits."""
    if s is None:
        return "–"
    s = float(s)
    if s >= 1 or s == 0:
        return f"{s:.3g} s"
    if s >= 1e-3:
        return f"{s * 1e3:.3g} ms"
    return f"{s * 1e6:.3g} µs"


def speed_words(ratio: float | None) -> str:
    """The median time ratio tree / automaton as words: ``tree N× faster`` or ``tree N× slower``."""
    if ratio is None or ratio <= 0:
        return "no timings"
    if abs(ratio - 1) < 0.05:
        return "tree and automaton equally fast"
    if ratio < 1:
        return f"tree {1 / ratio:.2g}× faster"
    return f"tree {ratio:.2g}× slower"


def counts_text(counts: Mapping[str, int]) -> str:
    """``holds 2,232, violated 3`` (``none`` when empty)."""
    return ", ".join(f"{k} {num(v)}" for k, v in counts.items()) or "none"


def statuses_text(counts: Mapping[str, int]) -> str:
    """Case statuses as text: a record's status ``ok`` is said ``ran`` (the case ran to its end,
    whatever its verdict: docs/cli.md), the others as they are.

    >>> statuses_text({"ok": 2232, "timeout": 3})
    'ran 2,232, timeout 3'
    """
    return counts_text({("ran" if k == "ok" else k): v for k, v in counts.items()})


_SUB = str.maketrans("0123456789", "₀₁₂₃₄₅₆₇₈₉")


def phi_key(i: int) -> str:
    """``φ₀``, ``φ₁``, …: the short names of tasks in figures (with a key beside them)."""
    return "φ" + str(i).translate(_SUB)
