"""Measured logs: read, validate, write.

Format (docs/identification.md, "Measured logs"): CSV with one header row, SI units,
one row per sample (uniform or not):

    t, x, y, z, qw, qx, qy, qz, wx, wy, wz, vx, vy, vz,
    q_fl, q_fr, q_rl, q_rr, q_arm, dq_fl, dq_fr, dq_rl, dq_rr, dq_arm,
    tau_fl, tau_fr, tau_rl, tau_rr, tau_arm, acc_x, acc_y, acc_z

F1-origin position in the world frame (z up), unit quaternion F1 -> world,
base angular velocity and F1-origin velocity in F1 coordinates, joint angles and
rates, applied joint torques, IMU specific force (acceleration minus gravity) at
the F1 origin in F1 coordinates.  The three IMU columns are optional (all or
none); extra columns are ignored with a notice.  The joint columns above are the CAT
262C's; a log of any machine has q_<j>, dq_<j>, tau_<j> for each of its joints in tau order
(derive.model.Model.joint_names, ``wheel_`` stripped: ssmm/data/log_format.py ``layout``),
read with ``read_log(path, model=...)``; a missing joint column names the model's joints.  An optional JSON sidecar
(``LOG.ssmm-meta.json`` beside ``LOG.csv``; logs written before it also ``LOG.json`` or
``LOG.csv.json``, ignored with a notice when they hold no metadata) carries metadata.

Every problem raises ``LogError`` with a one-line message naming the file and
the column or line (the CLI turns it into exit status 2).

Gaps and spikes are not errors: they are reported, one notice line each, and left
out of every fit rather than interpolated (``split_stretches``, ``find_spikes``).  The
log keeps every stretch between gaps (and between isolated spikes) long enough for the
residual's smoothing; the residual processes each stretch on its own
(ssmm/data/smoothing.py) and concatenates the rows.
"""
from __future__ import annotations

import io
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from derive.validate import did_you_mean

from ..transaction import write_atomic
from .errors import LogError  # noqa: F401  (one line naming the column or line)
from .log_source import source_for
from .log_format import SIDECAR, sidecar_name  # noqa: F401  (also this module's interface)
from .log_format import (  # noqa: F401  (the format is also this module's interface)
    CAT, COLUMNS, COLUMN_LIMITS, GAP_FACTOR, GAP_MIN, IMU_COLUMNS, KNOWN_EXTRA, META_KEYS, MIN_SAMPLES,
    MOVING_MIN, MOVING_Z, QUAT_TOL, SMOOTH_ORDER, SMOOTH_WINDOW, SPIKE_ALONE, SPIKE_K, SPIKE_Z,
    STATE_COLUMNS, STRETCH_WINDOWS, Layout, layout)


@dataclass
class Log:
    path: Path
    t: np.ndarray                 # (N,)
    q: np.ndarray                 # (N, 7 + joints)
    v: np.ndarray                 # (N, 6 + joints)
    tau: np.ndarray               # (N, joints)
    acc: np.ndarray | None        # (N, 3) or None
    meta: dict = field(default_factory=dict)
    notices: list = field(default_factory=list)
    extra: dict = field(default_factory=dict)   # known extra columns (fn_*), name -> (N,)
    breaks: tuple = ()            # sample indices where a new stretch begins (after a gap or a left-out spike)
    left_out: list = field(default_factory=list)   # the notices of samples left out (gaps, spikes; also in notices)
    layout: Layout = CAT          # its columns: the joints of the model it was read for (log_format.Layout)

    @property
    def n(self) -> int:
        return len(self.t)

    @property
    def stretches(self) -> list[tuple[int, int]]:
        """[(lo, hi)] sample ranges recorded without a gap (one for a log without gaps)."""
        b = [0, *self.breaks, self.n]
        return list(zip(b[:-1], b[1:]))

    @property
    def duration(self) -> float:
        """Recorded time: the stretches' spans summed (a gap is no data)."""
        return float(sum(self.t[hi - 1] - self.t[lo] for lo, hi in self.stretches))

    @property
    def dt(self) -> float:
        """Median sample interval within the stretches."""
        return float(np.median(np.concatenate([np.diff(self.t[lo:hi]) for lo, hi in self.stretches])))

    def slice(self, mask_or_slice) -> "Log":
        """The samples selected (a slice or a mask); a stretch boundary stays one."""
        s = mask_or_slice
        sid = np.repeat(np.arange(len(self.stretches)), np.diff([0, *self.breaks, self.n]))[s]
        return Log(self.path, self.t[s], self.q[s], self.v[s], self.tau[s],
                   None if self.acc is None else self.acc[s], dict(self.meta), list(self.notices),
                   {k: x[s] for k, x in self.extra.items()}, tuple(int(i) for i in np.flatnonzero(np.diff(sid)) + 1),
                   list(self.left_out), self.layout)


def _fail(path, msg):
    raise LogError(f"{path}: {msg}")


IGNORED = "_ignored"                 # read_meta's key for the notice of an old-name file it ignored
MAX_PAYLOAD = 1e6                    # kg: above any machine's payload (a typo, or a hostile number)


def old_sidecars(path: Path) -> list[Path]:
    """The names sidecars had before (``LOG.json``, ``LOG.csv.json``): still read."""
    path = Path(path)
    return [p for p in (path.with_suffix(".json"), path.with_name(path.name + ".json")) if p != path]


def sidecar_path(path: Path) -> Path | None:
    """The sidecar a log is read with: ``LOG.ssmm-meta.json``, else an old name."""
    for p in (sidecar_name(path), *old_sidecars(path)):
        if p != Path(path) and p.is_file():
            return p
    return None


def read_meta(path: Path) -> dict:
    """The log's metadata (``{}`` without a sidecar).  A sidecar of the current name that
    is not a JSON object is an error; a file of an old name that is empty, not JSON, not an
    object or has none of the sidecar keys is someone else's file: ignored, with the notice
    under ``IGNORED`` (parse_log moves it to the log's notices)."""
    side = sidecar_path(path)
    if side is None:
        return {}
    old = side != sidecar_name(path)
    try:
        meta = json.loads(side.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        if old:
            return _ignored(side, path, "empty" if _empty(side) else "not valid JSON")
        raise LogError(f"{side}: not valid JSON ({str(exc).splitlines()[0]})") from None
    if not isinstance(meta, dict):
        if old:
            return _ignored(side, path, "not a JSON object")
        raise LogError(f"{side}: expected a JSON object")
    if old and not set(meta) & META_KEYS:
        return _ignored(side, path, "none of the sidecar's keys")
    if "payload" in meta:
        p = meta["payload"]
        if isinstance(p, bool) or not isinstance(p, (int, float)) or not math.isfinite(p) or p < 0:
            raise LogError(f"{side}: payload: expected a mass >= 0 in kg, got {p!r}")
        if p > MAX_PAYLOAD:
            raise LogError(f"{side}: payload: {p!r} kg is more than any machine carries (at most {MAX_PAYLOAD:g} kg)")
    if "ground" in meta:
        g = meta["ground"]
        if (not isinstance(g, list) or len(g) != 7
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in g)):
            raise LogError(f"{side}: ground: expected 7 numbers [z0, slope_x, slope_y, bump_height, "
                           "bump_x, bump_y, bump_sigma]")
    return meta


def _empty(p: Path) -> bool:
    try:
        return p.stat().st_size == 0
    except OSError:
        return False


def _ignored(side: Path, log: Path, why: str) -> dict:
    return {IGNORED: f"{side.name}: not this log's metadata ({why}); ignored (a sidecar is "
                     f"{sidecar_name(log).name})"}


def read_log(path, min_samples: int = MIN_SAMPLES, topic_map=None, raw: dict | None = None,
             window: float = SMOOTH_WINDOW, model=None) -> Log:
    """Read and validate a measured log; raise LogError on the first problem.  A ROS 2 bag
    (or any log given with a `topic_map`) is imported in memory first by its registered
    source (ssmm/data/log_source.py; the bag's: ssmm/bag/source.py).
    `raw`, when given, receives every column as written (name -> values, all rows).
    `window`: the residual's smoothing window [s], which sets how long a stretch between
    gaps must be to be used (``samples_needed``).  `model` (derive.model.Model): the machine
    whose joints the log's columns carry (``log_format.layout``); default the CAT 262C's."""
    path = Path(path)
    cols = CAT if model is None else layout(model)
    source = source_for(path, topic_map)
    if source is not None:
        text, meta, summary = source.csv_text(path, topic_map, model)
        log = parse_log(path, text, min_samples, meta or read_meta(path), raw, window, cols)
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
    return parse_log(path, text, min_samples, read_meta(path), raw, window, cols)


def parse_log(path: Path, text: str, min_samples: int, meta: dict, raw: dict | None = None,
              window: float = SMOOTH_WINDOW, layout: Layout = CAT) -> Log:
    """Validate the CSV text of a log read from `path` (named in every message) against the
    columns of `layout` (a model's joints); gaps and isolated spikes are reported and left out
    (``_usable_rows``)."""
    state, known = layout.state_columns, layout.extra_columns
    lines = _text_lines(text)
    first = next(lines, None)
    if first is None or not first.strip():
        _fail(path, "empty file (expected a header row)")
    header = [h.strip() for h in first.split(",")]
    notices = []
    seen = {}
    for i, h in enumerate(header):
        if not h:
            _fail(path, f"header: column {i + 1} has no name")
        if h in seen:
            _fail(path, f"header: duplicate column {h!r}")
        seen[h] = i
    unknown = [h for h in header if h not in state and h not in IMU_COLUMNS and h not in known]
    for c in state:
        if c not in seen:
            whose = layout.whose() if "_" in c and c[c.index("_") + 1:] in layout.joints else ""
            _fail(path, f"missing column {c!r}{did_you_mean(c, unknown, cutoff=0.5)}{whose}")
    have_imu = [c for c in IMU_COLUMNS if c in seen]
    if have_imu and len(have_imu) < 3:
        c = next(c for c in IMU_COLUMNS if c not in seen)
        _fail(path, f"missing column {c!r}{did_you_mean(c, unknown, cutoff=0.5)} (the IMU columns come all three or none)")
    if unknown:
        notices.append(f"{path.name}: ignoring extra column(s): {', '.join(unknown)}")

    body = _without_trailing_blanks(lines)      # (trailing empty lines dropped, only those)
    row = next(body, None)
    ncol = len(header)
    try:
        # the lines one at a time: a StringIO of the text would hold it again at 4 bytes a character,
        # a list of them again at 50 bytes a line more
        data = (np.loadtxt(itertools.chain([row], body), delimiter=",", ndmin=2) if row is not None
                else np.zeros((0, ncol)))
        if data.shape[1] != ncol:
            raise ValueError
    except ValueError:
        body = text.splitlines()[1:]
        while body and not body[-1].strip():
            body.pop()
        _locate_parse_error(path, body, header)
        raise  # pragma: no cover  (_locate_parse_error always raises)
    n = data.shape[0]
    if raw is not None:
        raw.update({h: data[:, i] for i, h in enumerate(header)})
    if n < min_samples:
        _fail(path, f"too few samples: {n} rows (at least {min_samples} needed)")
    used = state + (IMU_COLUMNS if have_imu else []) + [c for c in known if c in seen]
    cols = {c: data[:, seen[c]] for c in used}
    for c in used:
        bad = ~np.isfinite(cols[c])
        if bad.any():
            k = int(np.argmax(bad))
            _fail(path, f"line {k + 2}, column {c!r}: not a finite number ({float(cols[c][k])!r})")
    for names, limit, unit in layout.limits:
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
    left_out = []
    used, need = _gap_free(path, cols["t"], dt, min_samples, window, left_out)
    _check_quaternions(path, cols, used)
    rows, breaks = _without_spikes(path, cols, used, need, min_samples, left_out, state)
    notices += left_out
    cols = {c: x[rows] for c, x in cols.items()}
    t = cols["t"]
    norm = np.linalg.norm(np.stack([cols[c] for c in ("qw", "qx", "qy", "qz")], axis=1), axis=1)
    nj = len(layout.joints)
    q = np.stack([cols[c] for c in state[1:8] + state[14:14 + nj]], axis=1)
    q[:, 3:7] /= norm[:, None]
    v = np.stack([cols[c] for c in state[8:14] + state[14 + nj:14 + 2 * nj]], axis=1)
    tau = np.stack([cols[c] for c in state[14 + 2 * nj:]], axis=1)
    acc = np.stack([cols[c] for c in IMU_COLUMNS], axis=1) if have_imu else None
    if IGNORED in meta:
        meta = dict(meta)
        notices.append(meta.pop(IGNORED))
    odd = sorted(set(meta) - META_KEYS)
    if odd:
        notices.append(f"{path.name}: sidecar keys not used: {', '.join(odd)}")
    extra = {c: cols[c] for c in known if c in seen}
    return Log(path, t.copy(), q, v, tau, acc, meta, notices, extra, breaks, left_out, layout)


def _text_lines(text: str, chunk: int = 1 << 20):
    """text.splitlines(), one line at a time: each piece of about `chunk` characters ends at a
    newline, so that no line (nor a CR LF pair) is cut."""
    start, n = 0, len(text)
    while start < n:
        end = text.find("\n", start + chunk) if start + chunk < n else -1
        end = n if end < 0 else end + 1
        yield from text[start:end].splitlines()
        start = end


def _without_trailing_blanks(lines):
    """The lines but the empty (or blank) ones at the end."""
    held = []
    for ln in lines:
        if ln.strip():
            yield from held
            held.clear()
            yield ln
        else:
            held.append(ln)


def smoothing_samples(dt: float, window: float = SMOOTH_WINDOW, polyorder: int = SMOOTH_ORDER) -> int:
    """The Savitzky-Golay window in samples (odd, at least polyorder + 2) of the residual's
    smoothing and differentiation (ssmm/data/smoothing.py)."""
    w = int(round(window / dt)) | 1
    return max(w, polyorder + 2 + ((polyorder + 2) % 2 == 0))


def samples_needed(dt: float, window: float = SMOOTH_WINDOW, polyorder: int = SMOOTH_ORDER) -> int:
    """Samples a stretch must hold to be smoothed on its own: STRETCH_WINDOWS windows (the
    filter's edges, half a window each side, are cut; most of the stretch stays)."""
    return STRETCH_WINDOWS * smoothing_samples(dt, window, polyorder)


def split_stretches(t, dt) -> tuple[list[tuple[int, int]], np.ndarray]:
    """([(lo, hi)] row ranges without a gap, the rows k after which a gap follows).  A gap: an
    interval over GAP_FACTOR median intervals and over GAP_MIN s."""
    med = float(np.median(dt))
    gaps = np.flatnonzero((dt > GAP_FACTOR * med) & (dt > GAP_MIN))
    bounds = [0, *(int(k) + 1 for k in gaps), len(t)]
    return list(zip(bounds[:-1], bounds[1:])), gaps


def _neighbour_line(t, x, k: int, idx=None):
    """The least-squares line through the 2k neighbours of interior samples i (k..n-k-1, or
    those of `idx`, positions into that range), i itself left out: (its value at t_i, the RMS
    of the neighbours about it with 2k - 2 degrees of freedom: the local roughness).  On a
    uniform grid the value is the neighbours' mean (symmetric positions), a linear filter; the
    roughness is computed where asked only (it costs a window per sample)."""
    n = len(x)
    if idx is None and np.ptp(np.diff(t)) <= 1e-3 * float(np.median(np.diff(t))):
        kern = np.r_[np.ones(k), 0.0, np.ones(k)] / (2 * k)
        return np.correlate(x, kern, mode="valid"), None
    nb = np.r_[0:k, k + 1:2 * k + 1]
    idx = np.arange(n - 2 * k) if idx is None else np.asarray(idx)
    X = sliding_window_view(x, 2 * k + 1)[idx]
    T = sliding_window_view(t - t[0], 2 * k + 1)[idx]
    xn, tn = X[:, nb], T[:, nb]
    xm, tm = xn.mean(axis=1, keepdims=True), tn.mean(axis=1, keepdims=True)
    dtn = tn - tm
    slope = np.sum(dtn * (xn - xm), axis=1, keepdims=True) / np.sum(dtn * dtn, axis=1, keepdims=True)
    r = np.sqrt(np.sum((xn - xm - slope * dtn) ** 2, axis=1) / (2 * k - 2))
    return (xm + slope * (T[:, [k]] - tm))[:, 0], r


def find_spikes(t, cols: dict, stretches, k: int = SPIKE_K) -> list[tuple[int, str, float, float]]:
    """Isolated spikes: [(row, column, value, value its neighbours give)], by row.

    A Hampel-type test, column by column, within each stretch (never across a gap): the
    deviation e of a sample from the least-squares line through its 2k neighbours (a line, not
    a running median: on a monotone stretch -- a wheel angle -- the median is the sample itself
    and the deviations' scale collapses to zero), against the robust scale
    s = max(r, 1.4826 MAD(e) / sqrt(1 + 1/(2k))): r the neighbours' own roughness about their
    line (a burst, a step or ringing makes it large), the MAD over the stretch the column's
    noise (never below the CSV's 9-digit resolution).  A spike is |e| > SPIKE_Z s.  A physical
    transient (a wheel slipping, an impact, the controller answering it) moves several streams
    at once, a sensor fault one: a candidate is dropped when MOVING_MIN other columns deviate by
    more than MOVING_Z of their own MAD scale within one sample; and it must be alone in its
    column: no other sample within SPIKE_ALONE s (beyond the k its own deviation reaches)
    deviates by MOVING_Z (a train of contact impacts in an IMU is the machine's own).  Steps
    are no spikes (the neighbours do not lie on a line).  Only isolated spikes are found (two
    faulty samples within k of each other hide each other); the first and last k samples of a
    stretch are not tested."""
    out = []
    for lo, hi in stretches:
        if hi - lo < 2 * k + 3:
            continue
        tt = t[lo:hi]
        alone = max(int(round(SPIKE_ALONE / float(np.median(np.diff(tt))))), k + 1)
        dev, scale, fits = {}, {}, {}
        for c, x in cols.items():
            fit, _ = _neighbour_line(tt, x[lo:hi], k)
            e = x[lo + k:hi - k] - fit
            sc = 1.4826 * float(np.median(np.abs(e - np.median(e)))) / math.sqrt(1 + 1 / (2 * k))
            dev[c], fits[c] = np.abs(e), fit
            scale[c] = max(sc, 1e-9 * (1.0 + float(np.median(np.abs(x[lo:hi])))))
        moving = {}
        for c in cols:
            g = dev[c] / scale[c]
            moving[c] = np.maximum(g, np.maximum(np.r_[0.0, g[:-1]], np.r_[g[1:], 0.0])) > MOVING_Z
        busy = np.sum(list(moving.values()), axis=0)
        for c, x in cols.items():
            cand = np.flatnonzero((dev[c] > SPIKE_Z * scale[c]) & (busy - moving[c] < MOVING_MIN))
            if not cand.size:
                continue
            _, r = _neighbour_line(tt, x[lo:hi], k, cand)
            g = dev[c] / scale[c]
            for i in cand[dev[c][cand] > SPIKE_Z * np.maximum(r, scale[c])]:
                if not _alone(g, int(i), k, alone):
                    continue
                row = lo + k + int(i)
                out.append((row, c, float(x[row]), float(fits[c][i])))
    return sorted(out)


def _alone(g, i: int, k: int, w: int) -> bool:
    """No deviation over MOVING_Z (scale units g) within w samples of i, beyond the k each side
    that i's own deviation reaches as a neighbour."""
    near = np.r_[g[max(i - w, 0):max(i - k, 0)], g[i + k + 1:i + w + 1]]
    return not (near > MOVING_Z).any()


def _gap_free(path, t, dt, min_samples, window, notices):
    """(stretches used, samples a stretch needs): every stretch between gaps that holds
    ``samples_needed``; shorter ones are left out and named in the gap notice (one line).
    Nothing is interpolated: the residual smooths each stretch on its own."""
    med = float(np.median(dt))
    need = max(min_samples, samples_needed(med, window))
    stretches, gaps = split_stretches(t, dt)
    used, short = _long_enough(path, stretches, need, min_samples)
    if gaps.size:
        notices.append(_gap_notice(path, t, dt, gaps, used, short, need, med))
    return used, need


def _check_quaternions(path, cols, stretches):
    """Every used row's quaternion has unit norm (QUAT_TOL): a format error, not a spike."""
    rows = np.concatenate([np.arange(lo, hi) for lo, hi in stretches])
    norm = np.linalg.norm(np.stack([cols[c][rows] for c in ("qw", "qx", "qy", "qz")], axis=1), axis=1)
    bad = np.abs(norm - 1) > QUAT_TOL
    if bad.any():
        k = int(np.argmax(bad))
        _fail(path, f"line {int(rows[k]) + 2}, columns 'qw'..'qz': quaternion norm {norm[k]:.6g} is not 1 "
                    f"(tolerance {QUAT_TOL:g})")


def _without_spikes(path, cols, stretches, need, min_samples, notices, state=STATE_COLUMNS):
    """(rows used, breaks): the stretches cut at their isolated spikes (``find_spikes``; the
    spike's row left out, like a gap), the pieces shorter than `need` left out too; one
    notice line naming them."""
    spikes = find_spikes(cols["t"], {c: cols[c] for c in state[1:] + IMU_COLUMNS if c in cols}, stretches)
    if spikes:
        stretches, short = _long_enough(path, _cut(stretches, [r for r, *_ in spikes]), need, min_samples)
        notices.append(_spike_notice(path, spikes, short, need))
    rows = np.concatenate([np.arange(lo, hi) for lo, hi in stretches])
    breaks = tuple(int(b) for b in np.cumsum([hi - lo for lo, hi in stretches])[:-1])
    return rows, breaks


def _cut(stretches, rows):
    """The stretches with the given rows taken out (each such row ends one and starts the next)."""
    out = []
    rows = sorted(set(rows))
    for lo, hi in stretches:
        a = lo
        for r in rows:
            if lo <= r < hi:
                out.append((a, r))
                a = r + 1
        out.append((a, hi))
    return [(a, b) for a, b in out if b > a]


def _long_enough(path, stretches, need, min_samples):
    """(used, short): the stretches with at least `need` samples, the rest.  When none has,
    the longest is used alone if it has min_samples (the residual then names the window it
    lacks); else the log is refused."""
    used = [s for s in stretches if s[1] - s[0] >= need]
    if not used:
        lo, hi = max(stretches, key=lambda s: s[1] - s[0])
        if hi - lo < min_samples:
            _fail(path, f"column 't': no stretch between gaps has {min_samples} samples "
                        f"(longest: {hi - lo}, lines {lo + 2}..{hi + 1})")
        used = [(lo, hi)]
    return used, [s for s in stretches if s not in used]


def _lines(ranges, most: int = 4) -> str:
    """'lines 2..101, 103..300' (the first `most`, then how many more)."""
    txt = ", ".join(f"{lo + 2}..{hi + 1}" for lo, hi in ranges[:most])
    more = f" and {len(ranges) - most} more" if len(ranges) > most else ""
    return f"line{'s' if len(ranges) > 1 or ranges[0][1] - ranges[0][0] > 1 else ''} {txt}{more}"


def _gap_notice(path, t, dt, gaps, used, short, need, med) -> str:
    where = ", ".join(f"{float(dt[k]):.3g} s after line {k + 2} (t = {float(t[k]):.6g} s)" for k in gaps[:3])
    where += f" and {gaps.size - 3} more" if gaps.size > 3 else ""
    n_used = sum(hi - lo for lo, hi in used)
    out = (f"{path.name}: {gaps.size} gap(s) in the recording (median interval {med:.3g} s): {where}; "
           f"using {len(used)} stretch(es) without a gap, {_lines(used)} ({n_used} of {len(t)} samples), "
           "each smoothed and differentiated on its own, not interpolated across a gap")
    if short:
        out += f"; left out, shorter than {need} samples: {_lines(short)}"
    return out


def _spike_notice(path, spikes, short, need) -> str:
    per = {}
    for _, c, _, _ in spikes:
        per[c] = per.get(c, 0) + 1
    row, c, x, fit = spikes[0]
    out = (f"{path.name}: {len(spikes)} isolated spike(s) (over {SPIKE_Z:g} robust sigma off the line through "
           f"{2 * SPIKE_K} neighbours, no other stream moving) in " + ", ".join(f"{k} ({n})" for k, n in per.items())
           + f"; the first at line {row + 2}, column {c!r} = {x:.6g} (its neighbours give {fit:.6g}); "
           "left out of the fit like gaps (the stretch is cut there, not interpolated)")
    if short:
        out += f"; left out with them, shorter than {need} samples: {_lines(short)}"
    return out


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
    """The log must hold the held-out window plus enough data to fit on (recorded time:
    gaps do not count)."""
    if log.duration < holdout + min_fit:
        raise LogError(f"{log.path}: column 't': the log spans {log.duration:.3g} s, shorter than the "
                       f"held-out window ({holdout:.3g} s) plus {min_fit:.3g} s to fit on (see --holdout)")


def write_log(path, t, q, v, tau, acc=None, meta: dict | None = None, extra: dict | None = None,
              fmt: str = "%.9g", layout: Layout = CAT):
    """Write a log in the measured-log format (and the sidecar when meta is given), with the
    joint columns of `layout` (default the CAT 262C's)."""
    path = Path(path)
    nj = len(layout.joints)
    cols = [np.asarray(t)[:, None], np.asarray(q)[:, :7], np.asarray(v)[:, :6], np.asarray(q)[:, 7:7 + nj],
            np.asarray(v)[:, 6:6 + nj], np.asarray(tau)]
    names = list(layout.state_columns)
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
        write_atomic(sidecar_name(path), json.dumps(meta, indent=2, sort_keys=True) + "\n")
    return path
