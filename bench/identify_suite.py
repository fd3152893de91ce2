"""The identification benchmark suite: logs generated with a known truth, identified
blind, scored (``python bench/bench_identify.py --suite``).

Logs (``cases``), all with the sensors' default noise (ssmm/sim/sensors.py ``Noise``):

* no undeclared effect on four manoeuvres (the tests' cycle; a turning-heavy one; straight
  back and forth with the arm at constant speed; a slow one), two noise seeds each;
* every library effect (ssmm/data/effects ``EFFECTS``) alone at a small and at a large
  magnitude of a real machine (``MAGNITUDES``); the measurement effects (imu_bias,
  time_offset, torque_time_offset) are the sensor artifacts inside the library;
* pairs of library effects (``PAIRS``);
* the effects outside the library (ssmm/data/synth.py ``OUTSIDE``: arm_spring, brake_drag,
  arm_disturbance; its arm_compliance is the library's, ``library_truth``) and the sensor artifact outside it (torque_gain);
* no-effect logs from the MuJoCo engine (``ssmm simulate --engine mujoco --sensor-noise``):
  the built-in model's MJCF in another simulator, nothing declared missing;
* issue 33: a soft tyre (MuJoCo, ``--tyre-stiffness wheel_fl=F``: one wheel's contact stiffness
  at 1/10 and 1/3, ``SOFT_TYRES``), out of the library: ``unexplained`` naming that wheel;
* sensor limits and frames (``SENSOR_CASES``): a synthetic log as a real sensor would have spoilt
  it after the simulation (``spoil``): an IMU axis clipped at 1 g, the arm's torque stream pinned
  at a constant, 1 % of the rows dropped, the IMU yawed 90 deg, the odometry of a frame 0.65 m
  below the base; each must be reported as its finding (evidence.py), never as physics;
* unchecked channels (``UNCHECKED``): the paper's model file, on which the contact channels are
  left out, with an effect only they show: ``inconclusive`` naming it, never
  ``no_significant_effect``; a log without IMU columns with an effect the other channels show.

Blind identification: a worker process generates the log, reads it, removes what a real
logger would not have written (the sidecar's ``truth`` and ``source``, the simulator's
normal-force columns) and calls ``identify(log, load_model())`` with the default Settings.
The truth is read from the sidecar by the scorer only after identify returned
(``truth_of``); for MuJoCo logs it is "no effect" by construction.

Scoring (``score``, ``summary``; pure functions of truth and result, tested on hand-made
results in tests/test_identify_suite.py):

* expected class from the truth: none | library | pair | artifact_in | outside | artifact_out |
  soft_tyre | sensor (a limit or a frame: ``truth["sensor"]``) | unobservable (an effect of the
  truth whose channels the model file leaves out: ``truth["unobservable"]``, the case's);
* a sensor case needs its finding (``expected_findings``: the data-quality or sensor-frame entry
  with its column, share, rows, rotation or offset) and the outcome of what is left (clipping:
  ``data_quality``; a frame: ``sensor_artifact``; a pinned torque or dropped rows: the physics');
  a soft tyre needs ``unexplained`` with the wheel named (an unexplained channel's ``wheels``);
  an unobservable effect needs ``inconclusive`` with it in ``unobservable`` — its
  ``no_significant_effect`` is counted apart (``unobservable_cleared``, target 0);
* named = the result's ``effects`` ids; detected = true library effects named; wrong =
  library effects named that are not in the truth (every name on an outside, artifact-outside
  or no-effect log is wrong);
* a no-effect log is a false alarm by name (any effect named) or by outcome (outcome other
  than no_significant_effect); both rates are reported;
* parameter error of a named true effect: |estimate - truth| / |truth - nominal| (nominal:
  the parameter's default, 0 when it has none: a ratio such as wheel_radius s_k is compared
  with its deviation from 1, a bias or a slope with itself); a parameter at its nominal value
  in the truth (wheel_radius on an untouched wheel, ground_slope z0) is compared with the
  largest deviation of the effect's parameters; friction_change: relative to mu.
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from ssmm.data.effects import EFFECTS  # noqa: E402
from derive.model import load_model  # noqa: E402
from ssmm.data import synth  # noqa: E402
import ssmm.data.identify as identification  # noqa: E402  (a module: tests patch its functions)
from ssmm.data.log_format import layout  # noqa: E402
from ssmm.data.logs import read_log, sidecar_name, write_log  # noqa: E402
from ssmm.data.synth import CYCLE  # noqa: E402
from ssmm.errors import UsageError  # noqa: E402
from ssmm.transaction import write_atomic  # noqa: E402

# the targets for the confusion table
TARGETS = {"wrong_name_rate": 0.0, "false_alarm_name": 0.05, "false_alarm_outcome": 0.05, "detection_large": 0.95,
           "detection_small": 0.80, "param_error_median": 0.05, "param_error_worst": 0.15,
           "unobservable_cleared": 0.0}

# --- manoeuvres: (duration, left wheel speed, right wheel speed) [s, rad/s] -------------------
TURNING = [(1.5, 0.0, 0.0), (3.0, 1.0, 3.5), (3.0, 3.5, 1.0), (3.0, -2.5, 2.5), (3.0, 2.5, -2.5),
           (3.0, 2.0, 4.5), (3.0, -1.5, -3.5), (3.0, 4.5, 2.0), (2.5, -3.0, 3.0), (1.5, 0.0, 0.0)]
STRAIGHT = [(1.5, 0.0, 0.0), (4.0, 3.0, 3.0), (3.0, 6.0, 6.0), (2.0, 0.0, 0.0), (4.0, -3.0, -3.0),
            (3.0, -5.0, -5.0), (2.0, 0.0, 0.0)]


def manoeuvres() -> dict:
    """name -> Scenario fields of the manoeuvre (cycle, arm profile and scale)."""
    slow = [(d, 0.4 * wl, 0.4 * wr) for d, wl, wr in CYCLE]
    return {"default": {"cycle": list(CYCLE), "arm_profile": "sines", "arm_scale": 1.0},
            "turning": {"cycle": TURNING, "arm_profile": "sines", "arm_scale": 0.8},
            "straight": {"cycle": STRAIGHT, "arm_profile": "triangle", "arm_scale": 1.0},
            "slow": {"cycle": slow, "arm_profile": "sines", "arm_scale": 0.5}}


# --- magnitudes a real CAT 262C-class machine shows (small, large) ------------------------------
MAGNITUDES = {
    "rolling_resistance": ({"f_rr": 0.015}, {"f_rr": 0.04}),           # firm ground .. soft soil
    "arm_viscous_friction": ({"b": 500.0}, {"b": 2000.0}),             # N m s/rad, hydraulic cylinder
    "arm_coulomb_friction": ({"c": 200.0}, {"c": 800.0}),              # N m, seal friction
    "payload": ({"mass": 150.0}, {"mass": 600.0}),                     # kg in the bucket (rated ~900 kg)
    "ground_slope": ({"slope_x": 0.02, "slope_y": -0.01}, {"slope_x": 0.08, "slope_y": -0.05}),
    "drive_lag": ({"T": 0.04}, {"T": 0.15}),                           # s, hydrostatic drive response
    "friction_change": ({"mu": 0.7}, {"mu": 0.5}),                     # model: 0.8 (dry) -> damp, wet
    # a real CdA (~4 m^2) is far below what a minute at <= 3 m/s reveals (the result's detection
    # limit says so): exaggerated, as in tests/test_data_identify.py
    "aero_drag": ({"CdA": 30.0}, {"CdA": 55.0}),
    "wheel_radius": ({"s_fl": 0.97, "s_rl": 0.97}, {"s_fl": 0.94, "s_rl": 0.94}),   # worn / soft left tyres
    "turning_resistance": ({"M_tr": 1500.0}, {"M_tr": 4000.0}),        # N m
    "imu_bias": ({"bx": 0.05, "by": -0.03, "bz": 0.04}, {"bx": 0.2, "by": -0.1, "bz": 0.15}),   # m/s^2
    "time_offset": ({"dt": 0.01}, {"dt": 0.04}),                       # s, IMU stream late
    "torque_time_offset": ({"dt": 0.02}, {"dt": 0.06}),                # s, torque stream late
}
PAIRS = [
    {"arm_viscous_friction": {"b": 1500.0}, "rolling_resistance": {"f_rr": 0.03}},
    {"payload": {"mass": 300.0}, "drive_lag": {"T": 0.08}},
    {"wheel_radius": {"s_fl": 0.95, "s_rl": 0.95}, "imu_bias": {"bx": 0.2, "by": -0.1, "bz": 0.15}},
    {"turning_resistance": {"M_tr": 3000.0}, "arm_coulomb_friction": {"c": 500.0}},
    {"ground_slope": {"slope_x": 0.05, "slope_y": -0.03}, "torque_time_offset": {"dt": 0.04}},
]
OUTSIDE_CASES = [
    ("outside", {"arm_spring": {"k": 3000.0}}),                        # N m/rad: a gas spring on the arm
    ("outside", {"brake_drag": {"wheel": 0, "b": 150.0}}),             # N m s/rad: front-left brake dragging
    ("outside", {"arm_disturbance": {"amplitude": 800.0, "period": 2.3}}),
    ("artifact_out", {"torque_gain": {"gain": 0.05}}),                 # arm torque sensor reads 5 % high
]
MUJOCO = [("mixed", 0), ("mixed", 1)]                                 # (scenario, noise seed)
# issue 33 item 4: one tyre soft or under-inflated (MuJoCo: that wheel's contact stiffness x factor)
SOFT_TYRES = [("small", {"wheel_fl": 1 / 3}), ("large", {"wheel_fl": 0.1})]
G0 = 9.80665
# issue 33 items 3 and 6: (name, effects, spoil); spoil: what the sensor did to the logged streams
SENSOR_CASES = [
    ("sensor/imu_clipping", {}, {"clip_acc": {"axis": "z", "limit": G0}}),            # +-1 g accelerometer
    ("sensor/torque_pinned", {}, {"pin_torque": {"joint": "arm", "quantile": 0.9}}),  # a stream at a constant
    ("sensor/dropped_rows", {}, {"drop_rows": {"share": 0.01}}),
    ("sensor/dropped_rows+rolling_resistance", {"rolling_resistance": {"f_rr": 0.03}}, {"drop_rows": {"share": 0.01}}),
    ("frame/imu_yawed", {}, {"imu_yaw": {"deg": 90.0}}),
    ("frame/base_footprint", {}, {"odom_offset": {"dz": -0.65}}),
]
PAPER = "models/cat262c_paper.toml"
# issue 33 item 2: (name, model file, effects, spoil, the effects that model's channels cannot see)
UNCHECKED = [
    ("unchecked/paper/rolling_resistance", PAPER, {"rolling_resistance": {"f_rr": 0.04}}, {}, ["rolling_resistance"]),
    ("unchecked/no_imu/ground_slope", "", {"ground_slope": {"slope_x": 0.05, "slope_y": -0.03}}, {"no_imu": {}}, []),
]


@dataclass
class Case:
    name: str
    magnitude: str = ""                  # small | large | "" (none, pairs, outside)
    effects: dict = field(default_factory=dict)
    outside: dict = field(default_factory=dict)
    seed: int = 0
    manoeuvre: str = "default"
    engine: str = "synth"                # synth | mujoco
    scenario: str = ""                   # MuJoCo: the scenario's name
    tyre_stiffness: dict = field(default_factory=dict)   # MuJoCo: wheel -> contact stiffness factor
    spoil: dict = field(default_factory=dict)            # what a sensor did to the log (``spoil``)
    model: str = ""                      # model file (relative to the checkout); "" the built-in one
    unobservable: list = field(default_factory=list)     # effects of the truth the model's channels cannot see


def cases(quick: bool = False, mujoco: bool = True) -> list[Case]:
    """The suite's logs (``quick``: three -- no effect, one library effect, one outside)."""
    if quick:
        return [Case("none/default/s11", seed=11),
                Case("arm_viscous_friction/large", "large", {"arm_viscous_friction": {"b": 2000.0}}, seed=100),
                Case("outside/arm_disturbance", outside={"arm_disturbance": {"amplitude": 800.0, "period": 2.3}},
                     seed=300)]
    out = [Case(f"none/{m}/s{s}", seed=s, manoeuvre=m) for m in manoeuvres() for s in (11, 12)]
    seed = 100
    for eid, (small, large) in MAGNITUDES.items():
        for mag, pars in (("small", small), ("large", large)):
            out.append(Case(f"{eid}/{mag}", mag, {eid: pars}, seed=seed))
            seed += 1
    for k, pair in enumerate(PAIRS):
        out.append(Case("pair/" + "+".join(pair), effects=pair, seed=200 + k))
    for k, (_, outside) in enumerate(OUTSIDE_CASES):
        out.append(Case("outside/" + next(iter(outside)), outside=outside, seed=300 + k))
    # issue 33: one tyre 3 % smaller (a rigid chassis then stands on the other diagonal: a constant
    # traction offset), an arm compliance of 2e6 N m/rad between its actuator (where the angle is
    # measured) and the arm
    out.append(Case("wheel_radius/one_tyre", "small", {"wheel_radius": {"s_fl": 0.97}}, seed=400))
    # (a library effect since issue 33 item 4: ssmm/data/effects/arm_compliance.py; the plant's
    # compliance is synth.py's ``outside`` one, its truth read as c = 1/k: ``library_truth``)
    out.append(Case("arm_compliance/small", "small", outside={"arm_compliance": {"k": 2e6}}, seed=401))
    out.append(Case("arm_compliance/large", "large", outside={"arm_compliance": {"k": 5e5}}, seed=402))
    for k, (name, eff, spoil) in enumerate(SENSOR_CASES):
        out.append(Case(name, effects=eff, spoil=spoil, seed=500 + k))
    for k, (name, model, eff, spoil, unseen) in enumerate(UNCHECKED):
        out.append(Case(name, effects=eff, spoil=spoil, model=model, unobservable=unseen, seed=520 + k))
    if mujoco:
        out += [Case(f"mujoco/{scn}/s{s}", seed=s, engine="mujoco", scenario=scn) for scn, s in MUJOCO]
        out += [Case(f"soft_tyre/{mag}", mag, seed=3 + k, engine="mujoco", scenario="mixed", tyre_stiffness=ts)
                for k, (mag, ts) in enumerate(SOFT_TYRES)]
    return out


# --- generating and identifying (worker processes) ----------------------------------------------
def generate(case: Case, duration: float, workdir: Path) -> Path:
    """The case's log (synthetic: in the synth cache; MuJoCo: simulated into `workdir`)."""
    if case.engine == "mujoco":
        out = workdir / f"mujoco_{case.scenario}_s{case.seed}.csv"
        cmd = [sys.executable, "-m", "ssmm.cli", "simulate", "--engine", "mujoco", "--scenario", case.scenario,
               "--sensor-noise", "--seed", str(case.seed), "--out", str(out), "--no-progress"]
        for w, f in sorted(case.tyre_stiffness.items()):
            cmd += ["--tyre-stiffness", f"{w}={f!r}"]
        p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
        if p.returncode != 0:
            raise RuntimeError(f"ssmm simulate --engine mujoco: {(p.stderr or p.stdout).strip().splitlines()[-1:]}")
        return out
    extra = {"base_model": (ROOT / case.model).resolve()} if case.model else {}
    sc = synth.Scenario(duration=duration, effects=case.effects, outside=case.outside, seed=case.seed,
                        **manoeuvres()[case.manoeuvre], **extra)
    return synth.make_log(sc)


def spoil(log, how: dict, model, seed: int):
    """The log as a sensor spoilt it (``SENSOR_CASES``; the arrays copied): ``clip_acc`` an IMU axis at
    +-limit; ``pin_torque`` a joint's torque stream at its `quantile` (at most that value); ``drop_rows``
    a `share` of the rows (away from the ends) lost; ``imu_yaw`` the IMU's axes yawed by `deg`;
    ``odom_offset`` the odometry of a frame `dz` below the base (its height shifted); ``no_imu``
    the IMU columns not logged.  Returns (t, q, v, tau, acc)."""
    t, q, v, tau = log.t.copy(), log.q.copy(), log.v.copy(), log.tau.copy()
    acc = None if log.acc is None else log.acc.copy()
    for kind, p in how.items():
        if kind == "clip_acc":
            k = "xyz".index(p["axis"])
            acc[:, k] = np.clip(acc[:, k], -p["limit"], p["limit"])
        elif kind == "pin_torque":
            k = list(model.joint_names).index(p["joint"])
            tau[:, k] = np.minimum(tau[:, k], float(np.quantile(tau[:, k], p["quantile"])))
        elif kind == "drop_rows":
            n = len(t)
            gone = np.random.default_rng(seed).choice(np.arange(10, n - 10), int(round(p["share"] * n)), replace=False)
            keep = np.ones(n, bool)
            keep[gone] = False
            t, q, v, tau = t[keep], q[keep], v[keep], tau[keep]
            acc = None if acc is None else acc[keep]
        elif kind == "imu_yaw":
            a = math.radians(p["deg"])
            R = np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0], [0.0, 0.0, 1.0]])
            acc = acc @ R
        elif kind == "odom_offset":
            q[:, 2] += p["dz"]
        elif kind == "no_imu":
            acc = None
        else:
            raise ValueError(f"spoil: unknown kind {kind!r}")
    return t, q, v, tau, acc


# what a real logger writes: the sidecar's keys that identification may read
BLIND_DROP = ("truth", "source")


def blind(log):
    """The log as a real machine would have written it: without the generator's truth and
    source in the sidecar and without the simulator's normal-force columns."""
    meta = {k: v for k, v in log.meta.items() if k not in BLIND_DROP}
    return dataclasses.replace(log, meta=meta, extra={})


def run_case(case: Case, duration: float, workdir: str) -> dict:
    """Generate, read blind, identify (default Settings); the truth is not looked at here."""
    row = {"case": dataclasses.asdict(case)}
    t0 = time.perf_counter()
    try:
        path = generate(case, duration, Path(workdir))
        row["log"] = str(path)
        model = load_model(ROOT / case.model) if case.model else load_model()
        if case.spoil:
            orig = read_log(path, model=model)
            spoilt = Path(workdir) / f"spoilt_{case.name.replace('/', '_')}.csv"
            meta = {k: v for k, v in orig.meta.items() if k not in BLIND_DROP}
            write_log(spoilt, *spoil(orig, case.spoil, model, case.seed), meta=meta, layout=layout(model))
            path = spoilt
        t1 = time.perf_counter()
        log = blind(read_log(path, model=model))
        res = identification.identify(log, model)
        t2 = time.perf_counter()
        row.update(generate_s=t1 - t0, identify_s=t2 - t1, duration_s=float(log.duration),
                   result={**identification.public(res), "unexplained_channels": list(res["unexplained_channels"])})
    except Exception as exc:             # noqa: BLE001 -- a failing case is a row of the table, not the end
        row.update(error=f"{type(exc).__name__}: {exc}", generate_s=time.perf_counter() - t0)
    return row


# --- truth and scoring (after identify returned) -------------------------------------------------
NO_TRUTH = {"effects": {}, "outside": {}, "disturbance": None}


def truth_of(row: dict) -> dict:
    """The truth of a finished row: the synthetic log's sidecar ``truth``; a MuJoCo log is the
    nominal model in another engine (no effect, by construction) with the case's soft tyres
    (``tyre``); what a sensor did to the log (``sensor``: the case's spoil, less ``no_imu``, which
    a logger may simply not have) and the effects its model cannot see (``unobservable``) from
    the case."""
    case = row["case"]
    if case["engine"] == "mujoco" or "log" not in row:
        if case["engine"] != "mujoco":        # generation failed: the case's own spec
            base = library_truth({"effects": case["effects"], "outside": case["outside"], "disturbance": None})
        else:
            base = dict(NO_TRUTH)
    else:
        base = library_truth(json.loads(sidecar_name(Path(row["log"])).read_text())["truth"])
    extra = {"tyre": dict(case.get("tyre_stiffness") or {}),
             "sensor": {k: v for k, v in (case.get("spoil") or {}).items() if k != "no_imu"},
             "unobservable": list(case.get("unobservable") or [])}
    return {**base, **{k: v for k, v in extra.items() if v}}


def library_truth(truth: dict) -> dict:
    """The truth with synth.py's ``outside`` effects that the library now names moved into its
    ``effects``: arm_compliance k [N m/rad] -> the effect's c = 1/k [rad/(N m)]."""
    out = dict(truth.get("outside") or {})
    if "arm_compliance" not in out:
        return truth
    k = float(out.pop("arm_compliance")["k"])
    return {**truth, "outside": out, "effects": {**(truth.get("effects") or {}), "arm_compliance": {"c": 1.0 / k}}}


def _outside(truth: dict) -> dict:
    out = dict(truth.get("outside") or {})
    if truth.get("disturbance"):
        out["arm_disturbance"] = truth["disturbance"]
    return out


SENSOR_FRAMES = ("imu_yaw", "odom_offset")        # spoils that are a sensor's frame (the rest: its limits)


def expected_class(truth: dict) -> str:
    eff, out = truth.get("effects") or {}, _outside(truth)
    if truth.get("tyre"):
        return "soft_tyre"
    if truth.get("sensor"):
        return "sensor"
    if truth.get("unobservable"):
        return "unobservable"
    if out:
        return "artifact_out" if set(out) <= {"torque_gain"} else "outside"
    if not eff:
        return "none"
    if len(eff) > 1:
        return "pair"
    return "artifact_in" if EFFECTS[next(iter(eff))].measurement else "library"


def expected_outcome(truth: dict) -> str:
    cls = expected_class(truth)
    eff = truth.get("effects") or {}
    if cls in ("outside", "artifact_out", "soft_tyre"):
        return "unexplained"
    if cls == "unobservable" and set(eff) <= set(truth["unobservable"]):
        return "inconclusive"
    if any(not EFFECTS[e].measurement for e in eff):
        return "effect_found"
    sensor = truth.get("sensor") or {}
    if eff or any(k in SENSOR_FRAMES for k in sensor):
        return "sensor_artifact"
    if "clip_acc" in sensor:
        return "data_quality"
    return "no_significant_effect"        # no effect; a pinned torque stream or dropped rows alone


def missing_findings(truth: dict, result: dict | None) -> list:
    """What the truth's sensor spoil, soft tyre and unobservable effects require of the result
    (module docstring) and it lacks, one line each (empty: all there)."""
    res = result or {}
    dq, frames = res.get("data_quality") or [], res.get("sensor_frames") or []
    out = []
    for kind, p in (truth.get("sensor") or {}).items():
        if kind == "clip_acc":
            col = f"acc_{p['axis']}"
            if not any(f["id"] == "clipping" and f["column"] == col and math.isclose(abs(f["limit"]), p["limit"],
                                                                                     rel_tol=1e-6) for f in dq):
                out.append(f"clipping of {col} at {p['limit']:g}")
        elif kind == "pin_torque":
            col = f"tau_{p['joint']}"
            if not any(f["id"] == "saturated_torque" and f["column"] == col and not f.get("effort_limit") for f in dq):
                out.append(f"{col} pinned")
        elif kind == "drop_rows":
            if not any(f["id"] == "dropped_rows" and abs(f["share"] / p["share"] - 1) <= 0.02 for f in dq):
                out.append(f"{100 * p['share']:g} % dropped rows")
        elif kind == "imu_yaw":
            # frames_check reports the IMU frame in the base frame (the extrinsics' rpy): +deg
            def yaw_ok(f):
                d = (f["rpy_deg"][2] - p["deg"] + 180.0) % 360.0 - 180.0
                return f["sensor"] == "imu" and abs(d) <= 2.0
            if not any(yaw_ok(f) for f in frames):
                out.append(f"the IMU yawed {p['deg']:g} deg")
        elif kind == "odom_offset":
            if not any(f["sensor"] == "odometry" and abs(f.get("offset_z", math.inf) - p["dz"]) <= 0.01
                       for f in frames):
                out.append(f"the odometry {p['dz']:+g} m off")
    named = {w for u in res.get("unexplained") or [] for w in (u.get("wheels") or {}).get("wheels", [])}
    out += [f"{w} named" for w in sorted(truth.get("tyre") or {}) if w not in named]
    unseen = res.get("unobservable") or {}
    out += [f"{e} unobservable" for e in truth.get("unobservable") or [] if e not in unseen]
    return out


def param_errors(eid: str, truth: dict, estimate: dict) -> dict:
    """Relative error of every estimated parameter of effect `eid` (see the module docstring)."""
    params = {p.name: p for p in EFFECTS[eid].for_model(load_model()).params}    # the suite's machine
    nominal = {n: (p.default or 0.0) for n, p in params.items()}
    true = {n: float(truth.get(n, nominal[n])) for n in params}
    if eid == "friction_change":
        scale = {n: abs(true[n]) for n in params}
    else:
        dev = {n: abs(true[n] - nominal[n]) for n in params}
        big = max(dev.values())
        scale = {n: dev[n] if dev[n] > 0 else big for n in params}
    return {n: abs(float(estimate[n]) - true[n]) / scale[n] for n in params if n in estimate and scale[n] > 0}


def score(truth: dict, row: dict) -> dict:
    """The scored row: class, expected and actual outcome, names detected / missed / wrong,
    false alarms, parameter errors."""
    cls = expected_class(truth)
    true_lib = set(truth.get("effects") or {}) - set(truth.get("unobservable") or [])   # what the log can show
    res = row.get("result")
    outcome = res["outcome"] if res else "error"
    named = [e["id"] for e in res["effects"]] if res else []
    est = {e["id"]: e["parameters"] for e in res["effects"]} if res else {}
    wrong = sorted(set(named) - true_lib)
    detected = sorted(true_lib & set(named))
    errors = {e: param_errors(e, truth["effects"][e], est[e]) for e in detected}
    want = expected_outcome(truth)
    lacking = missing_findings(truth, res) if res else []
    return {"class": cls, "magnitude": row["case"]["magnitude"], "engine": row["case"]["engine"],
            "expected_outcome": want, "outcome": outcome, "named": named, "detected": detected,
            "missed": sorted(true_lib - set(named)), "wrong": wrong,
            "false_alarm_name": cls == "none" and bool(named),
            "false_alarm_outcome": cls == "none" and outcome != "no_significant_effect",
            "missing_findings": lacking,
            "unobservable_cleared": bool(truth.get("unobservable")) and outcome == "no_significant_effect",
            "correct": outcome == want and not wrong and detected == sorted(true_lib) and not lacking,
            "param_errors": errors}


def _rate(hits, total):
    return {"hits": hits, "total": total, "rate": hits / total if total else None}


def summary(scored: list[dict], times: list[float] | None = None) -> dict:
    """The confusion summary of scored rows."""
    single = [s for s in scored if s["class"] in ("library", "artifact_in")]
    det = {}
    for mag in ("large", "small"):
        rows = [s for s in single if s["magnitude"] == mag]
        det[mag] = _rate(sum(not s["missed"] for s in rows), len(rows))
    pair_effects = [(s, e) for s in scored if s["class"] == "pair" for e in s["detected"] + s["missed"]]
    none = [s for s in scored if s["class"] == "none"]
    errs = [v for s in scored for pe in s["param_errors"].values() for v in pe.values()]
    out = {"logs": len(scored), "correct": _rate(sum(s["correct"] for s in scored), len(scored)),
           "detection_large": det["large"], "detection_small": det["small"],
           "detection_pairs": _rate(sum(e in s["detected"] for s, e in pair_effects), len(pair_effects)),
           "false_alarm_name": _rate(sum(s["false_alarm_name"] for s in none), len(none)),
           "false_alarm_outcome": _rate(sum(s["false_alarm_outcome"] for s in none), len(none)),
           "wrong_name": _rate(sum(bool(s["wrong"]) for s in scored), len(scored)),
           "param_error_median": statistics.median(errs) if errs else None,
           "param_error_worst": max(errs) if errs else None, "param_errors": len(errs)}
    for cls in ("sensor", "soft_tyre", "unobservable"):
        rows = [s for s in scored if s["class"] == cls]
        out[f"correct_{cls}"] = _rate(sum(s["correct"] for s in rows), len(rows))
    unob = [s for s in scored if s["class"] == "unobservable"]
    out["unobservable_cleared"] = _rate(sum(s["unobservable_cleared"] for s in unob), len(unob))
    for eng in sorted({s["engine"] for s in none}):
        rows = [s for s in none if s["engine"] == eng]
        out[f"false_alarm_outcome_{eng}"] = _rate(sum(s["false_alarm_outcome"] for s in rows), len(rows))
    if times:
        out["identify_s_median"], out["identify_s_max"] = statistics.median(times), max(times)
    return out


def verdicts(summ: dict) -> dict:
    """Target -> (value, met) for the issue's targets."""
    vals = {"wrong_name_rate": summ["wrong_name"]["rate"], "false_alarm_name": summ["false_alarm_name"]["rate"],
            "false_alarm_outcome": summ["false_alarm_outcome"]["rate"],
            "detection_large": summ["detection_large"]["rate"], "detection_small": summ["detection_small"]["rate"],
            "param_error_median": summ["param_error_median"], "param_error_worst": summ["param_error_worst"],
            "unobservable_cleared": (summ.get("unobservable_cleared") or {}).get("rate")}
    out = {}
    for k, v in vals.items():
        t = TARGETS[k]
        met = None if v is None else (v >= t if k.startswith("detection") else v <= t)
        out[k] = {"value": v, "target": t, "met": met}
    return out


# --- printing -----------------------------------------------------------------------------------
def _fmt_errors(errors: dict) -> str:
    return ", ".join(f"{e}.{p} {100 * v:.1f}%" for e, pe in errors.items() for p, v in pe.items())


def row_line(row: dict, s: dict) -> str:
    mark = "ok " if s["correct"] else "BAD"
    t = row.get("identify_s")
    extra = f" wrong: {','.join(s['wrong'])}" if s["wrong"] else ""
    extra += f" missed: {','.join(s['missed'])}" if s["missed"] else ""
    extra += f" lacking: {'; '.join(s['missing_findings'])}" if s.get("missing_findings") else ""
    if row.get("error"):
        extra += f" ERROR {row['error']}"
    return (f"{mark} {row['case']['name']:<44} {s['class']:<12} {s['outcome']:<22} "
            f"[{','.join(s['named'])}]{extra} {_fmt_errors(s['param_errors'])}"
            f"  ({row.get('generate_s', 0):.0f} s gen, {t if t is None else round(t, 1)} s id)")


def _pct(r):
    return "n/a" if r["rate"] is None else f"{100 * r['rate']:.0f} % ({r['hits']}/{r['total']})"


def confusion_table(summ: dict, verd: dict) -> str:
    def met(k):
        m = verd[k]["met"]
        return "n/a" if m is None else ("met" if m else "MISSED")

    def num(v):
        return "n/a" if v is None else f"{100 * v:.1f} %"
    lines = ["| measure | value | target | |", "|---|---|---|---|",
             f"| detection, large magnitudes | {_pct(summ['detection_large'])} | >= 95 % | {met('detection_large')} |",
             f"| detection, small magnitudes | {_pct(summ['detection_small'])} | >= 80 % | {met('detection_small')} |",
             f"| detection, effects of pairs | {_pct(summ['detection_pairs'])} | | |",
             f"| false alarms, an effect named | {_pct(summ['false_alarm_name'])} | <= 5 % | {met('false_alarm_name')} |",
             f"| false alarms, outcome not no_significant_effect | {_pct(summ['false_alarm_outcome'])} | <= 5 % | "
             f"{met('false_alarm_outcome')} |"]
    for k in sorted(x for x in summ if x.startswith("false_alarm_outcome_")):
        lines.append(f"| ... of which {k.rsplit('_', 1)[1]} logs | {_pct(summ[k])} | | |")
    lines += [f"| wrong name (logs naming an effect not in the truth) | {_pct(summ['wrong_name'])} | 0 | "
              f"{met('wrong_name_rate')} |",
              f"| parameter error, median ({summ['param_errors']} parameters) | {num(summ['param_error_median'])} "
              f"| <= 5 % | {met('param_error_median')} |",
              f"| parameter error, worst | {num(summ['param_error_worst'])} | <= 15 % | {met('param_error_worst')} |",
              f"| logs fully right (outcome and names) | {_pct(summ['correct'])} | | |"]
    for cls, what in (("sensor", "sensor limits and frames right (finding and outcome)"),
                      ("soft_tyre", "soft tyres right (unexplained, the wheel named)"),
                      ("unobservable", "unchecked channels right (inconclusive, the effects named)")):
        if summ.get(f"correct_{cls}", {}).get("total"):
            lines.append(f"| {what} | {_pct(summ[f'correct_{cls}'])} | | |")
    if summ.get("unobservable_cleared", {}).get("total"):
        lines.append(f"| no_significant_effect with an effect unobservable | {_pct(summ['unobservable_cleared'])} "
                     f"| 0 | {met('unobservable_cleared')} |")
    if "identify_s_median" in summ:
        lines.append(f"| identify wall time per log, median / max | {summ['identify_s_median']:.1f} / "
                     f"{summ['identify_s_max']:.1f} s | | |")
    return "\n".join(lines)


def _jsonable(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON serializable: {type(x).__name__}")


def write_results(path: Path, payload: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, json.dumps(payload, indent=1, default=_jsonable, allow_nan=True) + "\n")


# --- the run ----------------------------------------------------------------------------------------
MIN_DURATION, MAX_DURATION = 20.0, 3600.0      # s: identify needs 10 s of fit and 5 s held out


def code_version() -> dict:
    """The commit and the uncommitted files of the code identify runs (results of a dirty tree
    are a snapshot of work in progress)."""
    def git(*a):
        p = subprocess.run(["git", *a], capture_output=True, text=True, cwd=ROOT)
        return p.stdout.rstrip() if p.returncode == 0 else None
    dirty = git("status", "--porcelain", "--", "ssmm", "derive", "templates", "generated")
    return {"commit": git("rev-parse", "HEAD"),
            "uncommitted": sorted(line[3:] for line in dirty.splitlines()) if dirty else []}


def check_options(jobs, duration, out) -> None:
    """The options before any work (UsageError: one line naming the option)."""
    if not 1 <= jobs <= 64:
        raise UsageError(f"--jobs: {jobs}: expected 1 .. 64 worker processes")
    if not (math.isfinite(duration) and MIN_DURATION <= duration <= MAX_DURATION):
        raise UsageError(f"--duration: {duration:g}: expected {MIN_DURATION:g} .. {MAX_DURATION:g} s")
    p = Path(out)
    if p.is_dir():
        raise UsageError(f"--out: {out}: is a folder, expected a file name")
    anc = p.parent
    while not anc.exists() and anc != anc.parent:
        anc = anc.parent
    if not anc.is_dir() or not os.access(anc, os.W_OK | os.X_OK):
        raise UsageError(f"--out: {out}: {anc} is not a writable folder")


def run(jobs: int = 2, duration: float = 60.0, quick: bool = False, out: Path | str = "build/identify_suite.json",
        mujoco: bool = True, stream=None) -> dict:
    """Generate, identify (in `jobs` worker processes), score; print the per-log table and the
    confusion table, write the results to `out` (after every log, atomically).  Returns the
    JSON payload."""
    check_options(jobs, duration, out)
    stream = stream or sys.stdout
    out = Path(out)
    todo = cases(quick, mujoco)
    if quick:
        duration = min(duration, 20.0)
    print(f"identification suite: {len(todo)} logs of {duration:g} s (MuJoCo: the scenario's length), "
          f"{jobs} worker(s)", file=stream, flush=True)
    rows, scored = [], []
    code = code_version()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="ssmm_suite_") as work, ProcessPoolExecutor(max_workers=jobs) as pool:
        futs = [pool.submit(run_case, c, duration, work) for c in todo]
        for fut in as_completed(futs):
            row = fut.result()
            truth = truth_of(row)                 # only now: identify has returned
            s = score(truth, row)
            row["truth"], row["score"] = truth, s
            rows.append(row)
            scored.append(s)
            print(f"[{len(rows):2d}/{len(todo)}] {row_line(row, s)}", file=stream, flush=True)
            if row.get("log", "").startswith(work):
                row["log"] = None               # the temporary MuJoCo log is gone after the run
            payload = {"complete": len(rows) == len(todo), "duration": duration, "jobs": jobs, "code": code,
                       "rows": sorted(rows, key=lambda r: r["case"]["name"])}
            write_results(out, payload)
    times = [r["identify_s"] for r in rows if "identify_s" in r]
    summ = summary(scored, times)
    verd = verdicts(summ)
    order = {c.name: k for k, c in enumerate(todo)}
    rows.sort(key=lambda r: order[r["case"]["name"]])
    print("\nper log (case, expected class, outcome, effects named, parameter errors):", file=stream)
    for r in rows:
        print("  " + row_line(r, r["score"]), file=stream)
    mj = [r for r in rows if r["case"]["engine"] == "mujoco"]
    for r in mj:
        if r.get("error") or r["score"]["outcome"] != "no_significant_effect":
            why = r.get("error") or "; ".join(f"{u.get('channel')}: {_describe(u)}" for u in r["result"]["unexplained"])
            print(f"MuJoCo log {r['case']['name']}: {r['score']['outcome']} -- {why or r['score']['named']}",
                  file=stream)
    print("\n" + confusion_table(summ, verd), file=stream)
    print(f"\nwall time: {time.perf_counter() - t0:.0f} s for {len(rows)} logs", file=stream, flush=True)
    payload = {"complete": True, "duration": duration, "jobs": jobs, "code": code, "summary": summ, "targets": verd,
               "rows": rows}
    write_results(out, payload)
    print(f"results: {out}", file=stream)
    return payload


def _describe(u: dict) -> str:
    """One line of identify's remaining structure of a channel (spectrum peak, best lag)."""
    out = []
    w = u.get("wheels") or {}
    if w.get("wheels"):
        out.append(f"the {w['pattern']} {' / '.join(w['wheels'])} ({w.get('evidence', 'slip')})")
    if u.get("warp"):
        out.append(f"load warp {u['warp']['contrast']:+.3g} ± {u['warp']['se']:.2g}")
    if "spectrum_peak_hz" in u:
        out.append(f"spectrum peak {u['spectrum_peak_hz']:.2f} Hz ({100 * u['spectrum_peak_share']:.0f} %)")
    lag = u.get("best_lag") or {}
    if lag.get("signal"):
        out.append(f"r = {lag['r']:.2f} with {lag['signal']} at {lag['lag_s']:+.2f} s")
    return ", ".join(out)


def all_met(payload: dict) -> bool:
    return all(v["met"] for v in payload["targets"].values() if v["met"] is not None)
