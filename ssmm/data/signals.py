"""The smoothed log and every quantity derived from it that the channels (channels.py) and
the effects' regressors (derive/effects) use: ``prepare(log, model)`` -> ``Signals``."""
from __future__ import annotations

from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np
import scipy.fft as sfft

from derive import effects as fx
from derive import spatial as sv
from derive.ground import FLAT
from derive.model import Model

from .axles import yaw_balance
from .errors import LogError
from .geometry import Geometry, geometry
from .kernels import by_rows, kernel, wheel_depth_kernel
from .kinematics import manipulator_kinematics
from .logs import SMOOTH_ORDER, SMOOTH_WINDOW, Log, layout
from . import windows
from .smoothing import each_stretch, first_order_lag, savgol, sg_window, stretches


@dataclass
class Options:
    window: float = SMOOTH_WINDOW   # Savitzky–Golay window [s] (0.41)
    polyorder: int = SMOOTH_ORDER
    tip_clearance: float = 0.05     # tip at least this far above the ground [m]
    corner_clearance: float = 0.01  # base corners at least this far above the ground [m] (at most half the machine's own)
    slide_speed: float = 0.1        # slip speed above which a wheel slides [m/s]
    min_load: float = 0.2           # every wheel's estimated load above this share of its static load
    grip_share: float = 0.5         # a gripping wheel's longitudinal force below this share of mu N
    grip_load: float = 0.5          # ... and its estimated load above this share of its static load
    straight_yaw_rate: float = 0.1  # rad/s: below it the base drives straight (its wheels roll, none skids)


# the lagged torques (each (N, 2) or (N, wheels)) a fit of a lag holds: the last few (a scan or
# a finite-difference step rarely returns to an older T; one that does computes it again)
LAG_ARRAYS = 8
# what the decision, its report and apply read of the signals once the design holds its columns
# (identify/decision.py, explain.py, ssmm/data/offsets.py, report.py, apply.py): the states, the
# torques and these derived quantities (``Signals.slim``)
KEPT_AFTER_DESIGN = ("gripping", "slip", "wheel_height", "N_hat", "wheel_force", "loaded")   # the last two: offsets.diagonal_loads
# the padded spectra a shift holds (a fit of a time offset shifts one signal at many delays):
# the last few
FFT_SPECTRA = 2


@dataclass
class Signals:
    """The log on a uniform grid, smoothed, with the quantities the channels and the
    effects' regressors use (all in F1 unless noted; N samples):

    t, dt; q (N, nq); v, vdot (N, nv) (Savitzky–Golay); tau (N, J) smoothed applied
    torques (after an active drive lag); tau_logged (N, J) smoothed logged torques;
    id (N, nv) inverse dynamics of the model; v_lin (N, 3); wheel_rate (N, W);
    arm_rate (N,) the first manipulator joint's, joint_rate(name); wheel_radius (W,); R (N, 3, 3)
    F1 -> world; N_hat (N, W) estimated wheel loads; wheel_force (N, W)
    each wheel's longitudinal force from its row, (τ − ID)/r; wheel_axle_sliding (N, W) its axle
    skids; gripping (N, W) it rolls without slip (the rolling channel); slip (N, W, 2) slip
    velocities at the wheel contacts; sliding (N,) the yaw balance has a check (``yaw_balance``);
    lateral_weight (N, W) each wheel's weight in it; friction_moment (N,) the
    sliding-friction yaw moment per unit mu; mu; tip_F1 (N, 3); tip_load (N, 3)
    tip acceleration minus gravity; joint_axis, joint_origin (N, M, 3) the manipulator joints'
    axes and origins in F1; centroid_world (N, 2)
    of the wheel contacts; acc (N, 3) smoothed IMU or None; acc_pred (N, 3) the
    specific force from the states; valid (N,) interior samples (filter edges cut);
    bounds [(lo, hi)] the stretches without a gap (filters, lags and shifts run on each alone);
    inverse_dynamics the function ID(q, v, vdot) that gave `id` (an effect's derivative of it:
    arm_compliance).
    """
    t: np.ndarray
    dt: float
    q: np.ndarray
    v: np.ndarray
    vdot: np.ndarray
    tau: np.ndarray
    tau_logged: np.ndarray
    tau_raw: np.ndarray
    id: np.ndarray
    geom: Geometry
    gravity: np.ndarray           # (3,) in the world frame (R: computed when asked)
    ground: tuple
    mu: float
    opts: Options
    valid: np.ndarray
    acc: np.ndarray | None = None
    extras: dict = field(default_factory=dict)
    bounds: tuple = ()
    inverse_dynamics: Callable | None = field(default=None, repr=False, compare=False)
    _lag_cache: dict = field(default_factory=dict, repr=False)     # key -> the first T asking for it
    _lag_arrays: dict = field(default_factory=dict, repr=False)    # key -> its lag, the last LAG_ARRAYS
    _fft_cache: list = field(default_factory=list, repr=False)
    _keep_spectra: bool = field(default=True, repr=False)          # (``without_spectra``)
    _wheel_sums: tuple | None = field(default=None, repr=False)    # lag_change's torque sums, raw and smoothed

    def forget(self):
        """Drop the lags and spectra held for a fit (computed again, the same, if asked again)."""
        self._lag_arrays.clear()
        self._fft_cache.clear()

    def slim(self):
        """Let go what only the channels and the candidates' regressors read, once the design is
        made (identify): the other derived quantities, the inverse dynamics, the smoothed IMU, the
        fits' lags and spectra.  Asking for one of those afterwards fails (KeyError, None), never a silent change."""
        self.release(KEPT_AFTER_DESIGN)
        self.id = self.acc = None      # (the IMU's channels hold what the decision reads of it)
        self._wheel_sums = None
        self._lag_cache.clear()
        self.forget()

    def release(self, keep):
        """Let go the derived quantities (extras) not in `keep` (a later read fails: KeyError)."""
        self.extras = {k: x for k, x in self.extras.items() if k in keep}

    @contextmanager
    def without_spectra(self):
        """Shifts that neither keep nor reuse a spectrum (a column's made and let go: the same
        numbers): for the few shifts of a fitted delay, not the many of its fit."""
        self._keep_spectra = False
        try:
            yield self
        finally:
            self._keep_spectra = True

    def each(self, f, x):
        """f applied to every stretch of x (axis 0) on its own, concatenated."""
        return each_stretch(self.bounds or ((0, len(self.t)),), f, x)

    @property
    def t_recorded(self):
        """Time with every gap closed to one sample interval: the clock of the recorded data
        (the held-out window is the last seconds recorded)."""
        t = np.array(self.t, dtype=float)
        for lo, _ in self.bounds[1:]:
            t[lo:] -= t[lo] - t[lo - 1] - self.dt
        return t

    @property
    def R(self):
        """(N, 3, 3) F1 -> world (not held, nor remembered: computed from q again when asked, the
        same numbers, in chunks of rows)."""
        return by_rows(sv.rotations, self.q[:, 3:7])

    # simple views
    @property
    def v_lin(self):
        return self.v[:, 3:6]

    @property
    def wheel_rate(self):
        return self.v[:, self.geom.wheel_v]

    @property
    def arm_rate(self):
        """The first manipulator joint's rate (the CAT's arm)."""
        return self.v[:, self.geom.arm_v]

    def joint_rate(self, joint: str):
        """The rate of a manipulator joint (its channel's name)."""
        g = self.geom
        return self.v[:, g.joint_v[g.joints.index(joint)]]

    @property
    def wheel_radius(self):
        return self.geom.wheel_radius

    def smooth(self, x, deriv=0):
        """Savitzky–Golay smoothing (derivative `deriv`), stretch by stretch."""
        return self.each(lambda y: savgol(y, self.dt, self.opts, deriv), x)

    def _lagged(self, key, T: float, compute):
        """A fit's lag, remembered by T rounded to 1e-9 s: a key's value is the one at the first
        T that asked for it (64 keys, then all forgotten at once).  Only the last LAG_ARRAYS
        values are held; an older key's is computed again at its first T (the same numbers)."""
        if key not in self._lag_cache:
            if len(self._lag_cache) > 64:
                self._lag_cache.clear()
                self._lag_arrays.clear()
            self._lag_cache[key] = T
        if key not in self._lag_arrays:
            if len(self._lag_arrays) >= LAG_ARRAYS:
                del self._lag_arrays[next(iter(self._lag_arrays))]
            self._lag_arrays[key] = compute(self._lag_cache[key])
        return self._lag_arrays[key]

    def lagged_wheel_torque(self, T: float):
        return self._lagged(round(float(T), 9), T, lambda T: self.smooth(
            self.each(lambda u: first_order_lag(u, T, self.dt), self.tau_raw[:, self.geom.wheel_tau])))

    def lag_change(self, T: float):
        """(Σ_w Δτ_w / r_w, Σ_w y_w Δτ_w / r_w) for Δτ = logged minus lagged wheel torques
        (first-order lag T, smoothed like sig.tau): the change of the wheels' total longitudinal
        force and of its yaw moment about x1.  Both are linear in the torques, so the lag and the
        smoothing run on the two combinations instead of the four wheels."""
        if self._wheel_sums is None:           # (the same for every T: once)
            g = self.geom
            W = np.column_stack([1.0 / g.wheel_radius, g.contact[:, 1] / g.wheel_radius])     # (wheels, 2)
            u = self.tau_raw[:, g.wheel_tau] @ W
            self._wheel_sums = (u, self.smooth(u))
        u, smooth_u = self._wheel_sums

        def compute(T):
            lagged = self.smooth(self.each(lambda x: first_order_lag(x, T, self.dt), u))
            d = smooth_u - lagged
            return d[:, 0], d[:, 1]
        return self._lagged(("change", round(float(T), 9)), T, compute)

    def loads_of(self, W):
        """Wheel loads (N, wheels) carried by a base-row wrench W (N, 6) = [moment; force] in F1:
        sum N = Fz, sum y N = Mx + zc Fy, sum x N = zc Fx - My; four wheels: warp = 0; any other
        number: the loads of a rigid base on equal springs (linear in the wheel's x and y: the
        least-norm solution of the three balances; on a symmetric four-wheel rectangle the same)."""
        P = self.geom.contact
        zc = float(P[:, 2].mean())
        b = np.column_stack([W[:, 5], W[:, 0] + zc * W[:, 4], zc * W[:, 3] - W[:, 1]])
        if len(P) == 4:
            A = np.array([np.ones(4), P[:, 1], P[:, 0], np.sign(P[:, 0]) * np.sign(P[:, 1])])
            return np.linalg.solve(A, np.column_stack([b, np.zeros(len(W))]).T).T
        return b @ np.linalg.pinv(np.array([np.ones(len(P)), P[:, 1], P[:, 0]])).T

    def friction_lateral_of(self, N):
        """Sliding-friction lateral force per unit mu, as the lateral channel weighs it
        (``lateral_weight``), for wheel loads N (N, wheels).  Each row from its own loads and
        slip: in chunks of rows (``by_rows``), the slip's lateral direction slip_y / |slip|."""
        def rows(N, slip, weight):
            side = slip[..., 1] / np.maximum(np.linalg.norm(slip, axis=2), 1e-9)
            return (-N * side * weight).sum(axis=1)
        return by_rows(rows, N, self.slip, self.lateral_weight)

    def lateral(self, dMz, dFy, dfx):
        """Change of the lateral channel for a change of the base rows' yaw moment and
        lateral force (dMz, dFy, (N,)) and of the wheels' longitudinal forces (dfx, (N, wheels)):
        c_M (Mz + Σ y_w fx_w) + c_F Fy with the per-sample coefficients of ``yaw_balance``."""
        n = len(self.t)
        P = self.geom.contact
        dMz = np.broadcast_to(np.asarray(dMz, float), (n,))
        dFy = np.broadcast_to(np.asarray(dFy, float), (n,))
        dfx = np.broadcast_to(np.asarray(dfx, float), (n, len(P)))
        cM, cF = self.extras["yaw_coefficients"]
        return cM * (dMz + dfx @ P[:, 1]) + cF * dFy

    def shift(self, x, d: float):
        """x(t - d): a band-limited (Fourier phase) shift, which keeps the noise's
        variance; linear interpolation would average neighbouring samples and so
        'explain' noise by a fractional delay.  Each stretch on its own, its ends padded
        with edge values."""
        return self.each(lambda y: self._shift(y, d), x)

    def _shift(self, x, d: float):
        n = len(x)
        pad = min(n, int(abs(d) / self.dt) + 64)
        m = 1 << int(np.ceil(np.log2(n + 2 * pad)))
        # the padded signal's spectrum is the same for every shift of one size (a fit tries many)
        hit = [F for (xx, key), F in self._fft_cache if xx is x and key == (pad, m)]
        # one column at a time (each column's transform is the one the whole array's has): the
        # temporaries are a column's, not the signal's
        if hit:
            F = hit[0]
        elif not self._keep_spectra:
            F = None
        else:
            F = np.empty((m // 2 + 1,) + x.shape[1:], complex)
            for k in np.ndindex(x.shape[1:]):
                F[(slice(None),) + k] = sfft.rfft(np.pad(x[(slice(None),) + k], pad, mode="edge"), m)
            # (the last FFT_SPECTRA - 1 and this one; FFT_SPECTRA = 1: this one alone)
            older = self._fft_cache[max(0, len(self._fft_cache) + 1 - FFT_SPECTRA):]
            self._fft_cache[:] = older + [((x, (pad, m)), F)]
        phase = np.exp(-2j * np.pi * np.fft.rfftfreq(m, self.dt) * d)
        y = np.empty(x.shape)
        for k in np.ndindex(x.shape[1:]):
            col = (slice(None),) + k
            Fk = F[col] if F is not None else sfft.rfft(np.pad(x[col], pad, mode="edge"), m)
            y[col] = sfft.irfft(Fk * phase, m)[pad:pad + n]
        return y


def prepare(log: Log, model: Model, opts: Options | None = None, geom: Geometry | None = None,
            extras=None, rows: int | None = None) -> Signals:
    """The signals of the log; `extras`: the names of the derived quantities kept (default all).
    A log of more than `rows` rows (windows.py ``ROWS``) is computed a window at a time and
    assembled (``by_window``): the same numbers, with the temporaries of one window."""
    geom = geom or geometry(model)
    grid = Grid.of(log, model, opts or Options(), geom)
    if grid.one_window(rows):               # (the whole log at once)
        return kept(grid.whole(model, geom), extras)
    out = windows.Assembled(grid.n)
    for s, a, b, skip in by_window(grid, model, geom, rows):
        windows.put_window(out, grid, s, a, b, skip, extras)
        del s                # (a window's signals gone before the next one's are made)
    return windows.assembled(out, grid, model, geom)


def kept(sig: Signals, extras) -> Signals:
    """sig with only the derived quantities `extras` (None: all)."""
    if extras is not None:
        sig.release(extras)
    return sig


@dataclass
class Grid:
    """The log on its uniform grid, stretch by stretch (smoothing.py ``stretches``), with what
    is computed on the whole grid before any window: the filter edges (`valid`) and the wheel
    torques through an active drive lag (`applied`, restarted at each stretch: its state across
    a gap is unknown; None without one)."""
    t: np.ndarray
    q: np.ndarray
    v_raw: np.ndarray
    tau_raw: np.ndarray
    acc_raw: np.ndarray | None
    dt: float
    bounds: tuple
    valid: np.ndarray
    applied: np.ndarray | None
    opts: Options
    ground: tuple

    @classmethod
    def of(cls, log: Log, model: Model, opts: Options, geom: Geometry) -> "Grid":
        check_layout(log, model)
        t, q, v_raw, tau_raw, acc_raw, dt, bounds = stretches(log, opts)
        w = sg_window(dt, opts)
        valid = np.zeros(len(t), bool)
        for lo, hi in bounds:
            valid[lo + w // 2: hi - w // 2] = True
        applied = None
        for eff, p in fx.active(model):
            if eff.kind == "state":          # drive lag: the applied torques lag the logged commands
                applied = each_stretch(bounds, lambda u: first_order_lag(u, p["T"], dt), tau_raw[:, geom.wheel_tau])
        ground = tuple(log.meta.get("ground", FLAT))
        ground = tuple(float(x) for x in fx.ground(model, list(ground)))
        return cls(t, q, v_raw, tau_raw, acc_raw, dt, tuple(bounds), valid, applied, opts, ground)

    @property
    def n(self) -> int:
        return len(self.t)

    def one_window(self, rows: int | None = None) -> bool:
        """The whole grid is one window of at most `rows` rows (windows.py ``spans``)."""
        return self.n <= (rows or windows.ROWS)

    def whole(self, model: Model, geom: Geometry) -> Signals:
        """The signals of the whole grid at once (``window`` of all its rows)."""
        return window(self, model, geom, 0, self.n)

    @property
    def computed(self) -> tuple:
        """The names of the states a window computes (the smoothed streams, the inverse dynamics;
        ``tau`` apart from ``tau_logged`` only through an active drive lag)."""
        return (("v", "vdot", "tau_logged", "id") + (("tau",) if self.applied is not None else ())
                + (("acc",) if self.acc_raw is not None else ()))

    def signals(self, model, geom, v, vdot, tau, tau_logged, ID, acc, extras, lo, hi, inverse_dynamics=None) -> Signals:
        """The Signals of rows [lo, hi) from these computed arrays (`inverse_dynamics`: the model's
        kernel, when the caller has it)."""
        return Signals(t=self.t[lo:hi], dt=self.dt, q=self.q[lo:hi], v=v, vdot=vdot, tau=tau, tau_logged=tau_logged,
                       tau_raw=self.tau_raw[lo:hi], id=ID, geom=geom, gravity=np.asarray(model.gravity, dtype=float),
                       ground=self.ground, mu=float(model.contact.friction), opts=self.opts,
                       valid=self.valid[lo:hi], acc=acc, extras=extras,
                       bounds=windows.clipped(self.bounds, lo, hi),
                       inverse_dynamics=inverse_dynamics or kernel(model))


def by_window(grid: Grid, model: Model, geom: Geometry, rows: int | None = None):
    """(signals of a window, a, b, skip), each computed as it is asked for: the window's signals
    (``window``) keeping the log's rows [a, b) as its rows [skip, skip + b - a) (windows.py
    ``spans``; a grid of at most `rows` rows is one window, ``Grid.one_window``)."""
    sp = windows.spans(grid.bounds, grid.n, windows.MARGIN * sg_window(grid.dt, grid.opts), rows)
    return ((window(grid, model, geom, lo, hi), a, b, a - lo) for lo, hi, a, b in sp)


def window(grid: Grid, model: Model, geom: Geometry, lo: int, hi: int) -> Signals:
    """The signals of the grid's rows [lo, hi), their stretches' pieces each on its own."""
    bounds = windows.clipped(grid.bounds, lo, hi)
    opts, dt = grid.opts, grid.dt

    def sg(x, deriv=0):
        return each_stretch(bounds, lambda y: savgol(y, dt, opts, deriv), x)
    v_raw, tau_raw = grid.v_raw[lo:hi], grid.tau_raw[lo:hi]
    v = sg(v_raw)
    vdot = sg(v_raw, deriv=1)
    tau_logged = sg(tau_raw)
    tau = tau_logged                     # (the same array unless a drive lag makes them differ)
    if grid.applied is not None:
        tau = tau.copy()
        tau[:, geom.wheel_tau] = sg(grid.applied[lo:hi])
    q = grid.q[lo:hi]
    whole = (lo, hi) == (0, grid.n)          # (a window's kernel results: not remembered, ``fresh``)
    kern = kernel(model)
    ID = kern(q, v, vdot) if whole else kern.fresh(q, v, vdot)
    acc = None if grid.acc_raw is None else sg(grid.acc_raw[lo:hi])
    sig = grid.signals(model, geom, v, vdot, tau, tau_logged, ID, acc, {}, lo, hi, kern)
    R = sig.R
    _derived(sig, model, R, np.einsum("nji,j->ni", R, sig.gravity), whole)     # (R and g1 let go after)
    return sig


def check_layout(log: Log, model: Model) -> None:
    """The log carries the model's joints (ssmm/data/log_format.py ``layout``), else LogError
    naming both: a log read for another machine, or read without its model."""
    want = layout(model).joints
    if tuple(log.layout.joints) != want or log.q.shape[1] != model.nq or log.tau.shape[1] != len(want):
        raise LogError(f"{log.path}: the log has the joints {', '.join(log.layout.joints)}; the model {model.name} "
                       f"({model.path}) has {', '.join(want)} (read the log for this model: "
                       "ssmm/data/logs.py read_log(path, model=...))")


def _derived(sig: Signals, model: Model, R, g1, remember: bool = True):
    g, o = sig.geom, sig.opts
    q, v, vd = sig.q, sig.v, sig.vdot
    w, vl = v[:, :3], v[:, 3:6]
    pos = q[:, :3]
    nw = len(g.wheel_radius)
    # tip kinematics along the manipulator's chain, relative to F1; then the base's motion added
    kin = by_rows(lambda *a: {k: x for k, x in manipulator_kinematics(g, *a).items() if k not in ("R", "p")},
                  q, v, vd)
    tip, rho_d, rho_dd = kin["tip"], kin["tip_d"], kin["tip_dd"]
    sig.extras["joint_axis"], sig.extras["joint_origin"] = kin["axis"], kin["origin"]
    a_o = vd[:, 3:6] + np.cross(w, vl)
    alpha = vd[:, :3]
    a_tip = a_o + np.cross(alpha, tip) + np.cross(w, np.cross(w, tip)) + 2 * np.cross(w, rho_d) + rho_dd
    sig.extras["tip_F1"] = tip
    sig.extras["tip_load"] = a_tip - g1
    # clearances above the local ground: the plane of the wheel contacts (z1 = zc in F1), so
    # that they hold whatever the (possibly undeclared) ground slope
    zc = float(g.contact[:, 2].mean())
    sig.extras["tip_clearance"] = tip[:, 2] - zc
    sig.extras["corner_clearance"] = (np.full(len(q), np.inf) if not len(g.corners)
                                      else np.full(len(q), float(g.corners[:, 2].min()) - zc))
    cx, cy = [], []
    for k in range(nw):
        cw = pos + R @ g.wheel_centre[k]
        cx.append(cw[:, 0])
        cy.append(cw[:, 1])
    # each wheel's contact point above the ground: the contact law's own point and ground
    # (derive/contact.py, derive/ground.py), as the simulator sees it
    depth = wheel_depth_kernel(model) if remember else wheel_depth_kernel(model).fresh
    sig.extras["wheel_height"] = -depth(q, np.asarray(sig.ground, dtype=float))
    sig.extras["centroid_world"] = np.column_stack([np.mean(cx, axis=0), np.mean(cy, axis=0)])
    # wheel loads from the base rows: sum N = Fz, sum y N = Mx + zc Fy, sum x N = zc Fx - My, warp = 0
    ID = sig.id
    Mx, My, Fx, Fy, Fz = ID[:, 0], ID[:, 1], ID[:, 3], ID[:, 4], ID[:, 5]
    P = g.contact
    N_hat = sig.loads_of(ID[:, :6])
    sig.extras["N_hat"] = N_hat
    weight = g.total_mass * float(np.linalg.norm(model.gravity))
    loaded = (N_hat > o.min_load * weight / nw).all(axis=1)
    # a wheel lifting and landing is smeared over the smoothing window: drop the whole window
    ns = sg_window(sig.dt, o)
    loaded = ~(sig.each(lambda x: np.convolve(x, np.ones(2 * ns + 1), mode="same"), (~loaded).astype(float)) > 0)
    sig.extras["loaded"] = loaded
    # slip at the wheel contacts
    slip = np.empty((len(q), nw, 2))
    for k in range(nw):
        vc = vl + np.cross(w, P[k]) + v[:, 6 + k][:, None] * np.cross(g.wheel_axis[k], P[k] - g.wheel_centre[k])
        slip[:, k] = vc[:, :2]
    speed = np.linalg.norm(slip, axis=2)
    sig.extras["slip"] = slip
    sl = speed > o.slide_speed
    axles = np.column_stack([sl[:, g.axle == a].all(axis=1) for a in range(len(g.axle_x))])
    sig.extras["axle_sliding"] = axles
    cM, cF, weight_axle, checked = yaw_balance(g.axle_x, axles)
    sig.extras["yaw_coefficients"] = (cM, cF)
    sig.extras["lateral_weight"] = weight_axle[:, g.axle]
    sig.extras["sliding"] = checked
    sig.extras["friction_lateral"] = sig.friction_lateral_of(N_hat)
    # gripping wheels: no sideways slip, loaded, their axle not skidding, and a longitudinal force
    # (from the wheel's own row) well inside the friction cone (else the tyre spins or skids)
    fx_w = (sig.tau[:, g.wheel_tau] - ID[:, g.wheel_v]) / g.wheel_radius     # each wheel's row: its longitudinal force
    sig.extras["wheel_force"] = fx_w
    sig.extras["wheel_axle_sliding"] = axles[:, g.axle]
    grip = (np.abs(slip[..., 1]) < o.slide_speed) & (N_hat > o.grip_load * weight / nw)
    grip &= np.abs(slip[..., 0]) < 1.5 * o.slide_speed          # not spinning freely (a lifted wheel)
    grip &= np.abs(fx_w) < o.grip_share * sig.mu * np.maximum(N_hat, 0.0)
    grip &= (np.abs(w[:, 2]) < o.straight_yaw_rate)[:, None]     # driving straight: no skid steering
    grip &= ~sig.wheel_axle_sliding
    sig.extras["gripping"] = grip
    # IMU prediction from the state stream
    sig.extras["acc_pred"] = vd[:, 3:6] + np.cross(w, vl) - g1


def _extra(name):
    return property(lambda self: self.extras[name])


for _n in ("tip_F1", "tip_load", "N_hat", "slip", "sliding", "axle_sliding", "lateral_weight",
           "friction_lateral", "centroid_world",
           "gripping", "wheel_force", "wheel_axle_sliding", "joint_axis", "joint_origin",
           "acc_pred", "tip_clearance", "corner_clearance", "wheel_height", "loaded"):
    setattr(Signals, _n, _extra(_n))
