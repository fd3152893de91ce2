"""``ssmm mpc``: the NMPC in closed loop against the full simulator.

    ssmm mpc [--scenario NAME|FILE] [--plant rim|points|model] [--contact-damping D]
             [--solver sqp|rti|fatrop|ipopt]
             [--horizon N] [--dt S] [--duration S] [--out DIR] [--json] [--no-plots]

Writes <out>/<scenario>_log.csv (plant log, simulator schema), <scenario>_mpc.csv
(one row per MPC step: status, solve time, reference, ...), <scenario>_summary.json
and <scenario>_mpc.png.  ``--json`` prints the summary line on stdout.
``--model FILE`` runs the controller and the plant on another model file (its
control model is regenerated into the cache on first use; default: the task's
``[task] model``, else the built-in CAT 262C): any skid-steer machine with rim
wheels and at least one manipulator joint (ssmm/mpc/layout.py).
Exit status: 0 run completed (also when the controller fell back to its safe
action: the summary says so), 1 the plant diverged, 2 bad input.
"""
from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

from derive.model import DEFAULT_MODEL, load_model
from derive.validate import Fields

from ..errors import UsageError


def add_parser(sub, add):
    """Register the subcommand (``add`` is ssmm.cli's helper that adds --model)."""
    p = add("mpc", cmd_mpc, "NMPC in closed loop against the full simulator (path + bucket raise)")
    p.add_argument("--scenario", default=None,
                   help="MPC task: a name in ssmm/mpc/scenarios/ or a TOML file (default: default)")
    p.add_argument("--plant", default=None, help="file (default: the model file's own contact), rim "
                   "(continuous rim contact), points (polygon wheels: the model's wheel_points) or "
                   "model (the control model itself; a check only)")
    p.add_argument("--contact-damping", default=None,
                   help="contact damping D of the plant [N s/m^1.5] (default: the model file's, "
                   "unless the task sets it; the paper's 1e3 leaves the wheels' vertical modes "
                   "almost undamped)")
    p.add_argument("--solver", default=None, help="sqp (SQP + HPIPM, default), rti (real-time iteration: "
                   "ssmm/mpc/rti.py), fatrop or ipopt")
    p.add_argument("--horizon", default=None, help="shooting intervals (default: from the scenario)")
    p.add_argument("--dt", default=None, help="MPC sample time [s] (default: from the scenario)")
    p.add_argument("--duration", default=None, help="simulated time [s] (default: from the scenario)")
    p.add_argument("--out", default="mpc_out", help="output folder (default: ./mpc_out)")
    p.add_argument("--json", action="store_true", help="print the JSON summary on stdout")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figure")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    return p


def _number(value, name, kind=float, lo=None, hi=None):
    if value is None:
        return None
    try:
        x = kind(value)
    except (TypeError, ValueError):
        raise UsageError(f"--{name}: expected {'an integer' if kind is int else 'a number'}, got {value!r}") from None
    check = Fields(UsageError)
    return check.integer(f"--{name}", x, lo=lo, hi=hi) if kind is int else check.number(f"--{name}", x, lo=lo, hi=hi)


def _view(files: dict, res, out: Path, model: str, progress):
    """The 3-D view of the plant log (files["view"]); the log reader (ssmm/data/logs.py) reads the
    built-in machine's columns, so another machine's log gets a note instead of a view."""
    from ..data.errors import LogError  # lazy: loaded when the command runs
    from ..view.page import view_of_log  # lazy: loaded when the command runs
    try:
        files["view"] = view_of_log(files["log"], out / f"{res.task.name}_view.html", model,
                                    ground=res.task.ground(), title=f"mpc: {res.task.name}")
    except LogError as exc:
        progress(f"no 3-D view: {exc}")


def cmd_mpc(args) -> int:
    from .task import PLANTS, SOLVERS, TaskError, load_task, task_for_model  # lazy: loaded when the command runs
    load_model(args.model)               # a bad model file: one line naming the key, exit 2
    if args.scenario is None and args.model != str(DEFAULT_MODEL):     # --model alone: that machine's task
        args.scenario = task_for_model(args.model)
    try:
        task = load_task(args.scenario)
    except TaskError as exc:
        raise UsageError(str(exc)) from None
    if task.model and args.model == str(DEFAULT_MODEL):     # no --model: the task's machine
        args.model = str(task.model_file())
    if args.plant is not None and args.plant not in PLANTS:
        raise UsageError(f"--plant: unknown plant {args.plant!r} (choose from {', '.join(PLANTS)})")
    if args.solver is not None and args.solver not in SOLVERS:
        raise UsageError(f"--solver: unknown solver {args.solver!r} (choose from {', '.join(SOLVERS)})")
    horizon = _number(args.horizon, "horizon", int, 2, 200)
    dt = _number(args.dt, "dt", float, 0.005, 0.2)
    duration = _number(args.duration, "duration", float, 0.01, 3600)
    damping = _number(args.contact_damping, "contact-damping", float, 1.0, 1e12)
    if damping is not None:
        task = replace(task, plant=replace(task.plant, contact_damping=damping))
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out: {out} exists and is not a folder")
    from ..transaction import write_folder  # lazy: loaded when the command runs
    from .run import json_line, run, write_outputs  # lazy: CasADi, when the command runs
    quiet = args.quiet

    def progress(msg):
        if not quiet:
            print(msg, file=sys.stderr, flush=True)
    from .controller import ControlModel  # lazy: CasADi, when the command runs
    try:
        cm = ControlModel(args.model, progress=progress)
        res = run(task, solver=args.solver, plant_kind=args.plant, horizon=horizon, dt=dt, duration=duration,
                  progress=progress, cm=cm)
    except TaskError as exc:          # timing that does not fit the plant (mpc.dt / --dt, --duration)
        raise UsageError(str(exc)) from None
    files = {}

    def render(tmp):                     # every output file, then committed as one transaction
        files.update(write_outputs(res, tmp, plots=not args.no_plots))
        if not args.no_plots:            # the 3-D view of the plant log, beside the figure
            _view(files, res, tmp, args.model, progress)
        files.update({k: out / Path(p).relative_to(tmp) for k, p in files.items()})
    write_folder(out, render)
    s = res.summary
    if not quiet:
        print(f"plant: {res.plant_description}", file=sys.stderr)
        for e in res.events:
            print(f"  {e}", file=sys.stderr)
        print(f"tracking rms {s['tracking_rms_m']:.3f} m, max {s['tracking_max_m']:.3f} m; min wheel load "
              f"{s['min_wheel_load_N']:.0f} N (mean per step), violations {s['violations']}; solve "
              f"{s['solve_ms_median']:.1f} ms median, {s['solve_ms_p95']:.1f} ms p95 ({s['solver']}, "
              f"N = {s['horizon']}, dt = {s['dt_s']} s)", file=sys.stderr)
        print("wrote " + ", ".join(str(p) for p in files.values()), file=sys.stderr)
    if s["infeasible"] and not quiet:
        print(f"ssmm mpc: {s['infeasible']} (safe action applied; see the log)", file=sys.stderr)
    if args.json:
        print(json_line(s))
    return 1 if s["diverged"] else 0
