"""Parameter sweeps of a scenario on Dask: a grid or a seeded Monte-Carlo.

What a sweep may vary (``NAME``):

* a model parameter: any key of the model file's ``[parameters]`` (payload, m1,
  m6, mw, ...) or a contact constant: ``mu`` (= friction), ``damping`` (tyre
  damping D), ``stiffness`` (K);
* a scenario setting: ``slope`` (ground gradient dz/dx, the ground's slope_x),
  ``slope_y``, ``speed`` (forward speed [m/s] of the wheel-speed controls: every
  speed target scaled so that r times its largest value is ``speed``).

Model parameters are run-time inputs of the generated code: the sweep renders and
compiles one model variant with ``[parameters] runtime = [the swept names]``
(ssmm/sim/variants.py runtime_variant; cached by content hash, so a rerun renders
nothing) and every run passes its values as the functions' ``params`` — a
Monte-Carlo sample costs no rendering.  Each run's values are still validated as a
model file (a negative mass is that run's error, one line).  Scenario settings cost
nothing extra.

The run list is fixed before anything runs (grid: the Cartesian product in the
order given; Monte-Carlo: ``numpy.random.default_rng(seed)`` draws each NAME's
M values in the order given), so the table depends only on the arguments, not on
where or in which order the runs execute.  Every run is one task; the variants
are prepared first (one task each), and the nominal run (the scenario as
written) gives the reference path of ``path_error`` (ssmm/fleet/kpi.py).
"""
from __future__ import annotations

import dataclasses
import functools
import itertools
import math
import re
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from derive.ground import PARAMETERS, parameter
from derive.validate import did_you_mean

from .. import limits
from ..errors import UsageError
from ..sim import scenario as scenario_mod
from ..sim.simulate import run_scenario, simulator_for
from .cluster import describe_error, run
from .kpi import kpis

CONTACT = {"mu": "friction", "friction": "friction", "damping": "damping", "stiffness": "stiffness"}
GROUND = {"slope": "slope_x", "slope_x": "slope_x", "slope_y": "slope_y"}   # sweep name -> ground parameter
SCENARIO = set(GROUND) | {"speed"}
DISTRIBUTIONS = {"uniform": ("LO", "HI"), "normal": ("MEAN", "SD"), "loguniform": ("LO", "HI")}


@dataclass(frozen=True)
class Axis:
    name: str
    kind: str               # "grid" or one of DISTRIBUTIONS
    a: float
    b: float
    n: int = 0              # grid points


# --- the arguments -------------------------------------------------------------------------
def _number(opt: str, text: str, what: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise UsageError(f"{opt}: {what} must be a number, got {text.strip()!r}") from None
    if not math.isfinite(v):
        raise UsageError(f"{opt}: {what} must be finite, got {text.strip()!r}")
    return v


def parse_param(text: str) -> Axis:
    """NAME=LO:HI:N (N points from LO to HI, both included; N = 1: LO alone)."""
    opt = f"--param {text}"
    name, sep, rng = text.partition("=")
    parts = rng.split(":")
    if not sep or not name.strip() or len(parts) != 3:
        raise UsageError(f"{opt}: expected NAME=LO:HI:N (e.g. payload=0:500:6)")
    lo, hi = _number(opt, parts[0], "LO"), _number(opt, parts[1], "HI")
    try:
        n = int(parts[2])
    except ValueError:
        raise UsageError(f"{opt}: N must be a whole number, got {parts[2]!r}") from None
    if n < 1:
        raise UsageError(f"{opt}: empty range (N = {n}; at least 1 point)")
    if hi < lo:
        raise UsageError(f"{opt}: empty range (HI {hi:g} < LO {lo:g})")
    if n > 1 and hi == lo:
        raise UsageError(f"{opt}: empty range (LO = HI with N = {n}: use N = 1)")
    return Axis(name.strip(), "grid", lo, hi, n)


def parse_sample(text: str) -> Axis:
    """NAME=uniform(LO,HI) | normal(MEAN,SD) | loguniform(LO,HI)."""
    opt = f"--sample {text}"
    name, sep, dist = text.partition("=")
    m = re.fullmatch(r"\s*([a-z]+)\(([^,()]*),([^,()]*)\)\s*", dist)
    if not sep or not name.strip() or not m:
        raise UsageError(f"{opt}: expected NAME=DIST(A,B) with DIST one of "
                         + ", ".join(f"{d}({','.join(a)})" for d, a in DISTRIBUTIONS.items()))
    kind = m.group(1)
    if kind not in DISTRIBUTIONS:
        raise UsageError(f"{opt}: unknown distribution {kind!r} (allowed: {', '.join(DISTRIBUTIONS)})")
    la, lb = DISTRIBUTIONS[kind]
    a, b = _number(opt, m.group(2), la), _number(opt, m.group(3), lb)
    if kind in ("uniform", "loguniform") and not b > a:
        raise UsageError(f"{opt}: empty range ({lb} {b:g} <= {la} {a:g})")
    if kind == "loguniform" and not a > 0:
        raise UsageError(f"{opt}: LO must be > 0 for loguniform, got {a:g}")
    if kind == "normal" and not b > 0:
        raise UsageError(f"{opt}: SD must be > 0, got {b:g}")
    return Axis(name.strip(), kind, a, b)


def model_parameters(model_path: Path) -> dict:
    try:
        return dict(tomllib.loads(Path(model_path).read_text(encoding="utf-8")).get("parameters", {}))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return {}                 # load_model reports the file itself


def check_axes(axes: list[Axis], model_path: Path, scn) -> None:
    """Every NAME known, none twice, ``speed`` only for a scenario with speed controls."""
    params = model_parameters(model_path)
    seen = set()
    for ax in axes:
        opt = "--param" if ax.kind == "grid" else "--sample"
        if ax.name in seen:
            raise UsageError(f"{opt} {ax.name}: given twice")
        seen.add(ax.name)
        if ax.name not in params and ax.name not in CONTACT and ax.name not in SCENARIO:
            hint = did_you_mean(ax.name, list(params) + list(CONTACT) + sorted(SCENARIO))
            raise UsageError(f"{opt} {ax.name}: unknown parameter{hint}; model parameters: "
                             f"{', '.join(params)}; contact: {', '.join(CONTACT)}; scenario: "
                             f"{', '.join(sorted(SCENARIO))}")
        if ax.name == "speed" and nominal_speed(scn, params) is None:
            raise UsageError(f"{opt} speed: scenario {scn.name} has no wheel-speed control "
                             "(or the model file no wheel radius r)")


def runs(axes: list[Axis], samples: int | None, seed: int) -> list[dict]:
    """The run list: NAME -> value per run."""
    if not axes:
        raise UsageError("ssmm sweep: give --param NAME=LO:HI:N ... or --sample NAME=DIST ... --samples M")
    grid = [a for a in axes if a.kind == "grid"]
    if grid and len(grid) != len(axes):
        raise UsageError("--param and --sample exclude each other (a grid or a Monte-Carlo sweep)")
    if grid:
        if samples is not None:
            raise UsageError("--samples: only with --sample (a grid has N points per --param)")
        total = math.prod(a.n for a in grid)
        limits.check("runs", " ".join(f"--param {a.name}={a.a:g}:{a.b:g}:{a.n}" for a in grid), total,
                     "runs (the product of the axes' N)")
        values = [np.linspace(a.a, a.b, a.n).tolist() for a in grid]
        return [dict(zip([a.name for a in grid], combo)) for combo in itertools.product(*values)]
    if samples is None or samples < 1:
        raise UsageError(f"--samples: must be a whole number >= 1 with --sample, got {samples!r}")
    limits.check("runs", f"--samples: {samples}", samples, "runs")
    rng = np.random.default_rng(seed)
    cols = {}
    for a in axes:
        if a.kind == "uniform":
            cols[a.name] = rng.uniform(a.a, a.b, samples)
        elif a.kind == "loguniform":
            cols[a.name] = np.exp(rng.uniform(math.log(a.a), math.log(a.b), samples))
        else:
            cols[a.name] = rng.normal(a.a, a.b, samples)
    return [{n: float(c[k]) for n, c in cols.items()} for k in range(samples)]


# --- one run -------------------------------------------------------------------------------
def nominal_speed(scn, params: dict) -> float | None:
    """The largest |speed target| of the scenario's wheel-speed controls at the rim: a
    target_speed as it is (m/s), a target in rad/s times r."""
    r = params.get("r")
    peaks = [max(abs(x) for x in c.vref[1]) * (1.0 if c.speed_unit == "m/s" else r)
             for c in scn.controls if c.type == "speed" and c.vref
             and (c.speed_unit == "m/s" or isinstance(r, (int, float)))]
    if not peaks or max(peaks) == 0:
        return None
    return float(max(peaks))


def configured(scn, values: dict, params: dict):
    """The scenario with the run's values: model overrides, ground, speed targets."""
    model = {k: dict(v) for k, v in scn.model.items()}
    ground = list(scn.ground)
    controls = list(scn.controls)
    for name, v in values.items():
        if name in GROUND:
            ground[PARAMETERS.index(GROUND[name])] = v
        elif name == "speed":
            k = v / nominal_speed(scn, params)
            controls = [dataclasses.replace(c, vref=(c.vref[0], tuple(k * x for x in c.vref[1])))
                        if c.type == "speed" and c.vref else c for c in controls]
        elif name in CONTACT:
            model.setdefault("contact", {})[CONTACT[name]] = v
        else:
            model.setdefault("parameters", {})[name] = v
    return dataclasses.replace(scn, model=model, ground=tuple(ground), controls=controls)


def runtime_names(values: dict) -> list[str]:
    """The model's names among a run's values (contact constants by their model-file key),
    in a fixed order: the run-time parameters of the sweep's one model variant."""
    return sorted({CONTACT.get(k, k) for k in values if k not in SCENARIO})


def prepare_variant(scenario: str, model_path: str, names: list[str]) -> str:
    """Render and compile the sweep's model variant, ``names`` read at run time (once;
    cached by content hash)."""
    simulator_for(scenario_mod.load(scenario), model_path, runtime=names)
    return "ok"


def on_slope(ground) -> np.ndarray:
    """The base's quaternion [qw, qx, qy, qz] resting on the plane h = slope_x x + slope_y y
    (heading +x): pitch -atan(slope_x) about y, then roll atan(slope_y) about x."""
    pitch, roll = -math.atan(parameter(ground, "slope_x")), math.atan(parameter(ground, "slope_y"))
    cp, sp, cr, sr = math.cos(pitch / 2), math.sin(pitch / 2), math.cos(roll / 2), math.sin(roll / 2)
    q = np.array([cr * cp, sr * cp, cr * sp, -sr * sp])
    return q / np.linalg.norm(q)


def run_one(scenario: str, model_path: str, values: dict, duration, nominal_xy, runtime=()) -> dict:
    """Simulate one run; its key figures (ssmm/fleet/kpi.py), or {"error": ...}.  On a
    slope the machine starts tilted onto the plane (not level, half its wheels in the air)."""
    t0 = time.perf_counter()
    try:
        scn = configured(scenario_mod.load(scenario), values, model_parameters(Path(model_path)))
        sim = simulator_for(scn, model_path, runtime=runtime)
        if parameter(scn.ground, "slope_x") or parameter(scn.ground, "slope_y"):
            if scn.initial.get("yaw", 0.0):
                raise UsageError(f"{scn.path}: initial.yaw: a slope sweep starts heading +x (yaw = 0)")
            sim.initial_state = functools.partial(sim.initial_state, orientation=on_slope(scn.ground))
        traj, _ = run_scenario(scn, model_path=model_path, duration=duration, sim=sim)
        out = kpis(traj, nominal_xy)
        if nominal_xy is None:
            out["_xy"] = np.asarray(traj.q[:, :2], dtype=float)
    except Exception as exc:
        return {"error": describe_error(exc), "seconds": time.perf_counter() - t0}
    out["seconds"] = time.perf_counter() - t0
    return out


def sweep(scenario: str, model_path: Path, plan: list[dict], duration=None, client=None, progress=None) -> dict:
    """Run the plan; {"nominal": kpis, "runs": [values + kpis per run], "seconds": ...}.
    ``client``: a callable giving a context manager with a distributed.Client, or None
    (serially in this process).  One model variant serves every run: the swept model
    parameters are its run-time inputs (module docstring)."""
    t0 = time.perf_counter()
    names = runtime_names({k: None for v in plan for k in v})
    if client is None:
        broken = None
        if names:
            try:
                prepare_variant(scenario, str(model_path), names)
            except Exception as exc:
                broken = describe_error(exc)
        nominal = run_one(scenario, str(model_path), {}, duration, None)
        bar = progress(len(plan)) if progress else None
        results = []
        for v in plan:
            results.append({"error": broken, "seconds": 0.0} if broken
                           else run_one(scenario, str(model_path), v, duration, nominal.get("_xy"), names))
            if bar:
                bar("error" not in results[-1])
    else:
        with client() as c:
            prep = c.submit(prepare_variant, scenario, str(model_path), names, pure=False) if names else None
            nominal = c.submit(run_one, scenario, str(model_path), {}, duration, None, pure=False).result()
            broken = None                               # the variant's error, reported by every run
            try:
                if prep is not None:
                    prep.result()
            except Exception as exc:
                broken = describe_error(exc)
            xy = c.scatter(nominal["_xy"], broadcast=True) if "_xy" in nominal else None
            results = [{"error": broken, "seconds": 0.0} if broken else None for _ in plan]
            todo = [i for i, r in enumerate(results) if r is None]
            bar = progress(len(plan)) if progress else None
            tasks = [(scenario, str(model_path), plan[i], duration, names) for i in todo]
            for k, (status, value) in run(c, _run_task, tasks, xy, key_prefix="sweep"):
                results[todo[k]] = value if status == "ok" else {"error": value, "seconds": 0.0}
                if bar:
                    bar("error" not in results[todo[k]])
    if "error" in nominal:
        raise UsageError(f"{scenario}: the nominal run failed: {nominal['error']}")
    nominal.pop("_xy", None)
    rows = [{"run": i, **v, **{k: x for k, x in r.items() if k != "_xy"}} for i, (v, r) in enumerate(zip(plan, results))]
    return {"nominal": nominal, "runs": rows, "seconds": time.perf_counter() - t0}


def _run_task(args, nominal_xy):
    scenario, model_path, values, duration, names = args
    return run_one(scenario, model_path, values, duration, nominal_xy, names)
