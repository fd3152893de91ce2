"""Measured logs: read, validate, write.

Format (docs/identification.md, "Measured logs"): CSV with one header row, SI units,
one row per sample (uniform or not):

    t, x, y, z, qw, qx, qy, qz, wx, wy, wz, vx, vy, vz,
    q_<joint> ..., dq_<joint> ..., tau_<joint> ..., acc_x, acc_y, acc_z

F1-origin position in the world frame (z up), unit quaternion F1 -> world,
base angular velocity and F1-origin velocity in F1 coordinates, joint angles and
rates, applied joint torques, IMU specific force (acceleration minus gravity) at
the F1 origin in F1 coordinates.  The three IMU columns are optional (all or
none); extra columns are ignored with a notice.  A log of any machine has q_<j>, dq_<j>,
tau_<j> for each of its joints in tau order
(derive.model.Model.joint_names, ``wheel_`` stripped: ssmm/data/log_format.py ``layout``),
read with ``read_log(path, model=...)``; a missing joint column names the model's joints.  An optional JSON sidecar
(``LOG.ssmm-meta.json`` beside ``LOG.csv``; logs written before it also ``LOG.json`` or
``LOG.csv.json``, ignored with a notice when they hold no metadata) carries metadata (log_sidecar.py).

Every problem raises ``LogError`` with a one-line message naming the file and
the column or line (the CLI turns it into exit status 2).

Gaps and spikes are not errors: they are reported, one notice line each, and left
out of every fit rather than interpolated (log_gaps.py: ``split_stretches``, ``find_spikes``).  The
log keeps every stretch between gaps (and between isolated spikes) long enough for the
residual's smoothing; the residual processes each stretch on its own
(ssmm/data/smoothing.py) and concatenates the rows.
"""
from __future__ import annotations

import io
import json
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from derive.validate import did_you_mean

from ..transaction import write_atomic
from .errors import LogError  # noqa: F401  (one line naming the column or line)
from .log_gaps import gap_free, without_spikes
from .log_sidecar import IGNORED, read_meta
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


def read_log(path, min_samples: int = MIN_SAMPLES, topic_map=None, raw: dict | None = None,
             window: float = SMOOTH_WINDOW, model=None, extra: bool = True) -> Log:
    """Read and validate a measured log; raise LogError on the first problem.  A ROS 2 bag
    (or any log given with a `topic_map`) is imported in memory first by its registered
    source (ssmm/data/log_source.py; the bag's: ssmm/bag/source.py).
    `raw`, when given, receives every column as written (name -> values, all rows).
    `window`: the residual's smoothing window [s], which sets how long a stretch between
    gaps must be to be used (log_gaps.py ``samples_needed``).  `model` (derive.model.Model): the machine
    whose joints the log's columns carry (``log_format.layout``); default the CAT 262C's.
    `extra`: keep the simulator's own columns (fn_*: the view reads them; identification and the
    residual do not, and a long log's are tens of MB)."""
    log = _read(path, min_samples, topic_map, raw, window, model)
    if not extra:
        log.extra.clear()
    return log


def _read(path, min_samples, topic_map, raw, window, model) -> Log:
    """``read_log``'s reading: a registered source's text, or the file."""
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
    size = _check_text(path)              # (the whole file is UTF-8 text before a line is parsed)
    return _parse(path, lambda: _file_lines(path), size, min_samples, read_meta(path), raw, window, cols)


def parse_log(path: Path, text: str, min_samples: int, meta: dict, raw: dict | None = None,
              window: float = SMOOTH_WINDOW, layout: Layout = CAT) -> Log:
    """Validate the CSV text of a log read from `path` (named in every message) against the
    columns of `layout` (a model's joints); gaps and isolated spikes are reported and left out
    (``_usable_rows``)."""
    return _parse(path, lambda: _text_lines(text), (text.count("\n") + 1, len(text)), min_samples, meta, raw,
                  window, layout)


def _parse(path: Path, lines_of, size: tuple, min_samples: int, meta: dict, raw: dict | None = None,
           window: float = SMOOTH_WINDOW, layout: Layout = CAT) -> Log:
    """``parse_log`` of the lines ``lines_of()`` yields (a fresh iterator at each call: a parse
    error is located by reading them again); `size`: (line ends, characters) of the text.  The
    numbers go a piece at a time into one table (``_table``), never all the text nor a Python
    object per value."""
    state, known = layout.state_columns, layout.extra_columns
    lines = lines_of()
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
    ncol = len(header)
    # rows: at most one a line, and a row of ncol numbers takes at least 2 ncol characters
    data = _table(body, ncol, min(size[0], size[1] // (2 * ncol) + 1))
    if data is None:
        body = lines_of()
        next(body)
        _locate_parse_error(path, _without_trailing_blanks(body), header)
        raise AssertionError  # pragma: no cover  (_locate_parse_error always raises)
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
    used, need = gap_free(path, cols["t"], dt, min_samples, window, left_out)
    _check_quaternions(path, cols, used)
    rows, breaks = without_spikes(path, cols, used, need, min_samples, left_out, state)
    notices += left_out
    every = len(rows) == n              # (rows are increasing: every row, in order)

    def col(c):
        """The used rows of column c (a view of the table when every row is used)."""
        return cols[c] if every else cols[c][rows]
    t = col("t").copy()
    norm = np.linalg.norm(np.stack([col(c) for c in ("qw", "qx", "qy", "qz")], axis=1), axis=1)
    nj = len(layout.joints)
    q = np.stack([col(c) for c in state[1:8] + state[14:14 + nj]], axis=1)
    q[:, 3:7] /= norm[:, None]
    v = np.stack([col(c) for c in state[8:14] + state[14 + nj:14 + 2 * nj]], axis=1)
    tau = np.stack([col(c) for c in state[14 + 2 * nj:]], axis=1)
    acc = np.stack([col(c) for c in IMU_COLUMNS], axis=1) if have_imu else None
    if IGNORED in meta:
        meta = dict(meta)
        notices.append(meta.pop(IGNORED))
    odd = sorted(set(meta) - META_KEYS)
    if odd:
        notices.append(f"{path.name}: sidecar keys not used: {', '.join(odd)}")
    extra = {c: col(c).copy() for c in known if c in seen}     # (own arrays: the table is let go)
    return Log(path, t, q, v, tau, acc, meta, notices, extra, breaks, left_out, layout)


PIECE = 1 << 22          # bytes (or characters) of the text read and parsed at a time


def _table(body, ncol: int, rows_hint: int):
    """The (rows, ncol) array of the numbers on the lines of `body` (``np.loadtxt``'s parse, a
    piece of lines at a time, into one array grown in place), or None when a line does not parse
    into ncol numbers (the caller names it: ``_locate_parse_error``)."""
    data = np.empty((max(rows_hint, 1), ncol))
    n, seen = 0, False
    for piece in _pieces(body):
        seen = True
        try:
            with warnings.catch_warnings():          # (a piece of comment lines only: no rows)
                warnings.simplefilter("ignore", UserWarning)
                part = np.loadtxt(piece, delimiter=",", ndmin=2)
        except ValueError:
            return None
        if not len(part):
            continue
        if part.shape[1] != ncol:
            return None
        if n + len(part) > len(data):
            data.resize((max(2 * len(data), n + len(part)), ncol), refcheck=False)
        data[n:n + len(part)] = part
        n += len(part)
    if seen and not n:          # lines, but no numbers on any (what loadtxt of them all refuses)
        return None
    data.resize((n, ncol), refcheck=False)
    return data


def _pieces(lines, chars: int | None = None):
    """The lines in lists of about `chars` characters (default PIECE)."""
    chars = chars or PIECE
    piece, size = [], 0
    for ln in lines:
        piece.append(ln)
        size += len(ln) + 1
        if size >= chars:
            yield piece
            piece, size = [], 0
    if piece:
        yield piece


def _check_text(path) -> tuple:
    """Read the file once as UTF-8 (LogError naming the first byte that is not, or the OS error):
    (its line ends + 1, its characters)."""
    lines = chars = 0
    for text in _blocks(path):
        lines += text.count("\n") + text.count("\r")
        chars += len(text)
    return lines + 1, chars


def _blocks(path, size: int | None = None):
    """The file's text in pieces of about `size` bytes, each ending at a line end (LF, else CR
    not last in the piece: no CR LF pair is cut), decoded as UTF-8 (LogError naming the first
    byte that is not, offset from the file's start); `size` default PIECE."""
    size = size or PIECE
    try:
        with open(path, "rb") as f:
            rest, offset = b"", 0
            while True:
                block = f.read(size)
                if not block:
                    break
                block = rest + block
                cut = block.rfind(b"\n") + 1 or block.rfind(b"\r", 0, len(block) - 1) + 1
                if not cut:
                    rest = block
                    continue
                rest = block[cut:]
                yield _utf8(path, block[:cut], offset)
                offset += cut
            if rest:
                yield _utf8(path, rest, offset)
    except OSError as exc:
        _fail(path, f"cannot read: {exc.strerror or exc.__class__.__name__}")


def _utf8(path, block: bytes, offset: int) -> str:
    try:
        return block.decode("utf-8")
    except UnicodeDecodeError as exc:
        _fail(path, f"cannot read: not UTF-8 text (byte {offset + exc.start})")


def _file_lines(path):
    """The file's lines (str.splitlines of its text, as of ``Path.read_text``'s), a piece at a time."""
    for text in _blocks(path):
        yield from text.splitlines()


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


def _check_quaternions(path, cols, stretches):
    """Every used row's quaternion has unit norm (QUAT_TOL): a format error, not a spike."""
    rows = np.concatenate([np.arange(lo, hi) for lo, hi in stretches])
    norm = np.linalg.norm(np.stack([cols[c][rows] for c in ("qw", "qx", "qy", "qz")], axis=1), axis=1)
    bad = np.abs(norm - 1) > QUAT_TOL
    if bad.any():
        k = int(np.argmax(bad))
        _fail(path, f"line {int(rows[k]) + 2}, columns 'qw'..'qz': quaternion norm {norm[k]:.6g} is not 1 "
                    f"(tolerance {QUAT_TOL:g})")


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
