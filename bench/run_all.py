#!/usr/bin/env python3
"""Forward-dynamics benchmark of the generated code against CasADi and Pinocchio.

Times one forward-dynamics evaluation of the full 11-DOF model, all in one run:

* generated C (generated/c) at -O2 and at -O3 -march=native, C driver
  bench/c/bench_fd.c (cc -std=c99, no LTO: the call is a real call);
* the generated NumPy module on a batch of 10000 states (ns per state);
* CasADi: the generated casadi.Function called from Python (one state per
  call, with NumPy and with casadi.DM inputs), and CasADi's own C code
  generation of that Function (CodeGenerator, with_header) at both flag sets,
  C driver bench/c/bench_casadi.c;
* Pinocchio's C++ ABA with external forces (Convention::LOCAL, the default),
  g++ -O3 -march=native -DNDEBUG, C++ driver bench/c/bench_pin.cpp; the model
  is built in Python from our URDF (buildModelFromUrdf + JointModelFreeFlyer),
  saved with saveToBinary and loaded by the driver; plus, for information, ABA
  with Convention::WORLD, without fext, and pin.aba called from Python.

Compiled drivers loop over 1000 precomputed random states for SECONDS per
repeat; every stage runs once per round, round after round, and the best
repeat is reported.  The ranking clock is the thread's CPU time
(CLOCK_THREAD_CPUTIME_ID / time.thread_time_ns), which on a shared machine
does not count the time other processes hold the CPU; the best wall-clock
figure (CLOCK_MONOTONIC) is printed next to it (--clock wall ranks by it).

Every driver is cached in build/bench keyed by a hash of its sources, flags,
compiler and (for Pinocchio) the Pinocchio and Eigen versions, so only the
first run pays the ~100 s Pinocchio build.  All drivers first write their
outputs for every state; these are compared with the generated C at -O2
(max relative error < 1e-10), so every line of the table times the same
computation.

A stage that cannot be built or run (Pinocchio headers missing, no compiler,
...) is reported and skipped; the exit status is non-zero only when our own
code fails (generated C, NumPy, generated CasADi module) or a target disagrees
with it.

Usage: python bench/run_all.py [--quick] [--seconds S] [--repeats R] [--rounds K]
           [--clock cpu|wall] [--pin-asserts] [--skip STAGE ...] [--json FILE]
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import sysconfig
import tempfile
import time
import traceback
from pathlib import Path

import casadi as ca
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CSRC = ROOT / "bench" / "c"
BUILD = ROOT / "build" / "bench"
GEN = ROOT / "generated"
NAME = "cat262c"
sys.path.insert(0, str(ROOT))

from derive.emit.targets import TARGETS  # noqa: E402
from derive.model import load_model  # noqa: E402
from derive.urdf import to_urdf  # noqa: E402
from ssmm.backends import import_file  # noqa: E402

NQ, NV, NTAU, NB = 12, 11, 5, 6
NFEXT = 6 * NB
REC = NQ + NV + NTAU + NFEXT + 3
GRAVITY = (0.0, 0.0, -9.81)
TOL = 1e-10
PIN_NAME = "Pinocchio C++ aba (with fext)"

C_FLAGS = {"O2": ["-O2"], "O3native": ["-O3", "-march=native"]}
PIN_FLAGS = ["-O3", "-march=native", "-DNDEBUG", "-DBOOST_MPL_LIMIT_LIST_SIZE=30",
             "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30", "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
             "-Wno-deprecated-declarations"]


class Skip(Exception):
    """A stage that cannot run here (missing tool or library): report and go on."""


def log(msg: str = "") -> None:
    print(msg, flush=True)


# --------------------------------------------------------------------------- states

def make_states(n: int, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    q = np.empty((n, NQ))
    q[:, :3] = rng.normal(size=(n, 3))
    quat = rng.normal(size=(n, 4))
    q[:, 3:7] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    q[:, 7:] = rng.uniform(-np.pi, np.pi, size=(n, NQ - 7))
    v = rng.normal(size=(n, NV))
    tau = 100.0 * rng.normal(size=(n, NTAU))
    fext = 100.0 * rng.normal(size=(n, NFEXT))
    g = np.tile(GRAVITY, (n, 1))
    return {"q": q, "v": v, "tau": tau, "fext": fext, "gravity": g}


def pack(states: dict) -> np.ndarray:
    return np.ascontiguousarray(np.hstack([states[k] for k in ("q", "v", "tau", "fext", "gravity")]))


def max_rel_err(a: np.ndarray, ref: np.ndarray) -> float:
    """max over states of max|a - ref| / max|ref|."""
    a, ref = np.atleast_2d(a), np.atleast_2d(ref)
    scale = np.maximum(np.abs(ref).max(axis=1), 1e-300)
    return float((np.abs(a - ref).max(axis=1) / scale).max())


# --------------------------------------------------------------------------- builds

def tool_version(tool: str) -> str:
    try:
        return subprocess.run([tool, "--version"], capture_output=True, text=True).stdout.splitlines()[0]
    except (OSError, IndexError):
        raise Skip(f"no working `{tool}` on PATH")


def build(name: str, cmd_tail: list, compiler: str, inputs: list, extra_key: str = "") -> tuple[Path, float | None]:
    """Compile (cached): `compiler ... -o OUT`; returns (binary, seconds spent or None if cached)."""
    h = hashlib.sha256()
    for p in inputs:
        h.update(str(p).encode() + b"\0" + Path(p).read_bytes())
    h.update(json.dumps([compiler, tool_version(compiler), cmd_tail, extra_key]).encode())
    key = h.hexdigest()[:16]
    out = BUILD / f"{name}-{key}"
    if out.is_file():
        return out, None
    BUILD.mkdir(parents=True, exist_ok=True)
    for old in BUILD.glob(f"{name}-*"):
        if old.is_file() and len(old.name) == len(out.name):
            old.unlink()
    fd, tmp = tempfile.mkstemp(prefix=f".{name}-", dir=BUILD)
    os.close(fd)
    cmd = [compiler, *cmd_tail[:-1], "-o", tmp, *cmd_tail[-1]]
    log(f"  building {name}: {' '.join(cmd)}")
    t0 = time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if res.returncode != 0:
        os.unlink(tmp)
        err = [ln for ln in res.stderr.splitlines() if "error" in ln][:5] or res.stderr.splitlines()[-5:]
        raise RuntimeError(f"building {name} failed:\n    " + "\n    ".join(err))
    os.chmod(tmp, 0o755)
    os.replace(tmp, out)
    return out, dt


def run_driver(binary: Path, states: Path, out: Path, seconds: float, repeats: int, extra=()) -> tuple[list, np.ndarray]:
    cmd = [str(binary), str(states), str(out), str(seconds), str(repeats), *map(str, extra)]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"{binary.name} failed ({res.returncode}): {res.stderr.strip()[-500:]}")
    ns = [(float(ln.split()[1]), float(ln.split()[2])) for ln in res.stdout.splitlines()
          if ln.startswith("ns/call")]
    if len(ns) != repeats:
        raise RuntimeError(f"{binary.name}: unexpected output {res.stdout!r}")
    return ns, np.fromfile(out, dtype="<f8").reshape(-1, NV)


# --------------------------------------------------------------------------- pinocchio

def cmeel_prefix() -> Path:
    try:
        import cmeel  # noqa: F401  # lazy: optional (Pinocchio's headers)
        cand = [Path(cmeel.__file__).resolve().parents[1] / "cmeel.prefix"]
    except ImportError:
        cand = []
    cand += [Path(p) / "cmeel.prefix" for p in sys.path if p]
    cand.append(Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix")
    for c in cand:
        if (c / "include" / "pinocchio").is_dir():
            return c
    raise Skip("Pinocchio C++ headers not found (no cmeel.prefix/include/pinocchio; `pip install pin`)")


def eigen_include(prefix: Path) -> Path:
    cand = [prefix / "include" / "eigen3", Path("/usr/include/eigen3"), Path("/usr/local/include/eigen3")]
    try:
        res = subprocess.run(["pkg-config", "--cflags-only-I", "eigen3"], capture_output=True, text=True)
        cand += [Path(t[2:]) for t in res.stdout.split() if t.startswith("-I")]
    except OSError:
        pass
    for c in cand:
        if (c / "Eigen" / "Core").is_file():
            return c
    raise Skip("Eigen headers not found (apt-get install libeigen3-dev)")


def pin_setup(states: dict, work: Path):
    """Pinocchio model from our URDF, saved binary, and the states in its conventions."""
    try:
        import pinocchio as pin  # lazy: Pinocchio, optional
    except ImportError as exc:
        raise Skip(f"`import pinocchio` failed: {exc}")
    model = load_model()
    urdf = work / f"{NAME}.urdf"
    urdf.write_text(to_urdf(model))
    pm = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
    pm.gravity.linear = np.array(GRAVITY)
    if (pm.nq, pm.nv) != (NQ, NV):
        raise RuntimeError(f"URDF model has nq, nv = {pm.nq}, {pm.nv}")
    jid = [pm.getJointId("root_joint")] + [pm.getJointId(b.name) for b in model.bodies[1:]]
    if any(j >= pm.njoints for j in jid):
        raise RuntimeError(f"joint names do not match: {list(pm.names)}")
    iq = np.array([pm.joints[j].idx_q for j in jid[1:]])
    iv = np.array([pm.joints[j].idx_v for j in jid[1:]])
    binpath = work / f"pin_model_{NAME}.bin"
    pm.saveToBinary(str(binpath))

    def to_pin_v(x):  # our [ang; lin; joints] -> Pinocchio [lin; ang; joints by id]
        y = np.zeros(x.shape[:-1] + (pm.nv,))
        y[..., :3], y[..., 3:6] = x[..., 3:6], x[..., :3]
        y[..., iv] = x[..., 6:]
        return y

    def from_pin_v(y):
        return np.concatenate([y[..., 3:6], y[..., :3], y[..., iv]], axis=-1)

    n = len(states["q"])
    q = np.zeros((n, pm.nq))
    q[:, :3], q[:, 3:6], q[:, 6] = states["q"][:, :3], states["q"][:, 4:7], states["q"][:, 3]
    q[:, iq] = states["q"][:, 7:]
    v = to_pin_v(states["v"])
    tau = to_pin_v(np.hstack([np.zeros((n, 6)), states["tau"]]))
    fe = np.zeros((n, pm.njoints, 6))
    for i, j in enumerate(jid):
        fe[:, j, :3] = states["fext"][:, 6 * i + 3:6 * i + 6]   # linear <- force
        fe[:, j, 3:] = states["fext"][:, 6 * i:6 * i + 3]       # angular <- moment
    packed = np.ascontiguousarray(np.hstack([q, v, tau, fe.reshape(n, -1)]))
    return pin, pm, binpath, packed, (q, v, tau, fe), from_pin_v


# --------------------------------------------------------------------------- main

def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="short run (1 round x 3 repeats x 0.1 s per stage)")
    ap.add_argument("--seconds", type=float, help="seconds per timing repeat (default 0.5)")
    ap.add_argument("--repeats", type=int, help="timing repeats per round (default 5)")
    ap.add_argument("--rounds", type=int, help="rounds over all stages, best repeat is reported (default 3)")
    ap.add_argument("--states", type=int, default=1000, help="precomputed states per driver")
    ap.add_argument("--batch", type=int, default=10000, help="NumPy batch size")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--skip", nargs="*", default=[], choices=["c", "numpy", "casadi", "casadi-codegen", "pinocchio"])
    ap.add_argument("--pin-asserts", action="store_true",
                    help="also time Pinocchio built without -DNDEBUG (assertions on; one more ~100 s build)")
    ap.add_argument("--clock", choices=["cpu", "wall"], default="cpu",
                    help="rank by thread CPU time (default: robust on a shared machine) or wall clock")
    ap.add_argument("--json", type=Path, default=BUILD / "results.json", help="also write the results here")
    args = ap.parse_args(argv)
    seconds = args.seconds or (0.1 if args.quick else 0.5)
    repeats = args.repeats or (3 if args.quick else 5)
    rounds = args.rounds or (1 if args.quick else 3)

    BUILD.mkdir(parents=True, exist_ok=True)
    rows: list[dict] = []           # name, ns (best), med, err, group
    notes: list[str] = []
    failed_ours: list[str] = []
    build_times: dict[str, float | None] = {}

    states = make_states(args.states, args.seed)
    states_file = BUILD / "states_ours.f64"
    pack(states).astype("<f8").tofile(states_file)
    outputs: dict[str, np.ndarray] = {}

    def stage(label: str, ours: bool, fn):
        try:
            fn()
        except Skip as exc:
            notes.append(f"{label}: skipped — {exc}")
            log(f"  [skip] {label}: {exc}")
        except Exception as exc:  # noqa: BLE001 — report and continue with the other stages
            msg = f"{label}: FAILED — {type(exc).__name__}: {exc}"
            notes.append(msg)
            log(f"  [fail] {msg}")
            if os.environ.get("SSMM_BENCH_DEBUG"):
                traceback.print_exc()
            if ours:
                failed_ours.append(label)

    def add(name, ns_pairs, group="", per="call"):
        """ns_pairs: (wall, cpu) ns per call of every repeat; the chosen clock ranks."""
        wall, cpu = [p[0] for p in ns_pairs], [p[1] for p in ns_pairs]
        pick = cpu if args.clock == "cpu" else wall
        rows.append({"name": name, "ns": min(pick), "median": statistics.median(pick),
                     "wall_best": min(wall), "cpu_best": min(cpu), "wall": wall, "cpu": cpu,
                     "group": group, "per": per})

    log(f"ssmm forward-dynamics benchmark — model {NAME}, nq {NQ}, nv {NV}; "
        f"{args.states} states; {rounds} round(s) x {repeats} repeats x {seconds} s per stage, best reported")
    log(f"  machine: {cpu_name()}, {os.cpu_count()} CPUs, load average {load_avg()}; "
        f"Python {platform.python_version()}, NumPy {np.__version__}, {versions()}"
        + (f", OPENBLAS_CORETYPE={os.environ['OPENBLAS_CORETYPE']}" if os.environ.get("OPENBLAS_CORETYPE") else ""))

    # ---- phase 1: build everything (nothing is timed while compilers run)
    log("build:")
    bins: dict[str, Path] = {}

    def build_c():
        tool_version("cc")
        for tag, flags in C_FLAGS.items():
            src = [CSRC / "bench_fd.c", GEN / TARGETS["c"].path(NAME, "source")]
            tail = ["-std=c99", *flags, f"-I{(GEN / TARGETS['c'].path(NAME, 'header')).parent}", f"-I{CSRC}", *map(str, src), ["-lm"]]
            bins[f"c-{tag}"], build_times[f"c-{tag}"] = build(
                f"bench_fd_{tag}", tail, "cc", src + [CSRC / "bench_common.h", GEN / TARGETS["c"].path(NAME, "header")])

    casadi_fn = {}

    def build_casadi():
        mod = import_file(GEN / TARGETS["casadi"].path(NAME), f"ssmm_{NAME}_casadi")
        f = mod.forward_dynamics()
        casadi_fn["f"] = f
        if "casadi-codegen" in args.skip:
            return
        tool_version("cc")
        gdir = BUILD / "casadi_gen"
        gdir.mkdir(parents=True, exist_ok=True)
        cg = ca.CodeGenerator("casadi_fd.c", {"with_header": True})
        cg.add(f)
        cg.generate(str(gdir) + os.sep)
        for tag, flags in C_FLAGS.items():
            src = [CSRC / "bench_casadi.c", gdir / "casadi_fd.c"]
            tail = ["-std=c99", *flags, f"-I{gdir}", f"-I{CSRC}", f"-DCASADI_FN={f.name()}",
                    *map(str, src), ["-lm"]]
            bins[f"casadi-{tag}"], build_times[f"casadi-{tag}"] = build(
                f"bench_casadi_{tag}", tail, "cc", src + [CSRC / "bench_common.h", gdir / "casadi_fd.h"],
                extra_key=ca.__version__)

    pin_ctx = {}

    def build_pin():
        pin_ctx["setup"] = pin_setup(states, BUILD)   # also serves the pin.aba-from-Python line
        prefix = cmeel_prefix()
        eigen = eigen_include(prefix)
        if not shutil.which("g++"):
            raise Skip("no g++ on PATH")
        lib = prefix / "lib"
        for libname in ("libpinocchio_default.so", "libboost_serialization.so"):
            if not (lib / libname).exists():
                raise Skip(f"{lib / libname} missing")
        src = CSRC / "bench_pin.cpp"
        tail = [*PIN_FLAGS, f"-I{CSRC}", f"-I{prefix / 'include'}", "-isystem", str(eigen), str(src),
                [f"-L{lib}", f"-Wl,-rpath,{lib}", "-lpinocchio_default", "-lboost_serialization"]]
        version_files = [prefix / "include" / "pinocchio" / "config.hpp",
                         eigen / "Eigen" / "src" / "Core" / "util" / "Macros.h"]
        bins["pin"], build_times["pin"] = build("bench_pin", tail, "g++",
                                                [src, CSRC / "bench_common.h", *version_files])
        if args.pin_asserts:   # the brief's flags without -DNDEBUG: Eigen/Pinocchio assertions on
            tail_a = [t for t in tail if t != "-DNDEBUG"]
            bins["pin-asserts"], build_times["pin-asserts"] = build(
                "bench_pin_asserts", tail_a, "g++", [src, CSRC / "bench_common.h", *version_files])

    if "c" not in args.skip:
        stage("generated C build", True, build_c)
    if "casadi" not in args.skip:
        stage("CasADi build", False, build_casadi)
    if "pinocchio" not in args.skip:
        stage("Pinocchio C++ build", False, build_pin)
    for k, t in build_times.items():
        log(f"  {k}: " + ("cached" if t is None else f"built in {t:.1f} s"))

    # ---- phase 2: timings.  Every timed job runs once per round, round after round,
    # so that a slow spell of the machine hits all of them alike; best of all repeats.
    log("timings:")
    jobs: list[dict] = []

    def job(name, run, out=None, group="", per="call", ours=False):
        jobs.append({"name": name, "run": run, "group": group, "per": per, "ours": ours})
        if out is not None:
            outputs[name] = out

    def driver_job(name, binary, states_path, out_path, group, ours, extra=(), convert=None):
        ns, out = run_driver(binary, states_path, out_path, 0.01, 1, extra)   # outputs + smoke test
        job(name, lambda r: run_driver(binary, states_path, out_path, seconds, r, extra)[0],
            out if convert is None else convert(out), group=group, ours=ours)

    def python_job(name, call_all, n, out, group, per="call", ours=False):
        def run(r):
            call_all()   # warm-up
            ns = []
            for _ in range(r):
                c0, t0 = time.thread_time_ns(), time.perf_counter_ns()
                call_all()
                t1, c1 = time.perf_counter_ns(), time.thread_time_ns()
                ns.append(((t1 - t0) / n, (c1 - c0) / n))
            return ns
        job(name, run, out, group=group, per=per, ours=ours)

    def setup_c():
        for tag, label in (("O2", "generated C -O2"), ("O3native", "generated C -O3 -march=native")):
            if f"c-{tag}" in bins:
                driver_job(label, bins[f"c-{tag}"], states_file, BUILD / f"out_c_{tag}.f64", "C", True)

    def setup_numpy():
        mod = import_file(GEN / TARGETS["numpy"].path(NAME), f"ssmm_{NAME}")
        big = make_states(args.batch, args.seed + 1)
        out = np.asarray(mod.forward_dynamics(*(states[k] for k in ("q", "v", "tau", "fext", "gravity"))))
        python_job(f"NumPy batched (N={args.batch}), per state", lambda: mod.forward_dynamics(**big), args.batch, out,
                   "NumPy", per="state", ours=True)

    def setup_casadi_py():
        if "f" not in casadi_fn:
            raise Skip("CasADi Function not built")
        f = casadi_fn["f"]
        n = min(args.states, 200 if args.quick else 1000)
        ins = [[states[k][i] for k in ("q", "v", "tau", "fext", "gravity")] for i in range(n)]
        # with inputs already casadi.DM too: CasADi's NumPy -> DM conversion is most of the cost
        ins_dm = [[ca.DM(x) for x in a] for a in ins]
        for label, args_list in (("NumPy args", ins), ("DM args", ins_dm)):
            out = np.array([np.asarray(f(*a)).ravel() for a in args_list])

            def call_all(args_list=args_list):
                for a in args_list:
                    f(*a)
            python_job(f"CasADi Function from Python, {label}", call_all, n, out, "CasADi", ours=True)

    def setup_casadi_c():
        for tag, label in (("O2", "CasADi codegen -O2"), ("O3native", "CasADi codegen -O3 -march=native")):
            if f"casadi-{tag}" in bins:
                driver_job(label, bins[f"casadi-{tag}"], states_file, BUILD / f"out_casadi_{tag}.f64",
                           "CasADi", False)

    def setup_pin():
        if "setup" not in pin_ctx:
            raise Skip("Pinocchio model not built")
        pin, pm, binpath, packed, (q, v, tau, fe), from_pin_v = pin_ctx["setup"]
        pin_states = BUILD / "states_pin.f64"
        packed.astype("<f8").tofile(pin_states)
        if "pin" in bins:
            driver_job(PIN_NAME, bins["pin"], pin_states, BUILD / "out_pin.f64", "pin", False,
                       extra=(binpath, "fext"), convert=from_pin_v)
            driver_job("Pinocchio C++ aba, Convention::WORLD (info)", bins["pin"], pin_states,
                       BUILD / "out_pin_world.f64", "pin-info", False, extra=(binpath, "fext-world"),
                       convert=from_pin_v)
            if "pin-asserts" in bins:
                driver_job("Pinocchio C++ aba, no -DNDEBUG (info)", bins["pin-asserts"], pin_states,
                           BUILD / "out_pin_asserts.f64", "pin-info", False, extra=(binpath, "fext"),
                           convert=from_pin_v)
            driver_job("Pinocchio C++ aba, no fext (info)", bins["pin"], pin_states,
                       BUILD / "out_pin_nofext.f64", "pin-info", False, extra=(binpath, "nofext"))
            outputs.pop("Pinocchio C++ aba, no fext (info)")   # a different computation
        # Python binding, informational
        pd = pm.createData()
        n = min(len(q), 200 if args.quick else 1000)
        fl = [[pin.Force(fe[i, j, :3], fe[i, j, 3:]) for j in range(pm.njoints)] for i in range(n)]
        out = np.array([from_pin_v(pin.aba(pm, pd, q[i], v[i], tau[i], fl[i])) for i in range(n)])

        def call_all():
            for i in range(n):
                pin.aba(pm, pd, q[i], v[i], tau[i], fl[i])
        python_job("Pinocchio pin.aba from Python (info)", call_all, n, out, "pin-info")

    if "c" not in args.skip:
        stage("generated C", True, setup_c)
    if "numpy" not in args.skip:
        stage("NumPy", True, setup_numpy)
    if "casadi" not in args.skip:
        stage("CasADi from Python", True, setup_casadi_py)
        if "casadi-codegen" not in args.skip:
            stage("CasADi codegen", False, setup_casadi_c)
    if "pinocchio" not in args.skip:
        stage("Pinocchio", False, setup_pin)

    collected = {j["name"]: [] for j in jobs}
    for rnd in range(rounds):
        for j in jobs:
            if j.get("dead"):
                continue

            def one(j=j):
                collected[j["name"]] += j["run"](repeats)
            stage(j["name"], j["ours"], one)
            if not collected[j["name"]]:
                j["dead"] = True
        log(f"  round {rnd + 1}/{rounds} done (load average {load_avg()})")
    for j in jobs:
        if collected[j["name"]]:
            add(j["name"], collected[j["name"]], group=j["group"], per=j["per"])

    # ---- agreement: every target against the generated C at -O2 (or the first output we have)
    ref_name = "generated C -O2" if "generated C -O2" in outputs else next(iter(outputs), None)
    disagree = []
    if ref_name is not None:
        ref = outputs[ref_name]
        for row in rows:
            out = outputs.get(row["name"])
            if out is None or row["name"] == ref_name:
                continue
            row["err"] = max_rel_err(out, ref[:len(out)])
            if row["err"] > TOL:
                disagree.append(f"{row['name']}: max rel err {row['err']:.2e} vs {ref_name} (tol {TOL:g})")

    # ---- table
    pin_row = next((r for r in rows if r["name"] == PIN_NAME), None)
    log()
    clock = "thread CPU time" if args.clock == "cpu" else "wall clock"
    log(f"forward dynamics, model {NAME} (nv = {NV}); ns/call = best of {rounds} x {repeats} repeats "
        f"({seconds} s each for compiled drivers) by {clock}; median of the same; wall = best by wall clock;")
    log("ratio vs pinocchio aba = Pinocchio C++ ABA ns / this ns (> 1: faster than Pinocchio); "
        f"max rel err over {args.states} states = max|x - ref| / max|ref|")
    w = max([len(r["name"]) for r in rows] + [10])
    hdr = (f"{'name':<{w}} | {'ns/call':>9} | {'median':>9} | {'wall':>9} | {'ratio vs pinocchio aba':>22} | "
           f"max rel err vs {ref_name or '-'}")
    log(hdr)
    log("-" * len(hdr))
    for r in rows:
        ratio = f"{pin_row['ns'] / r['ns']:.2f}x" if pin_row else "n/a"
        err = f"{r['err']:.1e}" if "err" in r else ("(reference)" if r["name"] == ref_name else "-")
        log(f"{r['name']:<{w}} | {r['ns']:>9.1f} | {r['median']:>9.1f} | {r['wall_best']:>9.1f} | {ratio:>22} | {err}")
    log()

    by = {r["name"]: r["ns"] for r in rows}
    summary = {}
    if pin_row and "generated C -O2" in by:
        x = pin_row["ns"] / by["generated C -O2"]
        summary["c_O2_vs_pinocchio"] = x
        log(f"generated C -O2 vs Pinocchio ABA: {x:.2f}× faster (target ≥ 10×)"
            + ("" if x >= 10 else "  — BELOW TARGET"))
    fastest_pin = min((r for r in rows if r["name"].startswith("Pinocchio C++ aba") and "err" in r
                       and "DNDEBUG" not in r["name"]), key=lambda r: r["ns"], default=None)
    if pin_row and fastest_pin is not None and fastest_pin is not pin_row and "generated C -O2" in by:
        x = fastest_pin["ns"] / by["generated C -O2"]
        summary["c_O2_vs_fastest_pinocchio"] = x
        log(f"generated C -O2 vs the fastest Pinocchio variant ({fastest_pin['name']}): {x:.2f}× faster")
    if pin_row and "generated C -O3 -march=native" in by:
        x = pin_row["ns"] / by["generated C -O3 -march=native"]
        summary["c_O3native_vs_pinocchio"] = x
        log(f"generated C -O3 -march=native vs Pinocchio ABA (both -O3 -march=native): {x:.2f}× faster")
    for tag, flags in (("O2", "-O2"), ("O3 -march=native", "-O3 -march=native")):
        c, k = by.get(f"generated C {flags}"), by.get(f"CasADi codegen {flags}")
        if c and k:
            summary[f"c_vs_casadi_codegen_{tag.replace(' ', '')}"] = k / c
            log(f"generated C vs CasADi codegen ({flags} both): {k / c:.2f}×"
                + (" faster" if k >= c else " slower"))
    if not pin_row:
        log("generated C -O2 vs Pinocchio ABA: n/a (Pinocchio stage did not run)")

    for n in notes:
        log(f"note: {n}")
    for d in disagree:
        log(f"MISMATCH: {d}")
    for k, t in build_times.items():
        if t is not None:
            log(f"build time {k}: {t:.1f} s")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else 0.0
    if load > 0.5 * (os.cpu_count() or 1):
        log(f"warning: load average {load_avg()} on {os.cpu_count()} CPUs — other processes were running; "
            "absolute numbers are pessimistic and noisy (rerun on a quiet machine)")

    try:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({
            "rows": rows, "summary": summary, "notes": notes, "mismatch": disagree,
            "build_seconds": build_times, "seconds": seconds, "repeats": repeats, "rounds": rounds,
            "states": args.states, "cpu": cpu_name(), "load_average": load_avg(),
            "versions": versions()}, indent=1, default=float))
        log(f"results written to {args.json}")
    except OSError as exc:
        log(f"could not write {args.json}: {exc}")

    if failed_ours or disagree:
        log("FAILED: " + "; ".join(failed_ours + disagree))
        return 1
    return 0


def load_avg() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except (OSError, AttributeError):
        return "?"


def versions() -> str:
    out = []
    for mod in ("casadi", "pinocchio"):
        try:
            out.append(f"{mod} {__import__(mod).__version__}")
        except Exception:  # noqa: BLE001
            out.append(f"{mod} missing")
    for tool in ("cc", "g++"):
        try:
            out.append(tool_version(tool))
        except Skip:
            out.append(f"{tool} missing")
    return ", ".join(out)


def cpu_name() -> str:
    try:
        for ln in Path("/proc/cpuinfo").read_text().splitlines():
            if ln.startswith("model name"):
                return ln.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


if __name__ == "__main__":
    sys.exit(main())
