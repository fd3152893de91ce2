#!/usr/bin/env python3
"""The paper model's straight speed and turn-in-place yaw rate as long time averages, with the
slip step (ssmm/sim/integrator.c slip_step) against a 10x finer step and the resolved
relaxation (issue 33 item 5's criterion: within 1 %), and the other steps beside them.

The paper model (models/cat262c_paper.toml, 32-gon wheels, D = 1e3) hops and is chaotic: a
1e-7 rad change of the initial yaw moves a 6-s run's yaw rate by ~10 %, so a run's mean over a
few seconds is one sample of a wide distribution (bench/bench_slip.py averages ensembles of
short runs).  A chaotic run that forgets its start is ergodic: its time average converges to the
same mean as the ensemble's, with a variance 2 tau sigma^2 / T (sigma: the figure's spread
between log samples, tau: its integrated autocorrelation time, T: the averaging time).  So each
variant runs once, long, and its figure is the time average after T0 (the spin-up and the
ramp of the speed reference are over), with

* tau estimated from the series (ssmm/data/statistics.py n_effective, Geyer's initial positive
  sequence; tau = (samples / n_eff) x the sampling interval);
* its standard error by batch means: the scatter of the means of contiguous batches of at
  least BATCH_TAUS x tau (and at least MIN_BATCH s) over sqrt(batches), and sigma / sqrt(n_eff);
  the figure's error `se` is the larger of the two (a long run has many batches and the two
  agree; a short one has few, and its batch-means error is itself uncertain);
* ratios between variants (independent runs) with the relative errors added in quadrature.

Figures: `straight` — the mean forward speed (body x, v[3]) of the log samples; `turn_in_place`
— the world yaw rate, from the increments of the heading between log samples (each interval's
mean rate exactly, so the time average is the heading's change over the averaging time).
Runs log at LOG_RATE (a long run's log in memory; the straight speed's tau is ~2 s, the
heading increments are exact whatever the rate).

`straight` does not stay chaotic: after tens to hundreds of seconds (75, 205 and 455 s in
three runs) the machine falls into a regular regime at the target speed (2.000 ± 0.004 m/s, the
base's height scattering by 0.4 mm instead of 2.2 .. 2.7 mm) and stays there.  Its figure is the
chaotic regime's (the scenario's 10 s are in it): the average up to the first window of WINDOW s
in which the height scatters by less than HOP_Z (chaotic_until), printed with the time the
regime ended (the unloaded shares are over the whole run).  `turn_in_place` stayed in its
regime throughout 4000 s.

Variants (dt = 2.5e-4 s, the scenarios' step): step (euler, slip_step), step/10 (euler at
dt / 10), resolved (euler_resolved_slip: every sliding point's relaxation by RK4 in sub-steps
of D/K, the exact relaxation over each step), held (euler_held_slip: the step before slip_step)
and implicit, implicit/10 (the linearly implicit step at dt and dt / 10).  Each line also gives
the share of integration steps each wheel carries no load (the hopping), after T0.

Run lengths (simulated seconds after T0) are set per variant so that the ratios against the
step come out with a relative standard error near 0.4 % (turn_in_place) and 0.3 % (straight) within ~30 CPU minutes: the finer and
the resolved runs cost 8x and 15x the step per simulated second.  --scale multiplies every length.

Independent repetitions: --yaw (another initial yaw: after a few tau the runs are unrelated)
with --length VARIANT=SECONDS, and --pool FILE.json ... to pool this run's variants with
earlier results (means weighted by their averaging times) and print the ratios of the pools.

Usage: python bench/bench_slip_turn.py [--scale S] [--variants step step/10 ...]
           [--scenarios straight turn_in_place] [--length VARIANT=SECONDS ...] [--yaw RAD]
           [--pool JSON ...] [--json FILE] [--save FILE.npz]
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from derive.model import BUILTIN_MODELS  # noqa: E402
from ssmm.data.statistics import n_effective  # noqa: E402
from ssmm.sim import scenario  # noqa: E402
from ssmm.sim.simulate import run_scenario  # noqa: E402

PAPER = BUILTIN_MODELS / "cat262c_paper.toml"
DT = 2.5e-4
T0 = 5.0              # averaging starts here [s]: spin-up (reference ramp 0 .. 1 s) and transient over
LOG_RATE = 20.0       # log samples per second of the long runs
BATCH_TAUS = 20       # a batch spans at least this many integrated autocorrelation times (at 10 the
                      # batch-means error of an AR(1) series comes out ~3 % low: tests/test_sim_slip.py)
MIN_BATCH = 2.0       # ... and at least this long [s]
MIN_BATCHES = 5       # ... unless fewer than this many batches would fit (then shorter ones)
WINDOW, HOP_Z = 10.0, 1e-3   # straight's chaotic regime: the base height's scatter over 10 s above
                             # 1 mm (chaotic 2.2 .. 2.7 mm, the regular regime 0.4 mm)
VARIANTS = {"step": ("euler", 1), "step/10": ("euler", 10), "resolved": ("euler_resolved_slip", 1),
            "held": ("euler_held_slip", 1), "implicit": ("implicit", 1), "implicit/10": ("implicit", 10)}
# simulated seconds after T0 per scenario and variant (--scale multiplies them)
LENGTHS = {"turn_in_place": {"step": 4000, "step/10": 1000, "resolved": 800, "held": 400,
                             "implicit": 400, "implicit/10": 100},
           "straight": {"step": 400, "step/10": 300, "resolved": 300, "held": 200,
                        "implicit": 200, "implicit/10": 50}}
RATIOS = (("step", "step/10"), ("step", "resolved"), ("step/10", "resolved"), ("held", "resolved"),
          ("implicit", "step"), ("implicit/10", "step"))


def heading(q) -> np.ndarray:
    """The base's heading (yaw of its x axis about the world z) from the quaternion columns
    [qw, qx, qy, qz] (q[:, 3:7]), unwrapped."""
    w, x, y, z = q[:, 3], q[:, 4], q[:, 5], q[:, 6]
    return np.unwrap(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def chaotic_until(traj, t0: float = T0) -> float | None:
    """The end of `straight`'s chaotic regime: the start of the first window of WINDOW s after
    t0 in which the base's height scatters by less than HOP_Z (the regular regime at the target
    speed, which `straight` falls into after tens to hundreds of seconds, and stays), None when
    the run stays chaotic throughout."""
    t, z = traj.t, traj.q[:, 2]
    for a in np.arange(t0, t[-1] - WINDOW + 1e-9, WINDOW):
        sel = (t >= a - 1e-9) & (t < a + WINDOW - 1e-9)
        if z[sel].std() < HOP_Z:
            return float(a)
    return None


def series(name: str, traj, t0: float = T0, t1: float | None = None) -> tuple[np.ndarray, float]:
    """The figure's series from t0 (up to t1) and its sampling interval: `turn_in_place`'s mean
    yaw rate over each interval between log samples, `straight`'s forward speed at the samples."""
    t = traj.t
    sel = (t >= t0 - 1e-9) & (t <= (np.inf if t1 is None else t1) + 1e-9)
    dt = float(t[1] - t[0])
    if name == "turn_in_place":
        return np.diff(heading(traj.q[sel])) / np.diff(t[sel]), dt
    return traj.v[sel, 3].copy(), dt


def time_average(x, dt: float, batch: float | None = None) -> dict:
    """Mean of a stationary correlated series x (sampling interval dt) with its standard error
    by batch means (batches of `batch` s, default max(MIN_BATCH, BATCH_TAUS tau); tau, the
    integrated autocorrelation time, from Geyer's effective sample size) and by sigma / sqrt(n_eff);
    `se` is the larger."""
    x = np.asarray(x, float)
    n = len(x)
    neff = n_effective(x)
    tau = n / neff * dt
    if batch is None:
        batch = max(MIN_BATCH, BATCH_TAUS * tau)
    k = max(min(int(math.ceil(batch / dt - 1e-9)), n // MIN_BATCHES), 1)   # a short series: shorter
    nb = n // k                                                             # batches (se_neff then rules)
    if nb < 2:
        raise ValueError(f"time_average: {n} samples are fewer than two batches")
    means = x[n - nb * k:].reshape(nb, k).mean(axis=1)         # the last nb whole batches
    se_batch, se_neff = float(means.std(ddof=1) / math.sqrt(nb)), float(x.std() / math.sqrt(neff))
    return {"mean": float(x.mean()), "se": max(se_batch, se_neff), "se_batch": se_batch,
            "se_neff": se_neff, "tau": float(tau), "batch": k * dt,
            "batches": int(nb), "sigma": float(x.std()), "seconds": n * dt}


def ratio(a: dict, b: dict) -> tuple[float, float]:
    """a / b of two independent time averages and its standard error (relative errors in quadrature)."""
    r = a["mean"] / b["mean"]
    return r, abs(r) * math.hypot(a["se"] / a["mean"], b["se"] / b["mean"])


def long_run(name: str, method: str, dt: float, length: float, model=PAPER, log_rate=LOG_RATE, yaw=0.0):
    """One run of scenario `name` for T0 + length s (initial yaw offset by `yaw`); the
    trajectory and its CPU seconds."""
    scn = scenario.load(name)
    scn.method = method
    scn.log_rate = log_rate
    scn.initial["yaw"] = scn.initial.get("yaw", 0.0) + yaw
    c0 = time.process_time()
    traj, _ = run_scenario(scn, model_path=model, dt=dt, duration=T0 + length, stats_after=T0)
    if traj.diverged is not None:
        raise RuntimeError(f"{name} ({method}, dt {dt:g}) diverged: {traj.diverged}")
    return traj, time.process_time() - c0


def pooled(runs: list[dict]) -> dict:
    """Independent long runs of one variant as one time average: the means weighted by their
    averaging times, the standard errors combined accordingly."""
    T = sum(e["seconds"] for e in runs)
    out = {"mean": sum(e["seconds"] * e["mean"] for e in runs) / T,
           "se": math.sqrt(sum((e["seconds"] * e["se"]) ** 2 for e in runs)) / T,
           "seconds": T, "cpu": sum(e["cpu"] for e in runs), "runs": runs,
           "unloaded": [sum(e["seconds"] * e["unloaded"][w] for e in runs) / T for w in range(len(runs[0]["unloaded"]))]}
    return out


def runs_of(e: dict) -> list[dict]:
    return e["runs"] if "runs" in e else [e]


def print_ratios(r: dict) -> None:
    for a, b in RATIOS:
        if a in r and b in r:
            q, dq = ratio(r[a], r[b])
            r[f"{a} : {b}"] = [q, dq]
            print(f"  {a + ' / ' + b:22s} {q:7.4f} ± {dq:.4f}", flush=True)


def parse_lengths(items) -> dict:
    out = {}
    for it in items or []:
        lab, _, val = it.partition("=")
        if lab not in VARIANTS:
            raise ValueError(f"--length: {it!r}: the variant must be one of {', '.join(VARIANTS)}")
        try:
            out[lab] = float(val)
        except ValueError:
            raise ValueError(f"--length: {it!r}: SECONDS must be a number") from None
        if not out[lab] > 0:
            raise ValueError(f"--length: {it!r}: SECONDS must be positive")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scale", type=float, default=1.0, help="multiply every run length")
    ap.add_argument("--length", action="append", metavar="VARIANT=SECONDS",
                    help="this variant's run length (simulated seconds after T0), instead of the table's")
    ap.add_argument("--yaw", type=float, default=0.0,
                    help="initial yaw [rad] (a run with another, e.g. 1e-7, is an independent repetition)")
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument("--scenarios", nargs="+", default=list(LENGTHS), choices=list(LENGTHS))
    ap.add_argument("--pool", nargs="+", default=[], metavar="JSON",
                    help="earlier --json results (other --yaw) pooled with this run's, variant by variant")
    ap.add_argument("--json", help="write the results as JSON")
    ap.add_argument("--save", help="write every run's series (the figure after T0) to this .npz")
    args = ap.parse_args(argv)
    if not args.scale > 0:
        print("--scale: must be positive", file=sys.stderr)
        return 2
    try:
        lengths = parse_lengths(args.length)
        earlier = [json.loads(Path(f).read_text()) for f in args.pool]
    except (ValueError, OSError) as exc:
        print(exc if isinstance(exc, ValueError) else f"--pool: {exc}", file=sys.stderr)
        return 2
    res, saved = {}, {}
    for name in args.scenarios:
        unit = "world yaw rate [rad/s]" if name == "turn_in_place" else "forward speed [m/s]"
        print(f"\n== {name}, paper model ({PAPER.name}), dt = {DT:g} s, initial yaw {args.yaw:g} rad: "
              f"time average of the {unit} after {T0:g} s ± standard error", flush=True)
        print(f"  {'variant':12s} {'mean':>8s} {'± se':>8s} {'(rel)':>8s} {'se(batch)':>9s} {'se(n_eff)':>9s} {'tau [s]':>7s} "
              f"{'batch':>6s} {'n':>4s} {'T [s]':>6s}  unloaded fl/fr/rl/rr   CPU [s]")
        res[name] = r = {}
        for lab in args.variants:
            method, div = VARIANTS[lab]
            length = lengths.get(lab, LENGTHS[name][lab] * args.scale)
            traj, cpu = long_run(name, method, DT / div, length, yaw=args.yaw)
            until = chaotic_until(traj) if name == "straight" else None     # (the turn's height
            # scatters by less than HOP_Z while it hops; in 4000 s it did not change regime)
            x, h = series(name, traj, t1=until)
            e = time_average(x, h)
            e["regular_from"] = until
            saved[f"{name} {lab}"] = x
            share = traj.stats.get("no_load_share", {})
            e["unloaded"] = [float(share[w]) for w in traj.wheel_names]
            e["cpu"], e["yaw"] = cpu, args.yaw
            r[lab] = e
            print(f"  {lab:12s} {e['mean']:8.5f} {e['se']:8.5f} {100 * e['se'] / abs(e['mean']):7.3f}% "
                  f"{e['se_batch']:9.5f} {e['se_neff']:9.5f} {e['tau']:7.3f} {e['batch']:6.1f} {e['batches']:4d} {e['seconds']:6.0f}  "
                  f"{' / '.join(f'{s:.2f}' for s in e['unloaded'])}   {cpu:7.1f}"
                  + ("" if until is None else f"   (regular from t = {until:g} s: averaged up to there)"), flush=True)
            if args.json:
                Path(args.json).write_text(json.dumps(res, indent=1))
        print_ratios(r)
    if earlier:
        names = list(dict.fromkeys([n for d in earlier for n in d] + list(res)))
        for name in names:
            labs = list(dict.fromkeys([k for d in earlier + [res] for k in d.get(name, {}) if k in VARIANTS]))
            r = {lab: pooled([e for d in earlier + [res] if lab in d.get(name, {}) for e in runs_of(d[name][lab])])
                 for lab in labs}
            res[name] = r
            print(f"\n== {name}, pooled over the runs of this and the earlier results ({', '.join(args.pool)})")
            for lab, e in r.items():
                print(f"  {lab:12s} {e['mean']:8.5f} ± {e['se']:.5f} ({100 * e['se'] / abs(e['mean']):.3f} %), "
                      f"{len(e['runs'])} run(s), {e['seconds']:.0f} s, CPU {e['cpu']:.0f} s", flush=True)
            print_ratios(r)
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=1))
    if args.save:
        np.savez(args.save, **saved)
    return 0


if __name__ == "__main__":
    sys.exit(main())
