"""``tltcheck campaign CONFIG``: run or resume a soundness campaign; ``--replay FILE`` re-runs a stored failure."""

from __future__ import annotations

import json


from . import add_out_argument, add_rules_argument, checked_rule_names


def register(sub) -> None:
    p = sub.add_parser("campaign", help="run or resume a property-based soundness campaign (TOML config)",
                       description="Run or resume a campaign (results in OUT/NAME/results.jsonl), "
                                   "or re-run one stored failing case with --replay.")
    p.add_argument("config", nargs="?",
                   help="campaign file, or a built-in campaign by name: smoke, paper-rules, ... (tltcheck corpus list)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on a Dask distributed cluster")
    p.add_argument("--connect-timeout", type=float, default=30.0, metavar="SECONDS",
                   help="how long to wait for the Dask scheduler (default 30)")
    p.add_argument("--workers", type=int, help="override campaign.workers")
    p.add_argument("--one-case-per-process", action="store_true",
                   help="fork a fresh process for every case (by default a case process back in its clean "
                        "state runs the next one; the records are the same: tltcheck docs campaigns)")
    p.add_argument("--cases", type=int, help="override campaign.cases")
    p.add_argument("--seed", type=int, help="override campaign.seed")
    add_out_argument(p, "a directory: override campaign.output (default reports); results go to OUT/NAME/",
                     old=["--output"], metavar="DIR")
    p.add_argument("--fresh", action="store_true", help="discard earlier results of this campaign")
    p.add_argument("--summary", action="store_true", help="print the summary of the results so far, run nothing")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the summary (or the replay's verdict) as JSON")
    p.add_argument("--replay", metavar="FILE", help="re-run a stored failing case (exit 1 if it still fails)")
    add_rules_argument(p, many=True)
    p.set_defaults(func=run)


def run(args) -> int:
    from ..harness.campaign import format_summary, load_config, read_results, run_campaign, summarize
    from ..harness.replay import replay_failure
    from ..errors import InvalidArgument

    if getattr(args, "one_case_per_process", False):
        from ..harness import runner

        runner.REUSE = False
    if args.replay:
        rec = replay_failure(args.replay)
        if args.json:
            print(json.dumps(rec))
        else:
            print(format_replay(rec))
        return 1 if rec["result"]["status"] == "violated" else 0
    if not args.config:
        raise InvalidArgument("give a campaign file (or --replay FILE)")
    if not args.connect_timeout > 0:
        raise InvalidArgument(f"--connect-timeout must be a positive number of seconds, not {args.connect_timeout}")
    overrides = {"workers": args.workers, "cases": args.cases, "seed": args.seed, "output": args.out,
                 "time_limit": args.case_time_limit, "memory_limit": args.case_memory_limit}
    cfg = load_config(args.config, overrides)
    if args.rules:
        import dataclasses

        cfg = dataclasses.replace(cfg, rules=checked_rule_names(args.rules))
    if args.summary:
        summary = summarize(cfg, read_results(cfg.results_path))
    else:
        summary = run_campaign(cfg, scheduler=args.scheduler, connect_timeout=args.connect_timeout, progress=not args.no_progress, fresh=args.fresh)
    print(json.dumps(summary) if args.json else format_summary(summary))
    return 0


def format_replay(rec: dict) -> str:
    """The text of ``campaign --replay``: the case, what it was recorded as, what it is now."""
    res = rec["result"]
    variant = ", ".join(f"{k}={rec[k]}" for k in ("until", "selection") if rec.get(k))
    now = res["status"]
    lines = [f"{rec['file']}: {rec['property']}{f' ({variant})' if variant else ''} on {rec['formula']!r}, "
             f"{rec['states']} states",
             f"  recorded: {rec['recorded']}; now: {now}" + ("  (still fails)" if now == "violated" else "")]
    w = res.get("witness")
    if isinstance(w, dict) and w:
        lines.append("  witness: " + ", ".join(f"{k} {v}" for k, v in w.items()))
    d = res.get("detail")
    if isinstance(d, dict) and d:
        lines.append("  detail: " + ", ".join(f"{k} {json.dumps(v) if isinstance(v, (dict, list)) else v}"
                                           for k, v in d.items()))
    return "\n".join(lines)
