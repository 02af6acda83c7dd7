"""Plug-ins (docs/extending.md): one loader for models, properties and rule sets, found by
entry points, ``--plugin`` and ``plugins = [...]``; versions in records and fingerprints."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from tltcheck import plugins
from tltcheck.abstraction import dynamics
from tltcheck.cli import build_parser, main
from tltcheck.errors import PluginError, ScenarioError
from tltcheck.harness import properties
from tltcheck.tlt import rules

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples" / "plugins"

MODEL = """
import tltcheck

@tltcheck.register_model
class {cls}(tltcheck.GrowthBoundModel):
    name = "{name}"
    state_dim = 1
    input_dim = 1

    def nominal(self, x, u):
        return x + u

    def growth(self, r, u):
        return r
"""

RULES = """
import tltcheck
from tltcheck.tlt.paper import PaperRules

@tltcheck.register_rules
class {cls}(PaperRules):
    name = "{name}"
"""

PROPERTY = """
import tltcheck
from tltcheck.harness.properties import HOLDS

@tltcheck.register_property("{name}", per_controller=False)
def check(ctx):
    \"\"\"Always holds.\"\"\"
    return tltcheck.PropertyResult("{name}", HOLDS)
"""


@pytest.fixture
def clean(monkeypatch):
    """Every registry and the loader's state as they were before the test."""
    rules.rule_set_origins()  # the built-in rule sets register on first use: before the copy
    saved = [(plugins._LOADED, dict(plugins._LOADED)), (plugins._EP_CACHE, dict(plugins._EP_CACHE)),
             (dynamics._MODELS, dict(dynamics._MODELS)), (dynamics._ORIGINS, dict(dynamics._ORIGINS)),
             (properties.PROPERTIES, dict(properties.PROPERTIES)), (properties._ORIGINS, dict(properties._ORIGINS)),
             (properties._BY_FUNCTION, dict(properties._BY_FUNCTION)),
             (rules.RULE_SETS, dict(rules.RULE_SETS)), (rules._ORIGINS, dict(rules._ORIGINS))]
    mods = set(sys.modules)
    plugins._EP_CACHE.clear()
    yield
    for d, copy in saved:
        d.clear()
        d.update(copy)
    for m in set(sys.modules) - mods:
        if m.startswith(("tltcheck_plugin_", "fake")):
            del sys.modules[m]


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text))
    return path


def fake_dist(site: Path, dist: str, version: str, groups: dict[str, dict[str, str]], modules: dict[str, str]) -> None:
    """An installed distribution on ``site`` (a dist-info directory), with entry points and modules."""
    info = site / f"{dist}-{version}.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: {version}\n")
    (info / "entry_points.txt").write_text("".join(
        f"[{g}]\n" + "".join(f"{k} = {v}\n" for k, v in eps.items()) for g, eps in groups.items()))
    for name, text in modules.items():
        write(site / f"{name}.py", text)


# ------------------------------------------------------------------ loading
def test_a_file_plugin_registers_its_model_with_its_origin_and_version(tmp_path, clean):
    f = write(tmp_path / "mymodel.py", MODEL.format(cls="Mine", name="mine1d"))
    p = plugins.load(str(f))
    assert (p.name, p.kind, p.spec) == ("mymodel", "file", str(f.resolve()))
    import hashlib

    assert p.version == "sha256:" + hashlib.sha256(f.read_bytes()).hexdigest()[:16]
    assert plugins.load("mymodel.py", base=tmp_path) is p  # once per process, relative to a base
    assert dynamics.model_origins()["mine1d"] is p
    assert dynamics.model_origins()["unicycle"] == "tltcheck.abstraction.dynamics"  # built-ins stay built in
    m = dynamics.get_model("mine1d")
    assert m.spec() == {"name": "mine1d", "params": {}, "plugin": ["mymodel", p.version]}
    assert "plugin" not in dynamics.get_model("unicycle").spec()  # built-in cache keys unchanged
    assert plugins.fingerprint_records() == sorted(plugins.fingerprint_records())
    assert ["mymodel", p.version] in plugins.fingerprint_records()


def test_a_failing_import_is_one_line_naming_the_plugin(tmp_path, clean):
    bad = write(tmp_path / "broken.py", "import nosuchmodule_xyz\n")
    with pytest.raises(PluginError, match=r"^plug-in .*broken\.py: ModuleNotFoundError: No module named 'nosuchmodule_xyz'$"):
        plugins.load(str(bad))
    assert "tltcheck_plugin_broken" not in sys.modules  # nothing half-imported stays
    syntax = write(tmp_path / "syntax.py", "def f(:\n")
    with pytest.raises(PluginError, match=r"syntax\.py: SyntaxError: .*\(line 1\)$"):
        plugins.load(str(syntax))
    with pytest.raises(PluginError, match="no module named 'no_such_plugin_mod'"):
        plugins.load("no_such_plugin_mod")
    with pytest.raises(PluginError, match="not a module name"):
        plugins.load("not a module")


def test_the_command_line_says_one_line_and_exits_2(tmp_path, clean, capsys):
    bad = write(tmp_path / "boom.py", "raise RuntimeError('planted')\n")
    assert main(["corpus", "list", "--plugin", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"tltcheck corpus: error: plug-in {bad.resolve()}: RuntimeError: planted"]


def test_two_claims_on_one_name_are_an_error(tmp_path, clean):
    with pytest.raises(PluginError, match=r"model 'unicycle' is already registered by tltcheck \(built in\)"):
        plugins.load(str(write(tmp_path / "clash.py", MODEL.format(cls="U", name="unicycle"))))
    plugins.load(str(write(tmp_path / "one.py", MODEL.format(cls="A", name="twice"))))
    with pytest.raises(PluginError, match=r"plug-in two .*model 'twice' is already registered by plug-in one"):
        plugins.load(str(write(tmp_path / "two.py", MODEL.format(cls="B", name="twice"))))
    plugins.load(str(write(tmp_path / "p1.py", PROPERTY.format(name="dup_prop"))))
    with pytest.raises(PluginError, match="property 'dup_prop' is already registered by plug-in p1"):
        plugins.load(str(write(tmp_path / "p2.py", PROPERTY.format(name="dup_prop"))))
    with pytest.raises(PluginError, match="property 'root_subset_winning' is already registered by tltcheck"):
        plugins.load(str(write(tmp_path / "p3.py", PROPERTY.format(name="root_subset_winning"))))
    # two files of one stem would share a module name: refused, not silently merged
    write(tmp_path / "a" / "same.py", "X = 1\n")
    write(tmp_path / "b" / "same.py", "X = 2\n")
    plugins.load(str(tmp_path / "a" / "same.py"))
    with pytest.raises(PluginError, match="another plug-in file of the name 'same' is loaded"):
        plugins.load(str(tmp_path / "b" / "same.py"))


def test_the_public_decorators_check_what_they_register(clean):
    import tltcheck

    with pytest.raises(ValueError, match="not a subclass"):
        tltcheck.register_model(int)
    with pytest.raises(ValueError, match="not a property name"):
        tltcheck.register_property("bad name", per_controller=False)
    with pytest.raises(ValueError, match="per_controller must be True or False"):
        tltcheck.register_property("fine_name", per_controller="yes")
    assert not hasattr(properties, "_register")  # the private registrar is gone


def test_every_command_takes_plugin():
    from tltcheck.cli import _leaves

    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    leaves = _leaves(sub)
    assert len(leaves) > 20
    for p in leaves:
        assert any("--plugin" in a.option_strings and a.default == [] for a in p._actions), p.prog


# ------------------------------------------------------------- entry points
def test_entry_points_load_on_first_use_and_list_with_their_version(tmp_path, clean, monkeypatch, capsys):
    site = tmp_path / "site"
    fake_dist(site, "fakedist", "1.2.3", {"tltcheck.models": {"fake1d": "fakemodels"},
                                          "tltcheck.properties": {"fake_prop": "fakeprops"}},
              {"fakemodels": MODEL.format(cls="Fake", name="fake1d"), "fakeprops": PROPERTY.format(name="fake_prop")})
    monkeypatch.syspath_prepend(str(site))
    assert "fake1d" in dynamics.model_names() and "fakemodels" not in sys.modules  # listed, not imported
    assert dynamics.model_class("fake1d").name == "fake1d"
    p = dynamics.model_origins()["fake1d"]
    assert (p.kind, p.version, p.spec) == ("entry point", "1.2.3", "tltcheck.models:fake1d")
    assert "fakeprops" not in sys.modules  # only what was asked for
    assert main(["plugins", "--json"]) == 0
    rec = json.loads(capsys.readouterr().out)
    rows = {r["name"]: r for k in rec["kinds"].values() for r in k}
    assert rows["fake_prop"]["version"] == "1.2.3" and rows["fake1d"]["plugin"] == "fakemodels"
    assert rows["unicycle"]["builtin"] and not rows["fake1d"]["builtin"]
    assert {p["spec"] for p in rec["plugins"]} >= {"tltcheck.models:fake1d", "tltcheck.properties:fake_prop"}


def test_entry_point_conflicts_and_broken_entry_points(tmp_path, clean, monkeypatch):
    site = tmp_path / "site"
    fake_dist(site, "fakea", "1.0", {"tltcheck.models": {"same": "fakea_mod"}}, {"fakea_mod": "X = 1\n"})
    fake_dist(site, "fakeb", "2.0", {"tltcheck.models": {"same": "fakeb_mod", "silent": "fakeb_silent",
                                                         "broken": "fakeb_broken"}},
              {"fakeb_mod": "X = 1\n", "fakeb_silent": "X = 1\n", "fakeb_broken": "raise ValueError('planted')\n"})
    monkeypatch.syspath_prepend(str(site))
    with pytest.raises(PluginError, match=r"two plug-ins claim the model name 'same': entry points of fakea .*fakeb"):
        dynamics.model_class("same")
    with pytest.raises(PluginError, match="provides model 'silent' but did not register it"):
        dynamics.model_class("silent")
    with pytest.raises(PluginError, match=r"^plug-in tltcheck.models:broken \(fakeb 2.0\): ValueError: planted$"):
        dynamics.get_model("broken")


# ------------------------------------------------------------- case processes
def test_case_processes_load_the_recorded_plugins_and_refuse_a_changed_one(tmp_path, clean):
    f = write(tmp_path / "recorded.py", PROPERTY.format(name="recorded_prop"))
    p = plugins.load(str(f))
    rec = p.record()
    plugins.load_recorded([rec])  # the same version: nothing to do
    f.write_text(f.read_text() + "# changed\n")
    plugins._forget(p)
    sys.modules.pop(p.module, None)
    properties.PROPERTIES.pop("recorded_prop")
    with pytest.raises(PluginError, match=r"^plug-in recorded: changed since the run started \(version sha256:"):
        plugins.load_recorded([rec])


def _campaign(tmp_path: Path, prop_file: Path, output: Path) -> Path:
    return write(tmp_path / "camp.toml", f"""
        plugins = ["{prop_file.name}"]
        [campaign]
        name = "plug"
        seed = 2
        cases = 4
        workers = 2
        time_limit = 20.0
        output = "{output}"
        [system]
        max_states = 4
        [formula]
        generator = "formulas"
        max_size = 5
        [check]
        properties = ["plug_prop", "root_subset_winning"]
        until = ["set"]
        selection = ["any"]
    """)


def test_a_campaign_with_a_plugin_property_runs_it_in_its_cases_and_refuses_a_changed_one(tmp_path, clean):
    from tltcheck.harness import campaign as cp

    prop = write(tmp_path / "plugprop.py", PROPERTY.format(name="plug_prop"))
    cfg = cp.load_config(_campaign(tmp_path, prop, tmp_path / "out"))
    assert cfg.properties == ["plug_prop", "root_subset_winning"]
    summary = cp.run_campaign(cfg, progress=False)
    assert summary["cases_done"] == 4
    lines = [json.loads(x) for x in cfg.results_path.read_text().splitlines()]
    version = plugins.load(str(prop)).version
    for r in lines:  # evaluated in the case processes, which loaded the plug-in
        assert r["status"] == "ok" and r["results"][0] == {"property": "plug_prop", "status": "holds"}
        assert r["plugins"] == {"plugprop": version}
    meta = json.loads((cfg.directory / "campaign.json").read_text())
    assert [p["name"] for p in meta["plugins"]] == ["plugprop"]
    # the same plug-in, changed: resuming is refused in one line that names it
    prop.write_text(prop.read_text() + "# changed\n")
    r = subprocess.run([sys.executable, "-m", "tltcheck", "campaign", str(tmp_path / "camp.toml"), "--no-progress"],
                       capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "plug-in plugprop changed since these results were written" in r.stderr


def test_default_properties_are_the_builtin_ones_whatever_is_loaded(tmp_path, clean):
    from tltcheck.harness import campaign as cp

    plugins.load(str(write(tmp_path / "extra.py", PROPERTY.format(name="extra_prop"))))
    cfg = cp.CampaignConfig.from_dict({"campaign": {"name": "d", "cases": 1}}, "<doc>")
    assert "extra_prop" not in cfg.properties
    assert cfg.properties == properties.builtin_property_names()


def test_file_fields_load_plugins_relative_to_the_file(tmp_path, clean):
    from tltcheck.abstraction.scenario import load_scenario

    write(tmp_path / "models" / "relmodel.py", MODEL.format(cls="Rel", name="rel1d"))
    sc = write(tmp_path / "s.toml", """
        format = "tltcheck.scenario/1"
        plugins = ["models/relmodel.py"]
        [model]
        name = "rel1d"
        [states]
        lower = [0]
        upper = [4]
        eta = 1
        [inputs]
        points = [[1.0]]
    """)
    assert load_scenario(sc).model().name == "rel1d"
    bad = write(tmp_path / "bad.toml", 'format = "tltcheck.scenario/1"\nplugins = "x.py"\n')
    with pytest.raises(ScenarioError, match=r"bad\.toml: field 'plugins': must be a list"):
        load_scenario(bad)
    missing = write(tmp_path / "missing.toml", 'format = "tltcheck.scenario/1"\nplugins = ["nope.py"]\n')
    with pytest.raises(PluginError, match=r"missing\.toml: field 'plugins\[0\]': plug-in .*nope\.py: no such file"):
        load_scenario(missing)
    unknown = write(tmp_path / "unknown.toml", 'format = "tltcheck.scenario/1"\n[model]\nname = "zzz"\n')
    with pytest.raises(ScenarioError, match=r"field 'model.name': unknown model 'zzz'"):
        load_scenario(unknown)


def test_a_plugin_changed_during_a_run_makes_its_cases_errors_naming_it(tmp_path, clean):
    from tltcheck.harness import campaign as cp
    from tltcheck.harness.runner import run_local

    prop = write(tmp_path / "midrun.py", PROPERTY.format(name="plug_prop"))
    cfg = cp.load_config(_campaign(tmp_path, prop, tmp_path / "out"))
    prop.write_text(prop.read_text() + "# edited while the run goes on\n")
    got: list[dict] = []
    run_local(cfg, [0, 1], got.append, workers=1)
    assert sorted(r["index"] for r in got) == [0, 1]
    for r in got:
        assert r["status"] == "error" and "plug-in midrun: changed since the run started" in r["error"]


def test_plugins_reports_an_entry_point_that_claims_a_builtin_name(tmp_path, clean, monkeypatch, capsys):
    site = tmp_path / "site"
    fake_dist(site, "fakeclash", "0.1", {"tltcheck.models": {"unicycle": "fakeclash_mod"}}, {"fakeclash_mod": "X = 1\n"})
    monkeypatch.syspath_prepend(str(site))
    assert dynamics.model_class("unicycle").__module__ == "tltcheck.abstraction.dynamics"  # a lookup finds the built-in
    assert main(["plugins"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "provides model 'unicycle', but that name is held by tltcheck (built in)" in err[0]


def test_rule_sets_load_as_plugins_by_file_module_reference_and_entry_point(tmp_path, clean, monkeypatch):
    rules.rule_set_origins()  # the built-ins first
    f = write(tmp_path / "myrules.py", RULES.format(cls="Mine", name="mine"))
    p = plugins.load(str(f))
    assert rules.rule_set("mine", until="layered").describe() == {"name": "mine", "until": "layered", "cut_to_live": True}
    assert rules.rule_set_origins()["mine"] is p and rules.rule_set_origins()["paper"] == "tltcheck.tlt.paper"
    with pytest.raises(PluginError, match="rule set 'paper' is already registered by tltcheck"):
        plugins.load(str(write(tmp_path / "clash.py", RULES.format(cls="P", name="paper"))))
    # FILE.py:ATTRIBUTE goes through the same loader: loaded once, versioned
    g = write(tmp_path / "byref.py", RULES.format(cls="ByRef", name="byref"))
    assert rules.rule_set(f"{g}:ByRef").name == "byref"
    assert any(q.name == "byref" and q.version.startswith("sha256:") for q in plugins.loaded())
    # an installed distribution's entry point, imported when the name is first asked for
    site = tmp_path / "site"
    fake_dist(site, "fakerules", "3.1", {"tltcheck.rules": {"epr": "fakerules_mod"}},
              {"fakerules_mod": RULES.format(cls="Ep", name="epr")})
    monkeypatch.syspath_prepend(str(site))
    plugins._EP_CACHE.clear()
    assert "fakerules_mod" not in sys.modules
    assert rules.rule_set("epr").name == "epr"
    assert rules.rule_set_origins()["epr"].version == "3.1"
    with pytest.raises(ValueError, match=r"unknown rule set 'eqr' \(did you mean 'epr'\?\)"):
        rules.rule_set("eqr")


def test_a_failure_of_a_plugin_property_replays_in_a_fresh_process(tmp_path, clean):
    from tltcheck.harness import campaign as cp

    prop = write(tmp_path / "alwaysbad.py", """
        import tltcheck
        from tltcheck.harness.properties import VIOLATED

        @tltcheck.register_property("plug_prop", per_controller=False)
        def check(ctx):
            'Violated on every case (a planted finding).'
            return tltcheck.PropertyResult("plug_prop", VIOLATED, witness={"state": 0})
    """)
    camp = _campaign(tmp_path, prop, tmp_path / "out")
    camp.write_text(camp.read_text().replace("cases = 4", "cases = 1") + "[shrink]\nmax_steps = 5\n")
    cfg = cp.load_config(camp)
    cp.run_campaign(cfg, progress=False)
    (failure,) = sorted((cfg.directory / "failures").glob("*plug_prop*.json"))
    assert json.loads(failure.read_text())["plugins"][0]["name"] == "alwaysbad"

    def replay():
        return subprocess.run([sys.executable, "-m", "tltcheck", "campaign", "--replay", str(failure)],
                              capture_output=True, text=True, timeout=300, cwd=tmp_path)

    r = replay()  # no --plugin: the failure file names the plug-in
    assert r.returncode == 1 and "plug_prop" in r.stdout and "still fails" in r.stdout, r.stderr
    prop.write_text(prop.read_text() + "# edited\n")
    r = replay()
    assert r.returncode == 1
    assert "plug-in alwaysbad changed since the failure was recorded" in r.stderr and r.stderr.count("\n") == 1


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_names = st.sampled_from(["a", "b", "c", "d"])
_versions = st.sampled_from(["1.0", "2.0", "sha256:0123456789abcdef", "sha256:fedcba9876543210"])


@settings(max_examples=60, deadline=None)
@given(st.dictionaries(_names, _versions, max_size=3), st.dictionaries(_names, _versions, max_size=3),
       st.permutations(range(3)))
def test_the_fingerprint_changes_exactly_when_the_plugins_names_or_versions_do(one, two, order):
    # independent definition: two runs may share records iff they loaded the same {name: version};
    # the load order, the paths and the kind of plug-in do not matter
    from tltcheck.harness.runner import job_fingerprint, plugin_change

    def fp(loaded: dict, perm) -> str:
        saved = dict(plugins._LOADED)
        plugins._LOADED.clear()
        items = sorted(loaded.items())
        items = [items[i] for i in perm if i < len(items)] + items[len(perm):]
        for n, v in items:
            plugins._LOADED[f"/somewhere/{n}.py"] = plugins.Plugin(n, "file", f"/x/{n}.py", v, f"m_{n}", "test")
        try:
            return job_fingerprint({"job": 1}), plugins.records()
        finally:
            plugins._LOADED.clear()
            plugins._LOADED.update(saved)

    (f1, r1), (f2, r2) = fp(one, order), fp(two, list(reversed(order)))
    assert (f1 == f2) == (one == two)
    assert (plugin_change(r1, r2) is None) == (one == two)


def test_a_module_plugin_is_versioned_by_its_source_before_it_registers(tmp_path, clean, monkeypatch):
    pkg = tmp_path / "fakepkg_mod"
    write(pkg / "__init__.py", MODEL.format(cls="Pk", name="pkg1d"))
    write(pkg / "helper.py", "X = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    p = plugins.load("fakepkg_mod")
    assert (p.kind, p.name) == ("module", "fakepkg_mod") and p.version.startswith("sha256:")
    assert dynamics.model_origins()["pkg1d"] is p  # the registry holds the versioned record
    assert dynamics.get_model("pkg1d").spec()["plugin"] == ["fakepkg_mod", p.version]
    # the version covers the package's other files too
    write(pkg / "helper.py", "X = 2\n")
    assert plugins._module_version(str(pkg / "__init__.py")) != p.version
