"""``tltcheck bench scots``: SCOTS's controller files read in tltcheck's numbering, the comparison, the runner."""

import json
import sys

import numpy as np
import pytest

from tltcheck.benchmarks.scots import _compare, read_scots_controller, run_measured


def scots_file(cells_inputs: list[tuple[int, list[int]]], rows: int, cols: int) -> str:
    """A controller.scs as SCOTS v0.2 writes it (grid vectors first, then the winning domain)."""
    head = ["#SCOTS:v0.2", "#TYPE:STATICCONTROLLER", "#SCOTS:STATE_SPACE", "#TYPE:UNIFORMGRID",
            "#MEMBER:DIM", "2", "#VECTOR:ETA", "#BEGIN:2", "0.20000000000000001", "0.5", "#END",
            "#TYPE:WINNINGDOMAIN", "#SCOTS:i (state) j_0 ... j_n (valid inputs)", "#MATRIX:DATA",
            f"#BEGIN:{rows} {cols}"]
    body = [" ".join(str(v) for v in [c, *us]) + " " for c, us in cells_inputs]
    return "\n".join(head + body + ["#END", ""])


def test_scots_numbering_is_first_dimension_fastest(tmp_path):
    # grid 3 x 4: SCOTS id = i0 + 3*i1; tltcheck id = 4*i0 + i1
    p = tmp_path / "controller.scs"
    p.write_text(scots_file([(0, [1]), (1, [0, 1]), (5, [0]), (11, [1])], 12, 2))
    got = read_scots_controller(p, (3, 4)).tolist()
    want = sorted(int(np.ravel_multi_index((i % 3, i // 3), (3, 4))) for i in (0, 1, 5, 11))
    assert got == want == [0, 4, 9, 11]


def test_compare_allows_exactly_the_target_cells():
    text = scots_file([(0, [0]), (1, [0])], 12, 1)
    same = _compare({"winning": [0, 4, 7], "target_cells": 1}, text, (3, 4))
    assert same["only_scots"] == 0 and same["only_tltcheck"] == 1 and same["same_up_to_target_cells"]
    assert not _compare({"winning": [0, 7], "target_cells": 1}, text, (3, 4))["same_up_to_target_cells"]


def test_run_measured_reports_the_child_alone():
    r = run_measured([sys.executable, "-c", "import time; x = bytearray(64 << 20); t = time.process_time()\n"
                      "while time.process_time() - t < 0.2: pass\nprint('ok')"])
    assert r["stdout"].strip() == "ok" and r["returncode"] == 0
    assert r["cpu_seconds"] >= 0.2 and r["peak_rss_mib"] >= 64 and r["wall_seconds"] >= r["cpu_seconds"] * 0.5


def test_run_measured_does_not_inherit_the_parents_peak():
    """Linux keeps ru_maxrss across fork and exec: a tiny child forked straight from this
    (large) process would report this process's size. Through the launcher it reports its own."""
    import numpy as np
    import resource

    big = np.ones(384 << 17)  # 384 MiB touched in this process
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024 >= 384
    r = run_measured(["/bin/sh", "-c", "echo tiny"])
    assert r["stdout"].strip() == "tiny" and r["returncode"] == 0
    assert r["peak_rss_mib"] < 32, r["peak_rss_mib"]
    # and a child that does grow is still measured at its own size
    r = run_measured([sys.executable, "-c", "x = bytearray(96 << 20); x[::4096] = b'1' * len(x[::4096])"])
    assert 96 <= r["peak_rss_mib"] < 300, r["peak_rss_mib"]
    del big


def test_run_measured_kills_at_the_timeout_and_reports_a_failed_exec():
    r = run_measured(["/bin/sh", "-c", "sleep 5"], timeout=0.3)
    assert r["returncode"] == -9 and r["wall_seconds"] < 4
    assert run_measured(["/nonexistent/binary"])["returncode"] == 127


def test_bench_rejects_a_missing_scots_dir_and_unknown_options(tmp_path):
    from tltcheck.cli import main

    assert main(["bench", "scots", "--scots-bin", str(tmp_path), "--out", str(tmp_path)]) == 2
    assert main(["bench", "game", "--scots-bin", str(tmp_path), "--out", str(tmp_path)]) == 2


@pytest.mark.slow
def test_bench_scots_alone_on_dcdc(tmp_path, capsys):
    """Without --scots-bin: tltcheck alone, and the record says so (quick: dcdc, one round)."""
    from tltcheck.cli import main

    assert main(["bench", "scots", "--quick", "--out", str(tmp_path)]) == 0
    rec = json.loads((tmp_path / "scots.json").read_text())
    fig = rec["figures"]
    assert fig["scots_bin"] is None and "tltcheck alone" in fig["note"]
    d = fig["problems"]["dcdc"]
    assert d["cells"] == 639200 and d["winning_cells"] == 593089 and "scots" not in d
    assert "tltcheck alone" in capsys.readouterr().out


def test_series_sets_each_grid_eta_in_scots_source_and_refuses_other_sources():
    from tltcheck.benchmarks.scots import patch_scots_source
    from tltcheck.errors import InvalidArgument

    text = "state_type s_eta={{.2,.2,.2}};\n  input_type i_eta={{.3,.3}};\n"
    out = patch_scots_source(text, "vehicle", "inputs", [0.15, 0.15])
    assert out == "state_type s_eta={{.2,.2,.2}};\n  input_type i_eta={{0.15,0.15}};\n"
    dcdc = "  state_type eta={{2.0/4e3,2.0/4e3}};"
    assert patch_scots_source(dcdc, "dcdc", "states", [0.00025] * 2) == "  state_type eta={{0.00025,0.00025}};"
    with pytest.raises(InvalidArgument, match="expected one states"):
        patch_scots_source("int main() {}", "dcdc", "states", [0.1, 0.1])


def test_series_points_refine_both_vehicle_grids_and_dcdc():
    from tltcheck.benchmarks.scots import SERIES, _parse_factors, _series_points
    from tltcheck.errors import InvalidArgument

    factors = _parse_factors("0.5,1,0.75")
    assert factors == [1.0, 0.75, 0.5]
    pts = {(p["problem"], p["factor"]): p["eta"] for p in _series_points(factors, SERIES)}
    assert pts[("vehicle_states", 0.5)] == [0.1, 0.1, 0.1] and pts[("vehicle_states", 0.75)] == [0.15] * 3
    assert pts[("vehicle_inputs", 0.5)] == [0.15, 0.15] and ("vehicle_inputs", 1.0) not in pts  # = the states' F=1
    assert pts[("dcdc_states", 0.5)] == [0.00025, 0.00025] and len(pts) == 8
    for bad in ("0", "1.5", "a,b", ""):
        with pytest.raises(InvalidArgument, match="--refine"):
            _parse_factors(bad)


def test_a_refined_point_is_the_scenario_with_that_eta(tmp_path):
    """The vehicle at F = 0.5 is SCOTS's 724,271-cell grid (its eta 0.1 rule)."""
    from tltcheck.abstraction.scenario import load_scenario
    from tltcheck.benchmarks.scots import SERIES, _point_scenario, _series_points

    pts = {(p["problem"], p["factor"]): p for p in _series_points([1.0, 0.5], SERIES)}
    g = load_scenario(_point_scenario(pts[("vehicle_states", 0.5)], tmp_path)).grid()
    assert g.shape == (101, 101, 71) and g.n_cells == 724271
    sc = load_scenario(_point_scenario(pts[("vehicle_inputs", 0.5)], tmp_path))
    assert sc.grid().n_cells == 91035 and len(sc.inputs()) == 169


def test_exact_scale_refined_case_is_the_vehicle_at_eta_015(tmp_path):
    from tltcheck.abstraction.scenario import load_scenario
    from tltcheck.benchmarks.exact_scale import CASES, _refined_scenario

    assert any(c[0] == "vehicle_maze@eta=0.15" for c in CASES)
    sc = load_scenario(_refined_scenario("vehicle_maze@eta=0.15", str(tmp_path)))
    assert sc.grid().n_cells == 210983 and len(sc.inputs()) == 49
