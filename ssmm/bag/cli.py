"""``ssmm bag export`` and ``ssmm bag import``: logs as ROS 2 bags and back."""
from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

from ..transaction import Transaction
from .errors import BagError


def add_parser(sub, add=None):
    b = sub.add_parser("bag", help="ROS 2 bags: export a log as a bag, import a bag as a log")
    bsub = b.add_subparsers(dest="bag_command", required=True)
    e = bsub.add_parser("export", help="write a log (CSV) as a ROS 2 bag of standard messages")
    e.add_argument("log", help="log (CSV, the measured-log schema; docs/identification.md 'Measured logs')")
    e.add_argument("--out", required=True, help="bag folder to write (replaced when it is a bag)")
    e.add_argument("--storage", default="mcap", help="mcap (default) or sqlite3")
    e.add_argument("--json", action="store_true", help="print the summary as JSON")
    e.add_argument("--model", default=None, help="model file (joint names, frames, URDF; default: the built-in)")
    e.add_argument("--start", default=None, help="stamp of the log's t = 0: now (default), log (the log's own "
                   "time), epoch seconds or an ISO 8601 time")
    e.set_defaults(func=cmd_export, command="bag export")
    i = bsub.add_parser("import", help="read a ROS 2 bag through a topic map into a log (CSV)")
    i.add_argument("bag", help="bag: a folder with metadata.yaml, a .mcap or a .db3 file")
    i.add_argument("--map", default=None, help="topic map (TOML; default: ssmm/bag/default_map.toml, "
                   "the topics `ssmm bag export` writes)")
    i.add_argument("--out", required=True, help="log to write (CSV; a sidecar LOG.json when the bag "
                   "carries metadata)")
    i.add_argument("--rate", type=float, default=None, help="output rate [Hz] (default: the map's "
                   "[clock] rate, else the pose topic's median rate)")
    i.add_argument("--json", action="store_true", help="print the import report as JSON")
    i.add_argument("--model", default=None, help="model file (its joint names and base frame; default: the built-in)")
    i.set_defaults(func=cmd_import, command="bag import")
    n = bsub.add_parser("info", help="list a bag's topics, types and rates, and print a topic map to start from")
    n.add_argument("bag", help="bag: a folder with metadata.yaml, a .mcap or a .db3 file")
    n.add_argument("--json", action="store_true", help="print the topics as JSON")
    n.set_defaults(func=cmd_info, command="bag info")


def cmd_export(args) -> int:
    from derive.model import load_model  # lazy: loaded when the command runs

    from .export import export_bag, parse_start  # lazy: loaded when the command runs
    s = export_bag(Path(args.log), Path(args.out), args.storage, load_model(args.model), parse_start(args.start))
    if args.json:
        print(json.dumps(s, sort_keys=True))
    else:
        print(f"{s['bag']}: {s['messages']} messages over {s['duration']:.6g} s ({s['storage']}): "
              + ", ".join(f"{t} ({typ})" for t, typ in s["topics"].items()))
    return 0


def cmd_info(args) -> int:
    """Topics, types, message counts and rates; a map from the standard messages, if any."""
    from .read import topics  # lazy: loaded when the command runs
    from .topic_map import auto_doc, map_text  # lazy: loaded when the command runs
    t = topics(Path(args.bag))
    if args.json:
        print(json.dumps({k: {"type": typ, "messages": n, "rate": r} for k, (typ, n, r) in t.items()}, sort_keys=True))
        return 0
    for k, (typ, n, r) in sorted(t.items()):
        print(f"{k:40s} {typ:36s} {n:8d} msgs {r:10.4g} Hz")
    try:
        doc = auto_doc({k: typ for k, (typ, _, _) in t.items()}, str(args.bag))
    except BagError as exc:
        print(f"# no map from the standard messages alone: {exc}")
        return 0
    print("\n# a topic map to start from (ssmm bag import --map FILE); without one, import reads these topics")
    print(map_text(doc), end="")
    return 0


def cmd_import(args) -> int:
    from ..data.logs import layout, parse_log, sidecar_name  # lazy: loaded when the command runs
    from .importer import import_bag, summary_lines  # lazy: loaded when the command runs
    from derive.model import load_model  # lazy: loaded when the command runs

    from .read import topics  # lazy: loaded when the command runs
    from .topic_map import load_map  # lazy: loaded when the command runs
    model = load_model(args.model)
    bag_topics = {t: typ for t, (typ, n, _) in topics(Path(args.bag)).items() if n} if Path(args.bag).exists() else None
    tmap = load_map(args.map, model, bag_topics)
    if args.rate is not None:
        if not (math.isfinite(args.rate) and args.rate > 0):
            raise BagError(f"--rate: expected a rate > 0 in Hz, got {args.rate!r}")
        tmap = replace(tmap, rate=float(args.rate))
    out = Path(args.out)
    bag = import_bag(Path(args.bag), tmap)
    text = bag.csv_text()
    log = parse_log(Path(args.bag), text, 0, bag.meta, layout=layout(model))   # the reader's checks, before writing
    out.parent.mkdir(parents=True, exist_ok=True)
    tx = Transaction(out.parent)
    tx.stage(out, text)
    if bag.meta:
        tx.stage(sidecar_name(out), json.dumps(bag.meta, indent=2, sort_keys=True) + "\n")
    tx.commit()
    report = dict(bag.report, out=str(out), notices=log.notices)
    if args.json:
        print(json.dumps(report, sort_keys=True))
        return 0
    print(f"{out}: " + summary_lines(report)[0])
    for line in summary_lines(report)[1:]:
        print(f"  {line}")
    for n in log.notices:
        print(f"  note: {n}")
    if not bag.meta and sidecar_name(out).is_file():
        print(f"  note: {sidecar_name(out)}: a sidecar beside the log, not from this bag (left as it is)")
    return 0
