"""The built-in corpus: the systems, scenarios, corpora, campaigns and adaptive
scenarios that ship with tltcheck.

The repository keeps them as data in its top-level ``corpus/`` directory; an
installed tltcheck carries the same files as package data
(``tltcheck/_corpus/``, mapped from ``corpus/`` when the wheel is built), and
an editable install or a source checkout reads ``corpus/`` itself. Either way
a bare name such as ``lane_change`` or ``small`` resolves from any directory:

>>> resolve("scenario", "lane_change").name
'lane_change.toml'
>>> sorted(builtin("corpus"))
['small', 'whole']
>>> resolve("corpus", "no_such_thing")
Traceback (most recent call last):
...
tltcheck.errors.ScenarioError: no_such_thing: no such corpus file, nor a built-in corpus of that name (built in: small, whole; see tltcheck corpus list)
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

from .errors import ScenarioError, SystemFormatError, TltcheckError

__all__ = ["KINDS", "corpus_root", "builtin", "resolve", "listing", "SCHEMA_KINDS", "schema", "docs_root",
           "doc_topics", "doc_text"]

#: kind -> (folder under corpus/, what it is, the error a failed lookup raises)
KINDS: dict[str, tuple[str, str, type[TltcheckError]]] = {
    "system": ("systems", "explicit systems (tltcheck.cts/1)", SystemFormatError),
    "scenario": ("scenarios", "continuous-dynamics scenarios (tltcheck.scenario/1)", ScenarioError),
    "adaptive": ("adaptive", "adaptive case studies of tltcheck run (tltcheck.adaptive/1)", ScenarioError),
    "corpus": ("compare", "comparison corpora of tltcheck compare (tltcheck.corpus/1)", ScenarioError),
    "campaign": ("campaigns", "soundness campaigns of tltcheck campaign", ScenarioError),
}

_SUFFIXES = (".toml", ".json")


def corpus_root() -> Path:
    """The directory that holds the built-in corpus.

    An installed wheel has it at ``tltcheck/_corpus``; a source checkout (and
    an editable install, which imports from one) at ``corpus/`` beside the
    package.
    """
    here = Path(__file__).resolve().parent
    for cand in (here / "_corpus", here.parent / "corpus"):
        if (cand / "scenarios").is_dir():
            return cand
    spec = importlib.util.find_spec("tltcheck._corpus")  # e.g. an editable install's own mapping
    for loc in (spec.submodule_search_locations or []) if spec else []:
        if (Path(loc) / "scenarios").is_dir():
            return Path(loc)
    raise TltcheckError(f"the built-in corpus is missing (looked in {here / '_corpus'} and {here.parent / 'corpus'}); "
                        "reinstall tltcheck")


def builtin(kind: str) -> dict[str, Path]:
    """The built-in files of one kind, by name (the file name without its suffix)."""
    folder = corpus_root() / KINDS[kind][0]
    out: dict[str, Path] = {}
    for p in sorted(folder.iterdir()) if folder.is_dir() else []:
        if p.suffix in _SUFFIXES and p.is_file():
            out.setdefault(p.stem, p)
    return out


def resolve(kind: str, name_or_path: str | Path, also: tuple[str, ...] = ()) -> Path:
    """A path as given if that file exists or it names a folder, else the
    built-in file of that name (``lane_change``, ``small.toml``).

    ``also`` names further kinds the caller accepts (``check`` takes a system or
    a scenario): a name of any of them resolves, and the error lists them all.
    A name that is unknown gets the closest built-in name as a hint, of any
    kind, each reported as what it is:

    >>> resolve("scenario", "room", also=("system",))
    Traceback (most recent call last):
    ...
    tltcheck.errors.ScenarioError: room: no such scenario or system file, nor a built-in scenario or system of that name (did you mean the built-in system 'rooms'?) (built-in scenarios: dcdc, example1_workspace, lane_change, lane_change_fine, vehicle_maze; systems: either, example, example1_grid, fork, revisit, rooms, split; see tltcheck corpus list)
    >>> resolve("corpus", "rooms")
    Traceback (most recent call last):
    ...
    tltcheck.errors.ScenarioError: rooms: no such corpus file, nor a built-in corpus of that name (rooms is a built-in system, not a corpus) (built in: small, whole; see tltcheck corpus list)

    Raises
    ------
    TltcheckError
        (the kind's own error class) naming what was looked for and what is built in.
    """
    p = Path(name_or_path)
    if p.is_file() or p.parent != Path("."):
        return p  # a path (one with a folder is never a name): the reader reports a missing file
    kinds = (kind, *[k for k in also if k != kind])
    stem = p.name[: -len(p.suffix)] if p.suffix in _SUFFIXES else p.name
    for k in kinds:
        known = builtin(k)
        if stem in known:
            return known[stem]
    what, err = " or ".join(kinds), KINDS[kind][2]
    raise err(f"{name_or_path}: no such {what} file, nor a built-in {what} of that name"
              f"{_hint(stem, kinds)} ({_builtin_text(kinds)}see tltcheck corpus list)")


#: how each kind is named in a sentence, in the plural
_PLURAL = {"system": "systems", "scenario": "scenarios", "adaptive": "adaptive case studies",
           "corpus": "corpora", "campaign": "campaigns"}


_SINGULAR = {"adaptive": "adaptive case study"}


def _builtin_text(kinds: tuple[str, ...]) -> str:
    if len(kinds) == 1:
        known = builtin(kinds[0])
        return f"built in: {', '.join(known)}; " if known else ""
    parts = [f"{_PLURAL[k]}: {', '.join(builtin(k))}" for k in kinds if builtin(k)]
    return f"built-in {'; '.join(parts)}; " if parts else ""


def _hint(stem: str, kinds: tuple[str, ...]) -> str:
    """The same name as a built-in of another kind, or else the closest built-in name of
    any kind (those the caller accepts first), each said as what it is."""
    import difflib

    for k in KINDS:
        if k not in kinds and stem in builtin(k):
            want = _SINGULAR.get(kinds[0], kinds[0])
            return f" ({stem} is a built-in {_SINGULAR.get(k, k)}, not a{'n' if want[0] in 'aeiou' else ''} {want})"
    ordered = list(kinds) + [k for k in KINDS if k not in kinds]
    names = [(n, k) for k in ordered for n in builtin(k)]
    near = difflib.get_close_matches(stem, [n for n, _ in names], n=1, cutoff=0.6)
    if not near:
        return ""
    k = next(k for n, k in names if n == near[0])
    return f" (did you mean the built-in {_SINGULAR.get(k, k)} {near[0]!r}?)"


def listing() -> dict[str, dict]:
    """What is built in, as a JSON-ready record (``tltcheck corpus list --json``)."""
    root = corpus_root()
    return {"root": str(root),
            "kinds": {k: {"folder": folder, "description": desc,
                          "names": {n: str(p.relative_to(root)) for n, p in builtin(k).items()}}
                      for k, (folder, desc, _) in KINDS.items()}}


#: the file formats with a JSON Schema shipped in the package (``tltcheck/schemas/KIND.schema.json``)
SCHEMA_KINDS = ("system", "scenario", "corpus", "campaign", "adaptive", "witness", "record")


def schema(kind: str) -> dict:
    """The JSON Schema (draft 2020-12) of one file format, as shipped in the package.

    The loaders check more than a schema can say (that a formula parses, that a
    grid's extent is a whole number of cells); a file the schema rejects is
    rejected by its loader too (tests/test_schemas.py).

    Examples
    --------
    >>> schema("scenario")["properties"]["format"]
    {'const': 'tltcheck.scenario/1'}
    >>> schema("rocket")
    Traceback (most recent call last):
    ...
    tltcheck.errors.InvalidArgument: no schema for 'rocket'; kinds: system, scenario, corpus, campaign, adaptive, witness, record
    """
    import json

    from .errors import InvalidArgument

    if kind not in SCHEMA_KINDS:
        raise InvalidArgument(f"no schema for {kind!r}; kinds: {', '.join(SCHEMA_KINDS)}")
    return json.loads((Path(__file__).resolve().parent / "schemas" / f"{kind}.schema.json").read_text(encoding="utf-8"))


def docs_root() -> Path:
    """The directory of the docs: ``tltcheck/_docs`` in an installed wheel, ``docs/`` beside the
    package in a source checkout or an editable install (as :func:`corpus_root`)."""
    here = Path(__file__).resolve().parent
    for cand in (here / "_docs", here.parent / "docs"):
        if (cand / "cli.md").is_file():
            return cand
    spec = importlib.util.find_spec("tltcheck._docs")
    for loc in (spec.submodule_search_locations or []) if spec else []:
        if (Path(loc) / "cli.md").is_file():
            return Path(loc)
    raise TltcheckError(f"the docs are missing (looked in {here / '_docs'} and {here.parent / 'docs'}); "
                        "reinstall tltcheck")


def doc_topics() -> dict[str, tuple[Path, str]]:
    """Every page of the docs by topic (its file name without ``.md``): ``(path, title)``, the
    title its first heading.

    >>> doc_topics()["limits"][1]
    'Limits: nothing lost, nothing mixed, nothing unbounded'
    """
    out = {}
    for p in sorted(docs_root().glob("*.md")):
        first = next((ln for ln in p.read_text(encoding="utf-8").splitlines() if ln.startswith("# ")), "# " + p.stem)
        out[p.stem] = (p, first[2:].strip())
    return out


def doc_text(topic: str) -> str:
    """The text of one page (``limits``, ``semantics``, ...); an unknown topic is an
    :class:`~tltcheck.errors.InvalidArgument` listing them, with the closest as a hint.

    >>> doc_text("limits").startswith("# Limits")
    True
    >>> doc_text("limit")
    Traceback (most recent call last):
    ...
    tltcheck.errors.InvalidArgument: no such topic 'limit' (did you mean 'limits'?); topics: abstraction, adaptive, architecture, campaigns, checker, cli, decisions, extending, findings, game, limits, reports, rules, scenarios, semantics, testing
    """
    from .arguments import did_you_mean
    from .errors import InvalidArgument

    topics = doc_topics()
    name = str(topic).removesuffix(".md").removeprefix("docs/")
    if name not in topics:
        raise InvalidArgument(f"no such topic {topic!r}{did_you_mean(name, list(topics))}; "
                              f"topics: {', '.join(topics)}")
    return topics[name][0].read_text(encoding="utf-8")
