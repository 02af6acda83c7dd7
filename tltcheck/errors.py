"""The single error hierarchy of tltcheck.

Every error the library raises on purpose derives from :class:`TltcheckError`;
each leaf also inherits the built-in a caller would naturally catch, so
``except ValueError`` keeps working for code that does not know tltcheck.
Verdicts (winning sets, violations, "stuck") are never exceptions: they are
returned as records.

Examples
--------
>>> from tltcheck.errors import FormulaError, TltcheckError
>>> issubclass(FormulaError, ValueError) and issubclass(FormulaError, TltcheckError)
True
"""

from __future__ import annotations

__all__ = [
    "TltcheckError",
    "InvalidArgument",
    "ArgumentTypeError",
    "EnvironmentSettingError",
    "SystemFormatError",
    "FormulaError",
    "UnknownPropositionError",
    "ScenarioError",
    "WitnessError",
    "OutputError",
    "SizeLimitError",
    "PluginError",
    "TltcheckWarning",
]


class TltcheckError(Exception):
    """Root of every error raised by tltcheck."""


class InvalidArgument(TltcheckError, ValueError):
    """A function was called with an argument it cannot accept."""


class ArgumentTypeError(InvalidArgument, TypeError):
    """A function was called with an argument of the wrong type (``build_tree(None, ...)``,
    ``n_states=2.5``); the message names the argument. Both ``except TypeError`` and
    ``except ValueError`` catch it, as Hypothesis's ``InvalidArgument`` is caught."""


class EnvironmentSettingError(InvalidArgument):
    """An environment variable (``TLTCHECK_MEMORY_LIMIT_GB``, ``TLTCHECK_MAX_STATES``,
    ``TLTCHECK_CACHE_DIR``, ...) holds a value tltcheck cannot use. A case that
    fails of it is recorded with ``"cause": "environment"`` and run again on
    resume: the error says nothing about the case."""


class SystemFormatError(TltcheckError, ValueError):
    """A system description (file or object) is malformed.

    The message names the source (file), the field and, where it applies,
    the position inside the field.
    """

    def __init__(self, message: str, *, source: str | None = None, field: str | None = None):
        self.source = source
        self.field = field
        parts = []
        if source:
            parts.append(str(source))
        if field:
            parts.append(f"field {field!r}")
        prefix = ": ".join(parts)
        super().__init__(f"{prefix}: {message}" if prefix else message)


class FormulaError(TltcheckError, ValueError):
    """An LTL formula cannot be parsed or is outside the accepted language."""


class UnknownPropositionError(FormulaError):
    """A formula uses an atomic proposition the system does not define."""

    def __init__(self, name: str, known: tuple[str, ...] = ()):
        self.name = name
        known_txt = ", ".join(known) if known else "none"
        super().__init__(f"unknown atomic proposition {name!r} (the system defines: {known_txt})")


class ScenarioError(TltcheckError, ValueError):
    """A scenario, corpus or campaign file is malformed."""


class WitnessError(TltcheckError, ValueError):
    """A witness file is malformed (not: a witness that fails to replay, which is a verdict)."""


class OutputError(TltcheckError, OSError):
    """An output file or directory cannot be written (a missing or read-only
    directory, a file where a directory should be, a full disk). The message
    names the path the caller asked for, not a temporary file."""


class SizeLimitError(TltcheckError, MemoryError):
    """A computation would need more memory than its limit allows; refused
    before anything large is allocated. The message names the sizes and the limit."""


class PluginError(TltcheckError, ImportError):
    """A plug-in (docs/extending.md) cannot be loaded, claims a name another one
    holds, or changed since a run started. The message names the plug-in."""


class TltcheckWarning(UserWarning):
    """Something went wrong that the command works around (a damaged cache entry is
    rebuilt, say). The ``tltcheck`` command prints it as one line,
    ``tltcheck: warning: ...``; from Python it is an ordinary warning."""
