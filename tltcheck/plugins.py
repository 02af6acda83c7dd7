"""Plug-ins: a user's own dynamics models, campaign properties and rule sets (docs/extending.md).

One mechanism loads the three kinds. A plug-in is a Python module whose
import registers names with the public decorators
(:func:`tltcheck.register_model`, :func:`tltcheck.register_property`,
:func:`tltcheck.register_rules`). It is found two ways:

- an installed distribution's *entry point* in the group ``tltcheck.models``,
  ``tltcheck.properties`` or ``tltcheck.rules``; the entry point's name is the
  name it provides (``damped2d = "mypkg.models"``), so nothing is imported
  until a command asks for that name (or ``tltcheck plugins`` lists them);
- explicitly: ``--plugin MODULE_OR_FILE`` on every command, or
  ``plugins = [...]`` in a scenario, corpus, campaign or adaptive case-study
  file (a path ending in ``.py`` is a file, relative to the file that names
  it; anything else is a module name).

Every plug-in loaded in a process is remembered with its *version*: the
distribution's version for an entry point, else ``sha256:`` and a content
hash of the file (of every ``.py`` file under a package). The runner sends
the list to every case process, which loads the same plug-ins before its
first case and refuses one whose version changed
(:func:`load_recorded`); the results store puts the names and versions
into its fingerprint (:func:`fingerprint_records`), so resuming with a
changed plug-in is refused naming it.

This module is ground: it imports no registry. A registry (the models of
:mod:`tltcheck.abstraction.dynamics`, ...) asks :func:`loading` which plug-in is
being imported when a name registers, and :func:`find_entry_point` for a
name it does not know.

Examples
--------
>>> import pathlib, tempfile
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> _ = (d / "hello.py").write_text("GREETING = 'hi'\\n")
>>> p = load(str(d / "hello.py"))
>>> p.name, p.kind, p.version.startswith("sha256:")
('hello', 'file', True)
>>> load(str(d / "hello.py")) is p          # loaded once per process
True
>>> load(str(d / "missing.py"))
Traceback (most recent call last):
...
tltcheck.errors.PluginError: plug-in .../missing.py: no such file
"""

from __future__ import annotations

import hashlib
import importlib
import sys
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Iterator, Mapping

from .errors import PluginError

__all__ = [
    "KINDS",
    "GROUPS",
    "NOUNS",
    "Plugin",
    "load",
    "load_many",
    "load_recorded",
    "load_listed",
    "loaded",
    "loading",
    "records",
    "fingerprint_records",
    "find_entry_point",
    "entry_point_names",
    "load_entry_points",
    "origin_text",
    "claim",
    "plugin_of",
]

#: The kinds of plug-in and the module holding each kind's registry (imported
#: lazily, by name, only where a listing needs every kind: the ground imports none).
KINDS = {"models": "tltcheck.abstraction.dynamics", "properties": "tltcheck.harness.properties",
         "rules": "tltcheck.tlt.rules"}
#: The entry-point group of each kind.
GROUPS = {kind: f"tltcheck.{kind}" for kind in KINDS}
#: What one name of each kind is called in messages.
NOUNS = {"models": "model", "properties": "property", "rules": "rule set"}

#: a package plug-in hashes at most this many bytes of source (a plug-in is code, not data)
_MAX_HASHED = 64 * 2**20


@dataclass(frozen=True)
class Plugin:
    """A loaded plug-in.

    Attributes
    ----------
    name : str
        The file's stem, the module's name, or for an entry point its module's name.
    kind : {"file", "module", "entry point"}
    spec : str
        How it is loaded again: the absolute path of a file, a module name, or
        ``group:name`` of an entry point.
    version : str
        The distribution's version (entry points), else ``sha256:`` and 16 hex digits.
    module : str
        The name of the imported module in :data:`sys.modules`.
    origin : str
        For people: where it came from.
    """

    name: str
    kind: str
    spec: str
    version: str
    module: str
    origin: str

    def record(self) -> dict:
        """The plug-in as a JSON record (what case processes receive and metadata files keep)."""
        return {"name": self.name, "kind": self.kind, "spec": self.spec, "version": self.version,
                "origin": self.origin}


_LOADED: dict[str, Plugin] = {}   # by spec
_LOADING: list[Plugin] = []       # the plug-ins being imported, innermost last
_EP_CACHE: dict[str, list] = {}   # group -> its entry points (the metadata scan is done once)


# ----------------------------------------------------------------- versions
def _hash_files(paths: Iterable[Path], root: Path) -> str:
    h = hashlib.sha256()
    total = 0
    for p in sorted(paths):
        data = p.read_bytes()
        total += len(data)
        if total > _MAX_HASHED:
            raise PluginError(f"plug-in {root}: more than {_MAX_HASHED // 2**20} MiB of source to hash")
        h.update(str(p.relative_to(root)).encode() + b"\0" + data + b"\0")
    return "sha256:" + h.hexdigest()[:16]


def _file_version(path: Path) -> str:
    return "sha256:" + hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def _module_version(origin: str | None) -> str:
    """Content hash of a module's source: its file, or every ``.py`` file of its package."""
    if not origin or not Path(origin).is_file():
        return "unversioned"  # a namespace package, or a module built into the interpreter
    f = Path(origin)
    if f.name == "__init__.py":
        return _hash_files(f.parent.rglob("*.py"), f.parent)
    return _file_version(f)


# ------------------------------------------------------------------ loading
@contextmanager
def _importing(plugin: Plugin) -> Iterator[None]:
    _LOADING.append(plugin)
    try:
        yield
    finally:
        _LOADING.pop()


def loading() -> Plugin | None:
    """The plug-in being imported right now (registries record it as a name's origin), or None."""
    return _LOADING[-1] if _LOADING else None


def _fail(what: str, exc: BaseException) -> PluginError:
    msg = str(exc) if isinstance(exc, PluginError) else f"{type(exc).__name__}: {exc}"
    if isinstance(exc, SyntaxError) and exc.lineno:
        msg = f"SyntaxError: {exc.msg} (line {exc.lineno})"
    return PluginError(f"plug-in {what}: {msg}")


def _load_file(path: Path) -> Plugin:
    if not path.is_file():
        raise PluginError(f"plug-in {path}: no such file")
    import importlib.util

    stem = path.stem
    module = f"tltcheck_plugin_{stem}"
    for other in _LOADED.values():
        if other.module == module:  # two files of one stem would share one module name
            raise PluginError(f"plug-in {path}: another plug-in file of the name {stem!r} is loaded "
                              f"({other.spec}); rename one of them")
    try:
        version = _file_version(path)
    except OSError as exc:
        raise PluginError(f"plug-in {path}: cannot read file: {exc.strerror or exc}") from None
    plugin = Plugin(stem, "file", str(path), version, module, f"file {path}")
    spec = importlib.util.spec_from_file_location(module, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[module] = mod
    try:
        with _importing(plugin):
            spec.loader.exec_module(mod)
    except BaseException as exc:
        sys.modules.pop(module, None)
        if isinstance(exc, (KeyboardInterrupt, SystemExit)):
            raise
        raise _fail(str(path), exc) from None
    return plugin


def _load_module(name: str) -> Plugin:
    import importlib.util

    if not all(part.isidentifier() for part in name.split(".")):
        raise PluginError(f"plug-in {name!r}: not a module name (a file must end in .py)")
    try:  # found (and versioned) before it is imported: what it registers names this version
        found = importlib.util.find_spec(name)
    except (ImportError, ValueError) as exc:
        raise _fail(name, exc) from None
    if found is None:
        raise PluginError(f"plug-in {name}: no module named {name!r} (a file must end in .py)")
    try:
        version = _module_version(found.origin)
    except OSError as exc:
        raise PluginError(f"plug-in {name}: cannot read its source: {exc.strerror or exc}") from None
    plugin = Plugin(name, "module", name, version, name, f"module {name} ({found.origin or 'namespace'})")
    try:
        with _importing(plugin):
            importlib.import_module(name)
    except BaseException as exc:
        if isinstance(exc, (KeyboardInterrupt, SystemExit)):
            raise
        raise _fail(name, exc) from None
    return plugin


def load(spec: str, base: str | Path | None = None) -> Plugin:
    """Load one plug-in: a ``.py`` file (relative to ``base``, a directory) or a module name.

    Loading the same plug-in again returns the first :class:`Plugin`.

    Raises
    ------
    PluginError
        one line naming the plug-in and the error of its import.
    """
    if not isinstance(spec, str) or not spec.strip():
        raise PluginError(f"plug-in {spec!r}: must be a module name or the path of a .py file")
    if spec.endswith(".py") or "/" in spec:
        path = Path(spec).expanduser()
        if not path.is_absolute() and base is not None:
            path = Path(base) / path
        key = str(path.resolve())
        if key not in _LOADED:
            _LOADED[key] = _load_file(Path(key))
        return _LOADED[key]
    if spec not in _LOADED:
        _LOADED[spec] = _load_module(spec)
    return _LOADED[spec]


def load_many(specs: Iterable[str], base: str | Path | None = None) -> list[Plugin]:
    """:func:`load` each of ``specs`` in order."""
    return [load(s, base) for s in specs]


def load_listed(value: Any, source: str, base: str | Path | None = None) -> list[Plugin]:
    """Load the ``plugins = [...]`` field of a data file ``source`` (paths relative to ``base``).

    Raises
    ------
    ScenarioError
        if the field is not a list of strings.
    PluginError
        naming the file, the field's entry and the plug-in, if one fails to load.

    Examples
    --------
    >>> load_listed("x.py", "demo.toml")
    Traceback (most recent call last):
    ...
    tltcheck.errors.ScenarioError: demo.toml: field 'plugins': must be a list of module names or .py files, got 'x.py'
    """
    from .errors import ScenarioError

    if not isinstance(value, list) or not all(isinstance(v, str) and v.strip() for v in value):
        raise ScenarioError(f"{source}: field 'plugins': must be a list of module names or .py files, got {value!r}")
    out = []
    for i, spec in enumerate(value):
        try:
            out.append(load(spec, base))
        except PluginError as exc:
            raise PluginError(f"{source}: field 'plugins[{i}]': {exc}") from None
    return out


def load_recorded(recs: Iterable[Mapping]) -> None:
    """Load the plug-ins another process loaded (their :meth:`Plugin.record`), in order,
    and refuse any whose version is not the recorded one (how case processes start)."""
    for rec in recs:
        if rec.get("kind") == "entry point":
            group, _, name = str(rec["spec"]).partition(":")
            kind = next((k for k, g in GROUPS.items() if g == group), None)
            p = _load_entry_point(kind, name) if kind else None
        else:
            p = load(str(rec["spec"]))
        if p is None or p.version != rec.get("version"):
            now = p.version if p is not None else "not found"
            raise PluginError(f"plug-in {rec.get('name')}: changed since the run started "
                              f"(version {rec.get('version')}, now {now})")


def _forget(plugin: Plugin) -> None:
    """Drop ``plugin`` from the loaded list (tests only: what it registered stays registered)."""
    _LOADED.pop(next((k for k, v in _LOADED.items() if v is plugin), ""), None)


def loaded() -> list[Plugin]:
    """The plug-ins loaded in this process, in load order."""
    return list(_LOADED.values())


def records() -> list[dict]:
    """:meth:`Plugin.record` of every loaded plug-in, in load order."""
    return [p.record() for p in _LOADED.values()]


def fingerprint_records() -> list[list[str]]:
    """``[name, version]`` of every loaded plug-in, sorted: the part of a fingerprint that
    names them (not their paths, so a clone elsewhere has the same fingerprint)."""
    return sorted([p.name, p.version] for p in _LOADED.values())


def origin_text(origin: Any) -> str:
    """How a registry's recorded origin (a :class:`Plugin`, or a module name) reads."""
    if isinstance(origin, Plugin):
        return f"plug-in {origin.name} ({origin.origin}, {origin.version})"
    if isinstance(origin, str) and (origin == "tltcheck" or origin.startswith("tltcheck.")):
        return "tltcheck (built in)"
    return f"module {origin}"


def claim(registry: dict, origins: dict, what: str, name: str, obj: Any) -> None:
    """Register ``obj`` under ``name`` in a kind's ``registry`` (every registry does it here),
    recording its origin: the plug-in being loaded, else the defining module.

    The same definition registered again (a module imported anew) replaces
    itself; any other object under a taken name is an error.

    Raises
    ------
    PluginError
        naming both claimants.

    Examples
    --------
    >>> reg, orig = {}, {}
    >>> f, g = (lambda: 1), (lambda: 2)
    >>> f.__module__, g.__module__, g.__qualname__ = "mine", "theirs", "g"
    >>> claim(reg, orig, "property", "p", f); claim(reg, orig, "property", "p", f)
    >>> claim(reg, orig, "property", "p", g)
    Traceback (most recent call last):
    ...
    tltcheck.errors.PluginError: module theirs: property 'p' is already registered by module mine
    """
    module = getattr(obj, "__module__", None) or "?"
    # tltcheck's own names register when a plug-in's import first imports their module:
    # they are built in all the same
    builtin = module == "tltcheck" or module.startswith("tltcheck.")
    here = module if builtin else (loading() or module)
    old = registry.get(name)
    if old is not None and old is not obj:
        same = (getattr(old, "__module__", None), getattr(old, "__qualname__", None)) == (
            module, getattr(obj, "__qualname__", None))
        if not same:
            who = origin_text(here)
            raise PluginError(f"{who}: {what} {name!r} is already registered by {origin_text(origins.get(name))}")
    registry[name] = obj
    origins[name] = here


def plugin_of(origins: Mapping, name: str) -> Plugin | None:
    """The plug-in a registered name came from, or None (built in, or registered from Python)."""
    o = origins.get(name)
    return o if isinstance(o, Plugin) else None


# ------------------------------------------------------------- entry points
def _entry_points(group: str) -> list:
    if not _EP_CACHE:  # one scan of the installed distributions' metadata for the three groups
        from importlib.metadata import entry_points

        found = entry_points()
        for g in GROUPS.values():
            _EP_CACHE[g] = sorted(found.select(group=g), key=lambda ep: (ep.name, ep.value))
    return _EP_CACHE[group]


def entry_point_names(kind: str) -> list[str]:
    """The names that installed distributions provide for ``kind`` (nothing is imported)."""
    return sorted({ep.name for ep in _entry_points(GROUPS[kind])})


def _ep_dist(ep) -> tuple[str, str]:
    dist = getattr(ep, "dist", None)
    if dist is None:
        return "unknown distribution", "unversioned"
    return dist.metadata["Name"] or "unknown distribution", dist.version or "unversioned"


def _load_entry_point(kind: str, name: str) -> Plugin | None:
    group = GROUPS[kind]
    eps = [ep for ep in _entry_points(group) if ep.name == name]
    if not eps:
        return None
    if len(eps) > 1:
        who = ", ".join(f"{_ep_dist(ep)[0]} ({ep.value})" for ep in eps)
        raise PluginError(f"two plug-ins claim the {NOUNS[kind]} name {name!r}: entry points of {who}; "
                          "uninstall one of them")
    ep = eps[0]
    spec = f"{group}:{name}"
    if spec in _LOADED:
        return _LOADED[spec]
    dist, version = _ep_dist(ep)
    module = ep.value.partition(":")[0].strip()
    plugin = Plugin(module, "entry point", spec, version, module, f"entry point {spec} of {dist} {version}")
    try:
        with _importing(plugin):
            ep.load()
    except BaseException as exc:
        if isinstance(exc, (KeyboardInterrupt, SystemExit)):
            raise
        raise _fail(f"{spec} ({dist} {version})", exc) from None
    _LOADED[spec] = plugin
    return plugin


def find_entry_point(kind: str, name: str) -> Plugin | None:
    """Load the installed entry point that provides ``name`` for ``kind``, if there is one.

    Registries call this for a name they do not know; afterwards the name is
    registered (or the registry says that the plug-in did not register it).

    Raises
    ------
    PluginError
        if two distributions claim the name, or the entry point fails to import.
    """
    return _load_entry_point(kind, name)


def load_entry_points(kind: str) -> list[Plugin]:
    """Load every installed entry point of ``kind`` (``tltcheck plugins`` lists them)."""
    return [p for p in (_load_entry_point(kind, n) for n in entry_point_names(kind)) if p is not None]
