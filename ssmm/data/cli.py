"""``ssmm residual`` and ``ssmm identify`` of one log (ssmm/cli.py wires in the fleet command:
several logs or a folder go to ssmm/fleet/cli.py)."""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from derive.model import load_model

from .. import limits
from ..options import seed
from .errors import LogError

MAP_HELP = ("topic map of a ROS 2 bag given as LOG (default for a bag: ssmm/bag/default_map.toml; "
            "docs/bags.md)")


def add_parser(sub, add):
    """``residual`` and ``identify``; returns identify's parser."""
    r = add("residual", cmd_residual, "residual of the model against a measured log, per channel")
    r.add_argument("log", help="measured log (CSV, see docs/identification.md 'Measured logs')")
    r.add_argument("--json", action="store_true", help="print the statistics as JSON")
    r.add_argument("--window", type=float, default=None, help="smoothing/differentiation window [s] (default 0.41)")
    r.add_argument("--map", help=MAP_HELP)
    i = add("identify", cmd_identify, "find the effect of the library that explains the residual")
    i.add_argument("log", nargs="+", help="measured log (CSV); several logs or a folder: the fleet "
                   "identification on Dask (ssmm/fleet)")
    i.add_argument("--json", action="store_true",
                   help='print {"outcome", "effects", "rmse_before", "rmse_after"} as JSON')
    i.add_argument("--apply", action="store_true",
                   help="write the found effects into the model file, regenerate the code, write the report")
    i.add_argument("--report", help="report folder (default with --apply: LOG.report/ beside the log)")
    i.add_argument("--holdout", type=float, default=None,
                   help="held-out window at the end of the log [s] (default: max(5 s, 20 %% of the log))")
    i.add_argument("--bootstrap", type=int, default=200, help="block-bootstrap replicates (default 200)")
    i.add_argument("--window", type=float, default=None, help="smoothing/differentiation window [s] (default 0.41)")
    i.add_argument("--seed", type=seed, default=0, help="seed of the bootstrap (a whole number >= 0; default 0)")
    i.add_argument("--map", help=MAP_HELP)
    return i                 # ssmm/cli.py adds the fleet options and the dispatch


def _options(args):
    from .signals import Options  # lazy: SciPy, when the command runs
    o = Options()
    if args.window is not None:
        if not (math.isfinite(args.window) and args.window > 0):
            raise LogError(f"--window: must be a positive number of seconds, got {args.window!r}")
        o.window = args.window
    return o


def check_window(window: float | None, log) -> None:
    """A --window shorter than the filter's fewest samples on this log's sample period
    would be widened silently to another window: refused, naming the shortest."""
    from .log_format import SMOOTH_ORDER  # lazy: loaded when the command runs
    from .log_gaps import smoothing_samples  # lazy: loaded when the command runs
    if window is None:
        return
    fewest = smoothing_samples(log.dt, 0.0, SMOOTH_ORDER)
    if (int(round(window / log.dt)) | 1) < fewest:
        raise LogError(f"--window: {window:g} s is shorter than {fewest} samples of {log.path.name} "
                       f"(one every {log.dt:g} s): give at least {(fewest - 0.5) * log.dt:g} s")


LOG_MEMORY = 9        # peak memory of identify over the log file's size, about (docs/limits.md)


def check_log_size(path) -> None:
    """A log file whose analysis would take more memory than SSMM_MAX_MEMORY: refused
    before it is read."""
    p = Path(path)
    if p.is_file():
        size = p.stat().st_size
        limits.check("memory", f"{path}: {limits.nbytes(size)}", size * LOG_MEMORY,
                     f"of memory to read and analyse it (~{LOG_MEMORY}x the file)", shown=limits.nbytes)


def check_finite(rep: dict, log) -> None:
    """A residual that is not finite (a log or a sidecar at the edge of what is read) is an
    error, not an answer: exit 2 naming the channel."""
    for c, st in rep["channels"].items():
        for k in ("rms", "bias"):
            v = st.get(k)
            if v is not None and not math.isfinite(v):
                raise LogError(f"{log}: channel {c}: the residual's {k} is {v!r} (the model does not "
                               "evaluate to finite values on this log and its sidecar)")


def cmd_residual(args) -> int:
    from .logs import read_log  # lazy: loaded when the command runs
    from .residual import residual_report  # lazy: SciPy, when the command runs
    model = load_model(args.model)
    opts = _options(args)
    check_log_size(args.log)
    log = read_log(args.log, topic_map=args.map, window=opts.window, model=model, extra=False)
    check_window(args.window, log)
    for n in log.notices:
        print(f"note: {n}", file=sys.stderr)
    rep = residual_report(log, model, opts)
    check_finite(rep, args.log)
    if args.json:
        print(json.dumps(rep, indent=2, sort_keys=True, default=float))
        return 0
    parts = f" in {len(rep['stretches'])} stretches between gaps" if len(rep["stretches"]) > 1 else ""
    print(f"residual of {model.name} ({args.model}) against {args.log}: {rep['samples']} samples{parts}, "
          f"{rep['duration']:.1f} s")
    print(f"{'channel':15s} {'unit':6s} {'n':>6s} {'RMS':>10s} {'bias':>10s} {'norm. RMS':>9s} "
          f"{'white p':>8s}  most correlated with")
    for c, s in rep["channels"].items():
        if s.get("rms") is None:
            print(f"{c:15s} {s['unit']:6s} {s['n']:6d}   (too few samples)")
            continue
        corr = ", ".join(f"{k} {v:+.2f}" for k, v in list(s["correlation"].items())[:3])
        print(f"{c:15s} {s['unit']:6s} {s['n']:6d} {s['rms']:10.4g} {s['bias']:10.3g} {s['normalised_rms']:9.3g} "
              f"{s['whiteness_p']:8.2g}  {corr}")
    for c, why in rep["left_out"].items():
        print(f"{c:15s} left out: {why}")
    return 0


def identify_settings(args):
    from .identify import Settings  # lazy: SciPy, when the command runs
    if args.holdout is not None and not (math.isfinite(args.holdout) and args.holdout > 0):
        raise LogError(f"--holdout: must be a positive number of seconds, got {args.holdout!r}")
    if args.bootstrap < 0:
        raise LogError(f"--bootstrap: must be >= 0, got {args.bootstrap}")
    limits.check("bootstrap", f"--bootstrap: {args.bootstrap}", args.bootstrap,
                 "bootstrap replicates (each a refit of the training data)")
    return Settings(holdout=args.holdout, bootstrap=args.bootstrap, seed=args.seed, residual=_options(args))


def cmd_identify(args) -> int:
    """``ssmm identify LOG``: one log (``args.log`` a path; ssmm/cli.py decides)."""
    from .identify import identify, public  # lazy: SciPy, when the command runs
    from .logs import read_log  # lazy: loaded when the command runs
    st = identify_settings(args)
    model_path = Path(args.model)
    model = load_model(model_path)
    check_log_size(args.log)
    log = read_log(args.log, topic_map=args.map, window=st.residual.window, model=model, extra=False)
    check_window(args.window, log)
    for n in log.notices:
        print(f"note: {n}", file=sys.stderr)
    res = identify(log, model, st)
    applied = after = None
    report_dir = Path(args.report) if args.report else None
    if args.apply:
        from .apply import apply  # lazy: loaded when the command runs
        from .residual import residual_report  # lazy: SciPy, when the command runs
        applied = apply(model_path, res, Path(args.log).name, sig=res["_design"].sig)
        if applied["effects"]:
            after = residual_report(log, load_model(model_path), st.residual)
        if report_dir is None:
            report_dir = Path(args.log).with_suffix(".report")
    if report_dir is not None:
        from ..transaction import write_folder  # lazy: loaded when the command runs
        from .report import write_report  # lazy: loaded when the command runs
        write_folder(report_dir, lambda tmp: write_report(tmp, res, args.log, model_path, applied, after))
    if args.json:
        print(json.dumps(public(res), sort_keys=True))
        return 0
    _print(res, applied, report_dir)
    return 0


def _print(res, applied, report_dir):
    from .evidence import lines  # lazy: loaded when the command runs
    print(f"outcome: {res['outcome']}")
    for line in lines(res):
        print(f"  {line}")
    for e in res["effects"]:
        kind = " (sensor)" if e["measurement"] else ""
        pars = ", ".join(f"{k} = {v:.5g} ± {e['uncertainty'][k]:.2g}" for k, v in e["parameters"].items())
        print(f"  {e['id']}{kind}: {pars}  (bootstrap inclusion {e['inclusion']:.2f})")
        if e.get("systematic"):
            print("    systematic (halves, window ×½ ×2): " + ", ".join(
                f"{k} ±{v:.2g}" for k, v in e["systematic"].items())
                + "; detection limit: " + ", ".join(f"{k} {v:.2g}" for k, v in e.get("detection_limit", {}).items()))
    for c in res["confounded"]:
        print(f"  confounded: {c['effects'][0]} / {c['effects'][1]} (r = {c['correlation']:.2f}); "
              f"separate by {c['separate_by']}")
    if res["withheld"]:
        print("  not named (channel still structured): " + ", ".join(e["id"] for e in res["withheld"]))
    if res["unexplained_channels"]:
        from .report import structure_line  # lazy: loaded when the command runs
        for u in res["unexplained"]:
            print("  unexplained " + structure_line(u))
        tried = [x["id"] for x in res["rejected"] if not x["reason"].startswith("not excited")]
        print("  tried and rejected: " + ", ".join(tried))
    for c, why in res["left_out"].items():
        print(f"  channel {c} left out: {why}")
    print(f"held-out ({res['holdout']:.3g} s) RMSE before -> after:")
    for c, v in res["rmse_before"].items():
        print(f"  {c:15s} {v:10.4g} -> {res['rmse_after'][c]:10.4g}")
    if applied is not None:
        if applied["effects"]:
            print(f"applied {', '.join(applied['effects'])} to {applied['model']}; regenerated "
                  f"{applied['generated']} ({len(applied['written'])} file(s))")
        else:
            print(applied.get("note", "nothing applied"))
    if report_dir is not None:
        print(f"report: {report_dir}/README.md")
