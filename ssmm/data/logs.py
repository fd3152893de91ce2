"""Measured logs: read, validate, write.

Format (README.md, section "Measured logs"): CSV with one header row, SI units,
one row per sample (uniform or not):

    t, x, y, z, qw, qx, qy, qz, wx, wy, wz, vx, vy, vz,
    q_fl, q_fr, q_rl, q_rr, q_arm, dq_fl, dq_fr, dq_rl, dq_rr, dq_arm,
    tau_fl, tau_fr, tau_rl, tau_rr, tau_arm, acc_x, acc_y, acc_z

F1-origin position in the world frame (z up), unit quaternion F1 -> world,
base angular velocity and F1-origin velocity in F1 coordinates, joint angles and
rates, applied joint torques, IMU specific force (acceleration minus gravity) at
the F1 origin in F1 coordinates.  The three IMU columns are optional (all or
none); extra columns are ignored with a notice.  An optional JSON sidecar
(``LOG.json`` beside ``LOG.csv``, or ``LOG.csv.json``) carries metadata.

Every problem raises ``LogError`` with a one-line message naming the file and
the column or line (the CLI turns it into exit status 2).
"""
from __future__ import annotations

import difflib
import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

STATE_COLUMNS = ["t", "x", "y", "z", "qw", "qx", "qy", "qz", "wx", "wy", "wz", "vx", "vy", "vz",
                 "q_fl", "q_fr", "q_rl", "q_rr", "q_arm", "dq_fl", "dq_fr", "dq_rl", "dq_rr", "dq_arm",
                 "tau_fl", "tau_fr", "tau_rl", "tau_rr", "tau_arm"]
IMU_COLUMNS = ["acc_x", "acc_y", "acc_z"]
COLUMNS = STATE_COLUMNS + IMU_COLUMNS
# extra columns the simulator writes (normal force per body); read when present
KNOWN_EXTRA = ["fn_base", "fn_fl", "fn_fr", "fn_rl", "fn_rr", "fn_arm"]

MIN_SAMPLES = 50
# plausibility limits per column group (SI units): beyond them a value is a logging fault
COLUMN_LIMITS = [(("x", "y", "z"), 1e6, "m"), (("wx", "wy", "wz"), 1e3, "rad/s"), (("vx", "vy", "vz"), 1e3, "m/s"),
                 (("q_fl", "q_fr", "q_rl", "q_rr", "q_arm"), 1e6, "rad"),
                 (("dq_fl", "dq_fr", "dq_rl", "dq_rr", "dq_arm"), 1e4, "rad/s"),
                 (("tau_fl", "tau_fr", "tau_rl", "tau_rr", "tau_arm"), 1e7, "N m"),
                 (("acc_x", "acc_y", "acc_z"), 1e4, "m/s^2"), (("t",), 1e9, "s")]
# a sample interval this many times the median (and above GAP_MIN s) is a gap in the recording
GAP_FACTOR, GAP_MIN = 10.0, 0.1
QUAT_TOL = 1e-3
# sidecar keys we understand; others are kept and noted
META_KEYS = {"payload", "surface", "ground", "notes", "noise", "source", "model", "scenario",
             "truth", "sample_rate", "machine"}


from .errors import LogError  # noqa: E402,F401  (one line naming the column or line)


@dataclass
class Log:
    path: Path
    t: np.ndarray                 # (N,)
    q: np.ndarray                 # (N, 12)
    v: np.ndarray                 # (N, 11)
    tau: np.ndarray               # (N, 5)
    acc: np.ndarray | None        # (N, 3) or None
    meta: dict = field(default_factory=dict)
    notices: list = field(default_factory=list)
    extra: dict = field(default_factory=dict)   # known extra columns (fn_*), name -> (N,)

    @property
    def n(self) -> int:
        return len(self.t)

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    @property
    def dt(self) -> float:
        """Median sample interval."""
        return float(np.median(np.diff(self.t)))

    def slice(self, mask_or_slice) -> "Log":
        s = mask_or_slice
        return Log(self.path, self.t[s], self.q[s], self.v[s], self.tau[s],
                   None if self.acc is None else self.acc[s], dict(self.meta), list(self.notices),
                   {k: x[s] for k, x in self.extra.items()})


def _fail(path, msg):
    raise LogError(f"{path}: {msg}")


def _closest(name: str, candidates) -> str:
    m = difflib.get_close_matches(name, list(candidates), n=1, cutoff=0.5)
    return f" (did you mean {m[0]!r}?)" if m else ""


def sidecar_path(path: Path) -> Path | None:
    for p in (path.with_suffix(".json"), path.with_name(path.name + ".json")):
        if p != path and p.is_file():
            return p
    return None


def read_meta(path: Path) -> dict:
    side = sidecar_path(path)
    if side is None:
        return {}
    try:
        meta = json.loads(side.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise LogError(f"{side}: not valid JSON ({str(exc).splitlines()[0]})") from None
    if not isinstance(meta, dict):
        raise LogError(f"{side}: expected a JSON object")
    if "payload" in meta:
        p = meta["payload"]
        if isinstance(p, bool) or not isinstance(p, (int, float)) or not math.isfinite(p) or p < 0:
            raise LogError(f"{side}: payload: expected a mass >= 0 in kg, got {p!r}")
    if "ground" in meta:
        g = meta["ground"]
        if (not isinstance(g, list) or len(g) != 7
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in g)):
            raise LogError(f"{side}: ground: expected 7 numbers [z0, slope_x, slope_y, bump_height, "
                           "bump_x, bump_y, bump_sigma]")
    return meta


def read_log(path, min_samples: int = MIN_SAMPLES, topic_map=None, raw: dict | None = None) -> Log:
    """Read and validate a measured log; raise LogError on the first problem.  A ROS 2 bag
    (or any log given with a `topic_map`) is imported in memory first (ssmm/bag/source.py).
    `raw`, when given, receives every column as written (name -> values, all rows)."""
    from ..bag.read import is_bag
    path = Path(path)
    if topic_map is not None or is_bag(path):
        from ..bag.source import bag_log_text
        text, meta, summary = bag_log_text(path, topic_map)
        log = parse_log(path, text, min_samples, meta or read_meta(path), raw)
        log.notices[:0] = summary
        return log
    if not path.is_file():
        _fail(path, "no such log file")
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        _fail(path, f"cannot read: {exc.strerror or exc.__class__.__name__}")
    except UnicodeDecodeError as exc:
        _fail(path, f"cannot read: not UTF-8 text (byte {exc.start})")
    return parse_log(path, text, min_samples, read_meta(path), raw)


def parse_log(path: Path, text: str, min_samples: int, meta: dict, raw: dict | None = None) -> Log:
    """Validate the CSV text of a log read from `path` (named in every message)."""
    lines = text.splitlines()
    if not lines or not lines[0].strip():
        _fail(path, "empty file (expected a header row)")
    header = [h.strip() for h in lines[0].split(",")]
    notices = []
    seen = {}
    for i, h in enumerate(header):
        if not h:
            _fail(path, f"header: column {i + 1} has no name")
        if h in seen:
            _fail(path, f"header: duplicate column {h!r}")
        seen[h] = i
    unknown = [h for h in header if h not in COLUMNS and h not in KNOWN_EXTRA]
    for c in STATE_COLUMNS:
        if c not in seen:
            _fail(path, f"missing column {c!r}{_closest(c, unknown)}")
    have_imu = [c for c in IMU_COLUMNS if c in seen]
    if have_imu and len(have_imu) < 3:
        c = next(c for c in IMU_COLUMNS if c not in seen)
        _fail(path, f"missing column {c!r}{_closest(c, unknown)} (the IMU columns come all three or none)")
    if unknown:
        notices.append(f"{path.name}: ignoring extra column(s): {', '.join(unknown)}")

    body = [ln for ln in lines[1:]]
    # drop trailing empty lines only
    while body and not body[-1].strip():
        body.pop()
    ncol = len(header)
    try:
        data = np.loadtxt(io.StringIO("\n".join(body)), delimiter=",", ndmin=2) if body else np.zeros((0, ncol))
        if data.shape[1] != ncol:
            raise ValueError
    except ValueError:
        _locate_parse_error(path, body, header)
        raise  # pragma: no cover  (_locate_parse_error always raises)
    n = data.shape[0]
    if raw is not None:
        raw.update({h: data[:, i] for i, h in enumerate(header)})
    if n < min_samples:
        _fail(path, f"too few samples: {n} rows (at least {min_samples} needed)")
    used = STATE_COLUMNS + (IMU_COLUMNS if have_imu else []) + [c for c in KNOWN_EXTRA if c in seen]
    cols = {c: data[:, seen[c]] for c in used}
    for c in used:
        bad = ~np.isfinite(cols[c])
        if bad.any():
            k = int(np.argmax(bad))
            _fail(path, f"line {k + 2}, column {c!r}: not a finite number ({float(cols[c][k])!r})")
    for names, limit, unit in COLUMN_LIMITS:
        for c in names:
            if c in cols:
                bad = np.abs(cols[c]) > limit
                if bad.any():
                    k = int(np.argmax(bad))
                    _fail(path, f"line {k + 2}, column {c!r}: {float(cols[c][k]):g} {unit} is not plausible "
                                f"(limit {limit:g} {unit})")
    t = cols["t"]
    dt = np.diff(t)
    if (dt <= 0).any():
        k = int(np.argmax(dt <= 0)) + 1
        _fail(path, f"line {k + 2}, column 't': time {float(t[k])!r} does not increase (previous {float(t[k - 1])!r})")
    keep = _without_gaps(path, t, dt, min_samples, notices)
    if keep is not None:
        cols = {c: x[keep] for c, x in cols.items()}
        t = cols["t"]
    quat = np.stack([cols[c] for c in ("qw", "qx", "qy", "qz")], axis=1)
    norm = np.linalg.norm(quat, axis=1)
    bad = np.abs(norm - 1) > QUAT_TOL
    if bad.any():
        k = int(np.argmax(bad))
        _fail(path, f"line {k + 2}, columns 'qw'..'qz': quaternion norm {norm[k]:.6g} is not 1 "
                    f"(tolerance {QUAT_TOL:g})")
    q = np.stack([cols[c] for c in STATE_COLUMNS[1:8] + STATE_COLUMNS[14:19]], axis=1)
    q[:, 3:7] /= norm[:, None]
    v = np.stack([cols[c] for c in STATE_COLUMNS[8:14] + STATE_COLUMNS[19:24]], axis=1)
    tau = np.stack([cols[c] for c in STATE_COLUMNS[24:29]], axis=1)
    acc = np.stack([cols[c] for c in IMU_COLUMNS], axis=1) if have_imu else None
    odd = sorted(set(meta) - META_KEYS)
    if odd:
        notices.append(f"{path.name}: sidecar keys not used: {', '.join(odd)}")
    extra = {c: cols[c] for c in KNOWN_EXTRA if c in seen}
    return Log(path, t.copy(), q, v, tau, acc, meta, notices, extra)


def _without_gaps(path, t, dt, min_samples, notices):
    """None when the log has no gap; else the slice of its longest gap-free stretch (the
    rest is left out of every fit rather than interpolated across the gap), with a notice."""
    med = float(np.median(dt))
    gaps = np.flatnonzero((dt > GAP_FACTOR * med) & (dt > GAP_MIN))
    if gaps.size == 0:
        return None
    bounds = np.concatenate([[0], gaps + 1, [len(t)]])
    k = int(np.argmax(np.diff(bounds)))
    lo, hi = int(bounds[k]), int(bounds[k + 1])
    first = int(gaps[0])
    notices.append(f"{path.name}: {gaps.size} gap(s) in the recording (the first {float(dt[first]):.3g} s "
                   f"after line {first + 2}, t = {float(t[first]):.6g} s; median interval {med:.3g} s): "
                   f"using lines {lo + 2}..{hi + 1} (t = {float(t[lo]):.6g} .. {float(t[hi - 1]):.6g} s), "
                   "the longest stretch without a gap; the rest is left out, not interpolated")
    if hi - lo < min_samples:
        _fail(path, f"column 't': no stretch between gaps has {min_samples} samples "
                    f"(longest: {hi - lo}, lines {lo + 2}..{hi + 1})")
    return slice(lo, hi)


def _locate_parse_error(path, body, header):
    ncol = len(header)
    for k, ln in enumerate(body):
        fields = ln.split(",")
        if len(fields) != ncol:
            _fail(path, f"line {k + 2}: {len(fields)} fields, the header has {ncol}")
        for c, f in zip(header, fields):
            try:
                float(f)
            except ValueError:
                _fail(path, f"line {k + 2}, column {c!r}: not a number ({f.strip()!r})")
    _fail(path, "cannot parse the numbers")


def check_duration(log: Log, holdout: float, min_fit: float):
    """The log must hold the held-out window plus enough data to fit on."""
    if log.duration < holdout + min_fit:
        raise LogError(f"{log.path}: column 't': the log spans {log.duration:.3g} s, shorter than the "
                       f"held-out window ({holdout:.3g} s) plus {min_fit:.3g} s to fit on (see --holdout)")


def write_log(path, t, q, v, tau, acc=None, meta: dict | None = None, extra: dict | None = None,
              fmt: str = "%.9g"):
    """Write a log in the measured-log format (and the sidecar when meta is given)."""
    from ssmm.io import write_atomic
    path = Path(path)
    cols = [np.asarray(t)[:, None], np.asarray(q)[:, :7], np.asarray(v)[:, :6], np.asarray(q)[:, 7:12],
            np.asarray(v)[:, 6:11], np.asarray(tau)]
    names = list(STATE_COLUMNS)
    if acc is not None:
        cols.append(np.asarray(acc))
        names += IMU_COLUMNS
    for k, x in (extra or {}).items():
        cols.append(np.asarray(x)[:, None])
        names.append(k)
    data = np.hstack(cols)
    buf = io.StringIO()
    np.savetxt(buf, data, delimiter=",", fmt=fmt, header=",".join(names), comments="")
    write_atomic(path, buf.getvalue())
    if meta is not None:
        write_atomic(path.with_suffix(".json"), json.dumps(meta, indent=2, sort_keys=True) + "\n")
    return path
