"""``ssmm simulate`` and the demo's simulation: parse, run (ssmm/sim/simulate.py), write the
log, the figures and the 3-D view (ssmm/view: the command line sits above both)."""
from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

from derive.validate import Fields

from ..options import seed
from ..transaction import write_folder
from ..view.page import view_of_log
from . import log as simlog, scenario as scenario_mod, tracking
from .errors import ScenarioError, SimulationDiverged
from .plots import plot_log
from .scenario import available
from .sensors import Noise, noisy_log_table
from .simulate import check_engine, run_scenario


class ProgressBar:
    """A plain-text progress bar on stderr (redrawn in place on a terminal, a line
    every 10 % otherwise)."""

    def __init__(self, label: str, stream=None, width: int = 30):
        self.label, self.stream, self.width = label, stream or sys.stderr, width
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.last, self.t0 = -1, time.perf_counter()

    def __call__(self, frac: float, t: float, total: float):
        if frac == 0:
            self.t0 = time.perf_counter()
            return
        pct = int(frac * 100)
        if not self.tty and pct // 10 == self.last // 10 and frac < 1:
            return
        if self.tty and pct == self.last and frac < 1:
            return
        self.last = pct
        n = int(frac * self.width)
        el = time.perf_counter() - self.t0
        line = (f"{self.label} [{'#' * n}{'.' * (self.width - n)}] {pct:3d}%  t = {t:.2f}/{total:g} s  "
                f"({el:.1f} s, {t / el if el > 0 else 0:.1f}x real time)")
        if self.tty:
            self.stream.write("\r" + line + ("\n" if frac >= 1 else ""))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()


def cmd_simulate(args) -> int:
    engine = check_engine(getattr(args, "engine", "ssmm"))
    scn = scenario_mod.load(args.scenario)
    if getattr(args, "method", None) is not None:
        Fields(ScenarioError).choice("--method", args.method, scenario_mod.METHODS)
        if engine != "ssmm":
            raise ScenarioError("--method: only for --engine ssmm (MuJoCo steps implicitfast)")
        scn = dataclasses.replace(scn, method=args.method)
    model_path = args.model if getattr(args, "model", None) else None
    bar = None if args.no_progress else ProgressBar(scn.name if engine == "ssmm" else f"{scn.name} (mujoco)")
    tyres = tyre_factors(getattr(args, "tyre_stiffness", None) or [])
    traj, sim = run_scenario(scn, model_path=model_path, duration=args.duration, dt=args.dt, progress=bar,
                             progress_msg=lambda m: print(m, file=sys.stderr), engine=engine,
                             tyre_stiffness=tyres or None)
    if args.sensor_noise:
        cols = traj.columns()
        out = simlog.write_log(args.out, cols, noisy_log_table(cols, traj.table(), Noise(), seed=args.seed))
    else:
        out = traj.write(args.out)
    skipped = scenario_mod.ignored(scn, sim.model)
    if skipped:
        print(f"ssmm: note: {scn.path}: gains for joints model {sim.model.name} does not have, ignored "
              f"(its joints take the model's): {', '.join(skipped)}", file=sys.stderr)
    note = tracking.warning(traj.control_check)
    if note:
        print(f"ssmm: {out}: {note}", file=sys.stderr)
    tracking.write_note(out, scn.name, note)
    print(f"{out}: {len(traj.rows)} rows, t = 0 .. {traj.t[-1]:g} s ({traj.wall_time:.2f} s, "
          f"{traj.t[-1] / max(traj.wall_time, 1e-9):.1f}x real time, dt = {sim.dt:g} s, {sim.method})")
    if args.plot:                        # the figures as one transaction
        pngs = []
        write_folder(Path(args.plot), lambda tmp: pngs.extend(p.name for p in plot_log(out, tmp, title=scn.name)))
        for name in pngs:
            print(Path(args.plot) / name)
    if args.view:                        # the 3-D view, beside the plots (or the log)
        print(view_of_log(out, Path(args.plot or out.parent) / f"{out.stem}_view.html", model_path,
                          ground=scn.ground, title=scn.name))
    if traj.diverged is not None:
        raise SimulationDiverged(f"{traj.diverged}; log kept up to t = {traj.t[-1]:g} s in {out}",
                                 traj.diverged.time, traj.diverged.quantity, out)
    return 0


def tyre_factors(items) -> dict:
    """``--tyre-stiffness WHEEL=FACTOR`` (repeated) -> {wheel: factor}; the wheel and the range are
    checked by the engine (mujoco_engine.check_tyre_stiffness)."""
    out = {}
    for item in items:
        name, eq, val = item.partition("=")
        try:
            f = float(val) if eq and name else None
        except ValueError:
            f = None
        if f is None:
            raise ScenarioError(f"--tyre-stiffness: {item!r}: expected WHEEL=FACTOR (a wheel of the model, a factor such as 0.1)")
        if name in out:
            raise ScenarioError(f"--tyre-stiffness: {name} given twice")
        out[name] = f
    return out


def add_parser(sub, add) -> None:
    """Register ``ssmm simulate`` (called from ssmm/cli.py's build_parser)."""
    s = add("simulate", cmd_simulate, "simulate a scenario (scenarios/*.toml) and write a CSV log")
    s.add_argument("--scenario", required=True,
                   help=f"scenario name ({', '.join(available())}) or a .toml file")
    s.add_argument("--out", required=True, help="CSV log to write")
    s.add_argument("--duration", type=float, help="simulated time [s] (default: the scenario's)")
    s.add_argument("--dt", type=float, help="integration step [s] (default: the scenario's; "
                   "MuJoCo: the control period, at most 2 ms)")
    s.add_argument("--method", metavar="{euler,rk4,implicit}",
                   help="integration method (default: the scenario's): euler = semi-implicit Euler; implicit = "
                        "the same, linearly implicit in the contact forces (larger steps: docs/simulation.md)")
    s.add_argument("--engine", default="ssmm", metavar="{ssmm,mujoco}",
                   help="ssmm (the generated model in the C loop, default) or mujoco (the model's MJCF, "
                        "ssmm/sim/mujoco_engine.py)")
    s.add_argument("--tyre-stiffness", action="append", metavar="WHEEL=FACTOR",
                   help="--engine mujoco: that wheel's contact stiffness times FACTOR (a soft or under-inflated "
                        "tyre; repeatable)")
    s.add_argument("--plot", metavar="DIR", help="write PNG figures into DIR")
    s.add_argument("--view", action="store_true", help="also write the 3-D view (ssmm view) as "
                   "LOG_view.html, in the --plot folder or beside the log")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.add_argument("--sensor-noise", action="store_true",
                   help="add the default sensor noise (ssmm/sim/sensors.py) to the logged streams")
    s.add_argument("--seed", type=seed, default=0, help="seed of the sensor noise (a whole number >= 0; default 0)")


def demo(out_dir: Path | str = "out/demo", duration: float = 4.0, model_path=None) -> list[Path]:
    """The main job's simulation (``ssmm demo``): the straight scenario for a few seconds, log + PNGs."""
    out_dir = Path(out_dir)
    scn = scenario_mod.load("straight")
    traj, sim = run_scenario(scn, model_path=model_path, duration=duration,
                             progress=ProgressBar("demo: straight"),
                             progress_msg=lambda m: print(m, file=sys.stderr))
    log_path = traj.write(out_dir / "straight.csv")
    paths = [log_path] + plot_log(log_path, out_dir, title=f"straight ({_contact_label(sim)})")
    paths.append(view_of_log(log_path, out_dir / "straight_view.html", model_path, title="demo: straight"))
    print(f"simulated the straight scenario for {duration:g} s in {traj.wall_time:.1f} s "
          f"({duration / max(traj.wall_time, 1e-9):.0f}x real time, dt = {sim.dt:g} s, {sim.nc} contact points):")
    for p in paths:
        print(f"  {p}")
    if traj.diverged is not None:
        raise traj.diverged
    return paths


def _contact_label(sim) -> str:
    c = sim.model.contact
    return "continuous rim" if c.wheel_contact == "rim" else f"{c.wheel_points}-point rim"
