"""``tltcheck compare CORPUS``, ``tltcheck report RESULTS...`` and ``tltcheck junit RESULTS...``."""

from __future__ import annotations

import json

from . import add_out_argument, add_rules_argument, checked_rule_names


def register(sub) -> None:
    p = sub.add_parser("compare", help="differential run: TLT method against the automaton baseline over a corpus",
                       description="For every (system, formula) pair of the corpus, compare the tree's root set and "
                                   "the certified sets of every variant with the exact winning set; results in "
                                   "OUT/compare/CORPUS/results.jsonl (resumable). Then writes the report.")
    p.add_argument("corpus", help="corpus file, or a built-in corpus by name: small, whole (tltcheck corpus list)")
    add_out_argument(p, "a directory: override compare.output (default reports); results go to "
                        "OUT/compare/CORPUS/", old=["--output"], metavar="DIR")
    p.add_argument("--workers", type=int, help="override compare.workers")
    p.add_argument("--one-case-per-process", action="store_true",
                   help="fork a fresh process for every case (by default a case process back in its clean "
                        "state runs the next one; the records are the same: tltcheck docs campaigns)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on a Dask distributed cluster")
    p.add_argument("--fresh", action="store_true", help="discard earlier results of this corpus")
    p.add_argument("--max-pairs", type=int, help="stop after this many new pairs")
    p.add_argument("--no-report", action="store_true", help="do not write the report next to the results")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (there is none off a terminal anyway)")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON record")
    add_rules_argument(p, many=True)
    p.set_defaults(func=run_compare_cmd)

    r = sub.add_parser("report", help="soundness report (HTML, JSON, Markdown) from comparison and campaign results",
                       description="Read results.jsonl files (or directories holding one) and write report.html, "
                                   "report.json and report.md.")
    r.add_argument("results", nargs="+", help="results.jsonl files or their directories")
    add_out_argument(r, "a directory: where report.html, report.json and report.md go (default reports/report)",
                     metavar="DIR", default="reports/report")
    r.add_argument("--title", default="tltcheck soundness report", help="the report's title")
    r.add_argument("--json", action="store_true", help="print report.json instead of the Markdown report")
    r.set_defaults(func=run_report_cmd)

    j = sub.add_parser("junit", help="JUnit XML of campaign properties, for CI",
                       description="One test case per property and variant; exit 1 if any failed.")
    j.add_argument("results", nargs="+", help="campaign results.jsonl files or their directories")
    add_out_argument(j, "a file: the JUnit XML (default reports/junit.xml)", metavar="FILE",
                     default="reports/junit.xml")
    j.add_argument("--json", action="store_true", help="print the counts per property as JSON")
    j.set_defaults(func=run_junit_cmd)


def run_compare_cmd(args) -> int:
    from ..harness.compare import run_compare
    from ..harness.corpus import load_corpus
    from ..errors import InvalidArgument
    from ..report.html import write_report

    if args.workers is not None and args.workers < 1:
        raise InvalidArgument("--workers must be at least 1")
    if args.max_pairs is not None and args.max_pairs < 1:
        raise InvalidArgument(f"--max-pairs must be at least 1, not {args.max_pairs}")
    corpus = load_corpus(args.corpus)
    from ..limits import mib_flag, seconds_flag

    if getattr(args, "one_case_per_process", False):
        from ..harness import runner

        runner.REUSE = False

    if args.rules:
        corpus.compare["rules"] = checked_rule_names(args.rules)

    if args.case_time_limit is not None:
        if seconds_flag(args.case_time_limit, "--case-time-limit") == 0:
            raise InvalidArgument("--case-time-limit must be positive for compare (every pair is bounded)")
        corpus.compare["time_limit"] = float(args.case_time_limit)
    if args.case_memory_limit is not None:
        corpus.compare["memory_limit"] = mib_flag(args.case_memory_limit, "--case-memory-limit")
    summary = run_compare(corpus, output=args.out, workers=args.workers, scheduler=args.scheduler,
                          fresh=args.fresh, progress=not args.no_progress, max_new=args.max_pairs)
    if not args.no_report:
        from pathlib import Path

        d = Path(summary["results"]).parent
        out = write_report([d], d, title=f"tltcheck comparison: {corpus.name}")
        summary["report"] = str(out["html"])
    if args.json:
        print(json.dumps(summary))
        return 0
    from ..report.fmt import statuses_text

    statuses = statuses_text(dict(sorted(summary["statuses"].items())))
    print(f"{summary['corpus']}: {summary['done']} of the corpus's {summary['pairs']} (system, formula) pairs "
          f"compared ({statuses}); over-claims: {summary['over_claims']} (pairs whose root set is not inside "
          "the exact winning set)")
    print(f"results: {summary['results']}")
    if "report" in summary:
        print(f"report: {summary['report']}")
    return 0


def run_report_cmd(args) -> int:
    from ..report.html import write_report

    out = write_report(args.results, args.out, title=args.title)
    if args.json:
        # one line, as every command's JSON (the file itself is indented for reading)
        print(json.dumps(json.loads(open(out["json"], encoding="utf-8").read())))
        return 0
    print(open(out["md"], encoding="utf-8").read(), end="")
    print(f"report: {out['html']}")
    return 0


def run_junit_cmd(args) -> int:
    from ..report.junit import write_junit

    counts = write_junit(args.results, args.out)
    if args.json:
        print(json.dumps(counts))
    else:
        for name, c in counts.items():
            print(f"{name}: {c.get('tests', '?')} tests, {c['failures']} failures, {c['errors']} errors")
        print(f"written {args.out}")
    return 1 if any(c["failures"] or c["errors"] for c in counts.values()) else 0
