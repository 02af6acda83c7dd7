"""``tltcheck bench NAME``: run a named benchmark and write its record."""

from __future__ import annotations

import json

from . import add_out_argument


def register(sub) -> None:
    p = sub.add_parser("bench", help="run a named benchmark (see --list)")
    p.add_argument("name", nargs="?", help="benchmark name (see --list)")
    p.add_argument("--list", action="store_true", help="list the benchmarks")
    p.add_argument("--quick", action="store_true", help="small sizes, for smoke tests")
    add_out_argument(p, "a directory: where the record NAME.json is written (default reports/benchmarks)",
                     old=["--out-dir"], metavar="DIR", default="reports/benchmarks")
    p.add_argument("--scots-bin", help="scots: directory with SCOTS v0.2's vehicle and dcdc binaries "
                                       "(without it, tltcheck runs alone)")
    p.add_argument("--scots-src", help="scots: SCOTS v0.2's source tree (src/, utils/, examples/); the benchmark "
                                       "builds its examples with g++ -O3 into a temporary directory")
    p.add_argument("--refine", help="scots: the scaling series, factors F1,F2,... in (0, 1]: the vehicle's state "
                                    "grid and input grid and dcdc's grid at η·F (record scots-refine.json, "
                                    "plot scots-refine.svg); SCOTS is built at every point from --scots-src")
    p.add_argument("--rounds", type=int, help="scots: interleaved rounds (default 3)")
    p.add_argument("--no-symmetry", action="store_true", default=None,
                   help="scots: tltcheck without its model's translation invariance (record scots-no-symmetry.json)")
    p.add_argument("--period", type=float, metavar="MS",
                   help="adaptive-update: the sampling period the closed loop's steps are held to, in "
                        "milliseconds (default 50)")
    p.add_argument("--cells", help="adaptive-update: the points of the series, from small, 1e5, 3e5, 1e6 "
                                   "(default: all; --quick: small)")
    p.add_argument("--json", action="store_true", help="print the figures (or the list) as JSON")
    p.add_argument("--against", metavar="RECORD",
                   help="a committed record of the same benchmark: exit 1 if a ratio it guards fell below half "
                        "(read before the run; use --out elsewhere to keep it)")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..benchmarks import registry, run_benchmark
    from ..errors import InvalidArgument

    if args.list or not args.name:
        if args.json:
            print(json.dumps({name: doc for name, (_, doc) in registry().items()}))
            return 0
        for name, (_, doc) in registry().items():
            print(f"{name:24s} {doc}")
        return 0
    if args.name not in registry():
        raise InvalidArgument(f"unknown benchmark {args.name!r} (see tltcheck bench --list)")
    committed = _committed(args.against, args.name) if args.against else None
    record = run_benchmark(args.name, args.out, quick=args.quick, scots_bin=args.scots_bin, rounds=args.rounds,
                           scots_src=args.scots_src, refine=args.refine, no_symmetry=args.no_symmetry,
                           period=args.period, cells=args.cells)
    if args.json:
        print(json.dumps(record["figures"]))
        return _check(record, committed, args.against) if committed is not None else 0
    for key, value in record["figures"].items():
        print(f"{key:32s} {json.dumps(value) if isinstance(value, (dict, list)) else value}")
    print(f"written {record['written']}")
    return _check(record, committed, args.against) if committed is not None else 0


def _committed(path: str, name: str) -> dict:
    from ..errors import InvalidArgument, ScenarioError
    from ..records import read_data_file

    data = read_data_file(path, ScenarioError, kind="json")
    if not isinstance(data, dict) or data.get("benchmark") != name:
        raise InvalidArgument(f"{path}: not a record of benchmark {name!r}")
    if not data.get("figures", {}).get("ratios"):
        raise InvalidArgument(f"{path}: the record guards no ratios (figures.ratios)")
    return data


def _check(record: dict, committed: dict, path: str) -> int:
    import sys

    from ..benchmarks import compare_ratios

    if record["machine"] != committed.get("machine"):
        print(f"note: {path} was measured on another machine ({committed.get('machine')})", file=sys.stderr)
    bad = compare_ratios(record, committed)
    for line in bad:
        print(f"tltcheck bench: SLOWER THAN THE COMMITTED RECORD: {line} ({path})", file=sys.stderr)
    if not bad:
        print(f"every ratio of {path} holds at least half its value")
    return 1 if bad else 0
