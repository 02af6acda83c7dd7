"""``tltcheck docs [TOPIC]``: the docs, which ship with the package (``tltcheck/_docs``)."""

from __future__ import annotations

import json


def register(sub) -> None:
    p = sub.add_parser("docs", help="print a page of the docs (limits, semantics, cli, ...), or list them",
                       description="The docs ship with tltcheck: without a topic, list the pages; with one, "
                                   "print it (Markdown).")
    p.add_argument("topic", nargs="?", help="the page: its name (limits, semantics, cli, ...), as listed")
    p.add_argument("--json", action="store_true", help="print the list (or the page) as one JSON record")
    p.set_defaults(func=run, uses_scipy=False, preload_spot=False)


def run(args) -> int:
    from ..resources import doc_text, doc_topics

    if args.topic:
        text = doc_text(args.topic)
        print(json.dumps({"topic": args.topic.removesuffix(".md"), "text": text}) if args.json else text, end=""
              if not args.json else "\n")
        return 0
    topics = doc_topics()
    if args.json:
        print(json.dumps({"topics": [{"name": k, "title": t} for k, (_, t) in topics.items()]}))
        return 0
    width = max(map(len, topics))
    for name, (_, title) in topics.items():
        print(f"{name:{width}s}  {title}")
    print("tltcheck docs TOPIC prints one")
    return 0
