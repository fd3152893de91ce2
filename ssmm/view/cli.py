"""``ssmm view LOG.csv --out VIEW.html``: the 3-D view of a log (simulated or measured)."""
from __future__ import annotations

import sys
import time
from pathlib import Path

from derive.model import load_model

from ..sim.scenario import load


def add_parser(sub, add):
    """Register ``ssmm view`` (``add`` is ssmm.cli's helper that adds --model)."""
    v = add("view", cmd_view, "write one self-contained HTML page animating the machine from a log")
    v.add_argument("log", help="log (CSV, the measured-log schema; fn_* columns drawn as wheel loads) or a ROS 2 bag")
    v.add_argument("--out", required=True, help="HTML file to write")
    v.add_argument("--scenario", help="take the ground (plane, slope, bump) from this scenario "
                   "(name or .toml; default: the log's sidecar LOG.json 'ground', else flat)")
    v.add_argument("--rate", type=float, default=None,
                   help="frames per second kept in the page (default 50; the page interpolates)")
    v.add_argument("--map", help="topic map of a ROS 2 bag given as LOG (default for a bag: "
                   "ssmm/bag/default_map.toml; docs/bags.md); the joints are --model's")
    v.add_argument("--title", help="title shown in the page (default: the log's file name)")
    return v


def ground_of(args, log):
    """(ground parameters, where they came from)."""
    if args.scenario:
        scn = load(args.scenario)
        return tuple(scn.ground), f"scenario {scn.name}"
    if "ground" in log.meta:
        return tuple(float(g) for g in log.meta["ground"]), "the log's sidecar"
    return None, "flat"


def cmd_view(args) -> int:
    from .logs import read_model_log  # lazy: loaded when the command runs
    from .page import write_view  # lazy: loaded when the command runs
    t0 = time.perf_counter()
    model = load_model(args.model)
    mlog = read_model_log(args.log, model, topic_map=args.map)
    log = mlog.log
    ground, source = ground_of(args, log)
    out, notices = write_view(Path(args.out), mlog, model, ground=ground, rate=args.rate, title=args.title)
    for n in log.notices + notices:
        print(f"note: {n}", file=sys.stderr)
    print(f"{out}: view of {args.log} ({log.n} samples, {log.duration:.1f} s; ground: {source}; "
          f"{out.stat().st_size / 1e6:.1f} MB, {time.perf_counter() - t0:.2f} s)")
    return 0
