"""Identification: which effect of the library explains the residual, if any.

Method (documented in docs/identification.md, "Decision"):

1. Residual channels (ssmm/data/residual.py) on the log; the final ``holdout``
   seconds are set aside and used only for the before/after error.
2. Every candidate effect (the library minus the model's active effects; the
   IMU effects only when the log has IMU columns) supplies regressors on the
   channels it shows in.  Linear effects are exactly linear in their parameters;
   a nonlinear one (drive_lag, time_offset) is fitted alone by bounded nonlinear
   least squares and then linearized at its estimate.  Channels are weighted by a
   robust noise scale so that one fit can span several channels.
3. Forward selection over the candidates on the training part.  A candidate
   enters only if all of these hold:
   * information criterion with effective sample sizes: ΔBIC_eff =
     Σ_c n_eff,c ln(SSE_c before / SSE_c after) − k ln(n_eff) > ``bic_min``, with
     n_eff,c of the channel's residual after the fit (Geyer's initial positive
     sequence: autocorrelated residuals count for fewer independent samples);
   * the equivalent likelihood-ratio test is significant after a Bonferroni
     correction over the candidates (p < ``alpha`` / m);
   * blocked cross-validation: fitted on all but one of ``folds`` contiguous time
     blocks and scored on the held-out block, the normalised error falls by more
     than ``cv_min``;
   * the estimate lies within the effect's physical bounds (within 2σ);
   * practical significance: it explains more than ``min_explained`` of the
     residual on the channels it shows in (long logs make negligible
     imperfections statistically significant).
   The best (largest ΔBIC_eff) eligible candidate enters; selection repeats until
   none is eligible, then each chosen effect must survive removal (backward check).
4. Moving-block bootstrap of the training data (blocks of ``block`` s): the
   selection is repeated on every replicate; inclusion probability = share of
   replicates that choose the effect; selected effects need ``inclusion_min``.
   Parameter uncertainty = bootstrap standard deviation.
5. Confounding: for every selected effect, the candidates whose regressors are
   correlated with it (|r| > ``confound_r``) and which alone explain nearly as much
   (ΔBIC_eff within ``confound_bic``) make the decision "confounded"; the report
   names the manoeuvre that separates them (each effect's ``excite``).
6. Whiteness of what remains: Ljung–Box on each channel's final residual
   decimated by the smoothing window (consecutive smoothed samples are correlated
   by construction).  A channel that stays structured — p < ``white_alpha`` /
   (number of channels) and an AR(10) one-step predictor of the decimated residual
   explains more than ``structure_min`` of its variance (white noise: ~10/n) — or
   whose robust scale (MAD) stays above ``excess_max`` times the sensors' noise floor
   (floor.py), or that a library effect explains significantly with a value its other
   channels contradict (a look-alike, see 7), is
   "unexplained"; effects on it are not named, and the report describes what remains
   (spectrum peak, the signals it correlates with, the lag of the strongest
   cross-correlation) and why each library effect was rejected.
7. Channel consistency: an effect that shows in several channels must have one
   value in all of them (χ² test of the channel-wise estimates, p > ``consistency_alpha``):
   a payload explains the arm torque and the wheel loads with the same mass; a torque
   sensor's gain error explains the arm alone and is not named payload.
8. Confidence of every reported estimate: σ from the bootstrap; a systematic-bias
   check (the estimates from the log's halves and with the smoothing window halved
   and doubled); the detection limit of every candidate (the smallest magnitude the
   log would have revealed, from its standard error and the selection's thresholds).

Outcome: ``effect_found`` (physical effects), ``sensor_artifact`` (only
measurement effects, or a sensor's frame misplaced), ``confounded``, ``unexplained``,
``data_quality`` (a clipped or saturated sensor, nothing else found), ``inconclusive``
(nothing found, but effects of the library show only in channels left out),
``no_significant_effect`` (every effect of the library was observable and none is
there).  Sensor frames, limits and unobservable effects: evidence.py.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import welch
from scipy.special import chdtrc     # chi2.sf(x, k) as a plain ufunc (without scipy.stats' per-call overhead)
from scipy.stats import chi2

from derive import effects as model_effects
from derive.model import Model

from . import effects as fx
from . import evidence, offsets
from .floor import noise_floor
from .logs import Log, check_duration
from .residual import Options, channels, correlates, ljung_box, n_effective, prepare, unusable, _sg_window


@dataclass
class Settings:
    holdout: float | None = None       # s; default max(5 s, 20 % of the log)
    folds: int = 5
    block: float = 2.0                 # bootstrap block length [s]
    bootstrap: int = 200
    bic_min: float = 10.0
    alpha: float = 0.01
    cv_min: float = 0.002
    min_explained: float = 0.01        # practical significance: share of the touched channels' SSE
    inclusion_min: float = 0.7
    confound_r: float = 0.9
    confound_bic: float = 10.0
    white_alpha: float = 1e-3
    structure_min: float = 0.25
    excess_max: float = 2.0            # a channel whose final RMS exceeds this × its noise floor is unexplained
    noise_floor: bool = True           # a channel's residual is never below the sensors' floor (floor.py)
    min_fit: float = 10.0              # s of training data at least
    consistency_alpha: float = 1e-3    # channel-wise estimates of one effect must agree (χ² test)
    max_effects: int = 4               # a residual that needs more effects than this is unexplained, not a sum of them
    bias_checks: bool = True           # refit on the log's halves and with the smoothing window ×½, ×2
    seed: int = 0
    candidates: tuple | None = None    # effect ids (default: the whole library)
    residual: Options = field(default_factory=Options)

    def holdout_for(self, duration: float) -> float:
        return self.holdout if self.holdout is not None else max(5.0, 0.2 * duration)


@dataclass
class Column:
    effect: str
    param: str
    x: dict            # channel -> (N,) regressor column (weighted later)


@dataclass
class Cand:
    effect: fx.Identified
    const: dict
    cols: list                 # indices into the design's columns
    theta_lin: np.ndarray | None = None   # nonlinear: linearization point
    offset: dict = field(default_factory=dict)   # nonlinear: channel -> c(θ̂) - J θ̂
    excited: bool = True
    note: str = ""


class Design:
    """Weighted regressors and residuals per channel, with per-block sufficient statistics."""

    def __init__(self, sig, chans: dict, train: np.ndarray, test: np.ndarray, st: Settings,
                 floor: dict | None = None, model: Model | None = None):
        self.sig, self.chans, self.st, self.model = sig, chans, st, model
        self.names = list(chans)
        self.train, self.test = train, test
        self.scale = {}
        self.floor = {c: float((floor or {}).get(c, 0.0)) for c in chans}     # channel units
        for c, ch in chans.items():
            r = ch.values[ch.mask & train]
            s = 1.4826 * np.median(np.abs(r - np.median(r))) if len(r) else 1.0
            s = s if s > 0 else (np.std(r) if len(r) and np.std(r) > 0 else 1.0)
            # weights never finer than the sensors resolve (a round-off residual is no signal)
            self.scale[c] = max(s, self.floor[c])
        # floor per sample in the weighted units of the design
        self.floor_w2 = np.array([(self.floor[c] / self.scale[c]) ** 2 for c in self.names])
        self.columns: list[Column] = []
        self.cands: dict[str, Cand] = {}
        self.neff_cache: dict = {}       # (effects, θ, channel) -> n_eff / n of that residual
        self.stats_cache: dict = {}      # block weights -> Totals

    # --- columns ----------------------------------------------------------------------------
    def add(self, eff: fx.Identified, const: dict, key: str | None = None):
        """The candidate `eff` with its constants (and options: a joint); ``key`` names it
        (default the effect's id; ``candidates``: one per manipulator joint)."""
        sig = self.sig
        key = key or eff.id
        if eff.linear:
            regs = eff.regressors(sig, const)
            cols = []
            for k, p in enumerate(eff.params):
                x = {c: X[:, k] for c, (X, _) in regs.items() if c in self.chans}
                cols.append(self._column(key, p.name, x))
            cand = Cand(eff, const, cols)
        else:
            theta, note = self._fit_nonlinear(eff, const)
            base = eff.contribution(sig, theta, const)
            cols, offset = [], {}
            for k, p in enumerate(eff.params):
                h = max(1e-4 * (p.hi - p.lo), 1e-6)
                tp = np.array(theta, float)
                tp[k] = min(tp[k] + h, p.hi) if tp[k] + h <= p.hi else tp[k] - h
                d = tp[k] - theta[k]
                pert = eff.contribution(sig, tp, const)
                cols.append(self._column(key, p.name, {c: (pert[c] - base[c]) / d for c in base if c in self.chans}))
            cand = Cand(eff, const, cols, theta_lin=np.array(theta, float), note=note)
            # contribution(θ) ≈ base + J (θ - θ̂): offset = base - J θ̂
            for c in base:
                if c in self.chans:
                    J = np.column_stack([self.columns[i].x[c] for i in cols])
                    cand.offset[c] = base[c] - J @ cand.theta_lin
        # excited: some regressor non-zero on the training samples of the channels it is fitted on
        en = 0.0
        for i in cand.cols:
            for c, x in self.columns[i].x.items():
                if not eff.fits_on(c):
                    continue
                m = self.chans[c].mask & self.train
                en += float(np.sum((x[m] / self.scale[c]) ** 2))
        if not np.isfinite(en) or en <= 1e-12:
            cand.excited = False
            cand.note = "not excited by this log"
        self.cands[key] = cand

    def _column(self, eid, pname, x):
        self.columns.append(Column(eid, pname, {c: np.nan_to_num(np.asarray(v, float)) for c, v in x.items()}))
        return len(self.columns) - 1

    def _fit_nonlinear(self, eff, const):
        """Bounded nonlinear least squares of the effect alone on the training samples."""
        sig = self.sig
        lo = np.array([p.lo for p in eff.params])
        hi = np.array([p.hi for p in eff.params])

        def res(theta):
            out = []
            for c, y in eff.contribution(sig, theta, const).items():
                if c not in self.chans or not eff.fits_on(c):
                    continue
                m = self.chans[c].mask & self.train
                out.append((self.chans[c].values[m] - y[m]) / self.scale[c])
            return np.concatenate(out) if out else np.zeros(1)
        best = None
        # a coarse scan first (the cost can be multimodal in a delay), then refine; an effect
        # with its own estimator (a cross-correlation lag) starts there instead
        grids = [np.linspace(l, h, 41) for l, h in zip(lo, hi)]
        if hasattr(eff, "initial"):
            best = np.array(eff.initial(sig, self.chans), float)
        elif len(grids) == 1:
            g = grids[0]
            if g[0] < 0 < g[-1]:
                g = np.unique(np.concatenate([g, np.linspace(-0.1 * (h := g[-1]), 0.1 * h, 21)]))
            else:
                g = np.unique(np.concatenate([g, g[0] + (g[-1] - g[0]) * np.geomspace(1e-4, 0.1, 20)]))
            costs = [float(np.sum(res([t]) ** 2)) for t in g]
            k = int(np.argmin(costs))
            best = np.array([g[k]])
        else:
            best = np.array(eff.theta0, float)
        try:
            sol = least_squares(res, np.clip(best, lo, hi), bounds=(lo, hi), x_scale="jac", max_nfev=60)
            theta = sol.x
        except Exception:
            theta = best
        return theta, ""

    # --- sufficient statistics -----------------------------------------------------------------
    def finalize(self):
        """Per small time block and channel: XᵀX, Xᵀy, yᵀy, n (weighted, training samples)."""
        sig, st = self.sig, self.st
        t = sig.t
        P = len(self.columns)
        nblk_len = max(int(round(st.block / sig.dt)), 1)
        tr = np.flatnonzero(self.train)
        # blocks over the training samples in time order
        self.block_id = np.full(len(t), -1)
        self.block_id[tr] = np.arange(len(tr)) // nblk_len
        self.nblocks = int(self.block_id.max()) + 1 if len(tr) else 0
        C = len(self.names)
        self.XtX = np.zeros((self.nblocks, C, P, P))
        self.Xty = np.zeros((self.nblocks, C, P))
        self.yty = np.zeros((self.nblocks, C))
        self.cnt = np.zeros((self.nblocks, C))
        self.Y, self.X, self.M = {}, {}, {}
        for ci, c in enumerate(self.names):
            ch = self.chans[c]
            y = ch.values / self.scale[c]
            # only the columns this channel has (the others are zero in it): stored alone
            J = np.array([j for j, col in enumerate(self.columns) if c in col.x], int)
            X = Regressors(P, J, [self.columns[j].x[c] / self.scale[c] for j in J], len(t))
            for j in J:          # (each column's series of this channel now lives in X alone)
                self.columns[j].x[c] = None
            # nonlinear offsets move to the left-hand side only when that effect is in the model:
            # handled in fit(); here plain y
            self.Y[c], self.X[c], self.M[c] = y, X, ch.mask
            m = ch.mask & self.train
            Xm, ym = np.asfortranarray(X.data[m]), y[m]        # (the layout X[m][:, J] had: the same sums)
            for k, lo, hi in _blocks(self.block_id[m]):
                Xb, yb = Xm[lo:hi], ym[lo:hi]
                self.XtX[k, ci][np.ix_(J, J)] = Xb.T @ Xb
                self.Xty[k, ci, J] = yb @ Xb
                self.yty[k, ci] = yb @ yb
                self.cnt[k, ci] = hi - lo
        # R[c, j] = 1 where column j's effect is fitted on channel c (Effect.fit_channels): the
        # normal equations keep only those rows, A θ = b with A = Σ_c diag(R_c) XᵀX_c
        self.R = np.zeros((C, P))
        for j, col in enumerate(self.columns):
            eff = self.cands[col.effect].effect
            for ci, c in enumerate(self.names):
                self.R[ci, j] = float(c in col.x and eff.fits_on(c))
        # offsets of nonlinear candidates (weighted), as pseudo-columns: y_eff = y - offset
        self.off = {}
        for eid, cand in self.cands.items():
            if cand.offset:
                o = {c: v / self.scale[c] for c, v in cand.offset.items()}
                self.off[eid] = o
                cand.offset = dict.fromkeys(cand.offset)       # (held weighted, in off, alone)
        # cross terms of the offsets with X and y per block (for exact subset SSEs)
        self.off_stats = {}
        for eid, o in self.off.items():
            oX = np.zeros((self.nblocks, C, P))
            oy = np.zeros((self.nblocks, C))
            oo = np.zeros((self.nblocks, C))
            for ci, c in enumerate(self.names):
                if c not in o:
                    continue
                m = self.M[c] & self.train
                b = self.block_id[m]
                om = o[c][m]
                X = self.X[c]
                part = np.zeros((self.nblocks, len(X.J)))
                _block_sum(part, b, X.data[m] * om[:, None])
                oX[:, ci, X.J] = part
                _block_sum(oy[:, ci], b, self.Y[c][m] * om)
                _block_sum(oo[:, ci], b, om * om)
            self.off_stats[eid] = (oX, oy, oo)
        # (the columns' and offsets' series were dropped as they went into X and off: the channels
        # each column has are kept as keys, the series held once)

    def cols_of(self, S):
        return [j for e in S for j in self.cands[e].cols]

    def stats_for(self, w):
        """Block-weighted totals (w: (nblocks,) multiplicities) -> per channel arrays."""
        key = np.asarray(w, float).tobytes()          # the folds' weights recur in every CV
        if key not in self.stats_cache:
            if len(self.stats_cache) > 64:
                self.stats_cache.clear()
            XtX = np.einsum("b,bcij->cij", w, self.XtX)
            Xty = np.einsum("b,bci->ci", w, self.Xty)
            off = {e: (np.einsum("b,bci->ci", w, oX), w @ oy, w @ oo) for e, (oX, oy, oo) in self.off_stats.items()}
            self.stats_cache[key] = Totals((XtX, Xty, w @ self.yty, w @ self.cnt, off))
        return self.stats_cache[key]

    def stats_many(self, W):
        """stats_for of every row of W (replicates, nblocks) in one matrix product each."""
        nb, B = self.nblocks, len(W)

        def prod(a):
            return (W @ a.reshape(nb, -1)).reshape((B,) + a.shape[1:])
        XtX, Xty, yty, cnt = prod(self.XtX), prod(self.Xty), W @ self.yty, W @ self.cnt
        off = {e: (prod(oX), W @ oy, W @ oo) for e, (oX, oy, oo) in self.off_stats.items()}
        batch = Batch((XtX, Xty, yty, cnt, off))
        out = []
        for r in range(B):
            tot = Totals((XtX[r], Xty[r], yty[r], cnt[r], {e: (a[r], b[r], c[r]) for e, (a, b, c) in off.items()}))
            tot.batch, tot.row = batch, r
            out.append(tot)
        return out

    def solve_many(self, S, batch):
        """solve(S, ·) of every replicate of a Batch at once: θ (B, k) and SSE (B, C); None when
        a normal matrix is singular (the caller solves one by one then)."""
        XtX, Xty, yty, cnt, off = batch
        J = self.cols_of(S)
        if not J:
            return np.zeros((len(yty), 0)), self.floored(yty.copy(), cnt)
        A = batch.summed(self.R)[:, J][:, :, J]
        b = Xty[:, :, J].copy()
        yy = yty.copy()
        for e in S:
            if e in off:
                oX, oy, oo = off[e]
                b = b - oX[:, :, J]
                yy = yy - 2 * oy + oo
        bt = (self.R[None, :, J] * b).sum(axis=1)
        if len(J) == 1:                              # (as solve: the division the LU solve computes)
            if not np.all(A[:, 0, 0] * (1 + 1e-12) != 0):
                return None
            theta = bt / (A[:, 0, 0] + 1e-12 * A[:, 0, 0])[:, None]
        else:
            reg = 1e-12 * np.trace(A, axis1=1, axis2=2) / len(J)
            try:
                theta = np.linalg.solve(A + reg[:, None, None] * np.eye(len(J)), bt[..., None])[..., 0]
            except np.linalg.LinAlgError:
                return None
        th = np.zeros((len(yty), XtX.shape[-1]))
        th[:, J] = theta
        quad = np.einsum("bckp,bp,bk->bc", XtX[:, :, J, :], th, theta)
        sse = yy - 2 * np.einsum("bck,bk->bc", b, theta) + quad
        return theta, self.floored(sse, cnt)

    def solve(self, S, tot):
        """θ (in the design's columns of S) and per-channel SSE for the effects S."""
        XtX, _, yty, _, _ = tot
        J = self.cols_of(S)
        if not J:
            return np.zeros(0), self.floored(yty.copy(), tot[3])
        A = tot.summed(self.R)[np.ix_(J, J)]
        b, yy = _offset_corrected(tot, S, J)
        bt = (self.R[:, J] * b).sum(axis=0)
        if len(J) == 1 and A[0, 0] * (1 + 1e-12) != 0:      # (what the LU solve computes, without its overhead)
            theta = bt / (A[0] + 1e-12 * A[0, 0])
        else:
            try:
                theta = np.linalg.solve(A + 1e-12 * np.trace(A) / max(len(J), 1) * np.eye(len(J)), bt)
            except np.linalg.LinAlgError:
                theta = np.linalg.lstsq(A, bt, rcond=None)[0]
        sse = yy - 2 * (b @ theta) + _quadratic(XtX, J, theta)
        return theta, self.floored(sse, tot[3])

    def floored(self, sse, cnt):
        """SSE per channel, never below what the sensors' noise floor gives for cnt samples."""
        return np.maximum(sse, np.maximum(self.floor_w2 * cnt, 1e-300))

    def standard_errors(self, S, tot, ratio, sse=None):
        """Least-squares standard errors, inflated for the effective sample size (``sse``:
        the per-channel SSE of S when the caller has it)."""
        XtX, Xty, yty, cnt, off = tot
        J = self.cols_of(S)
        if not J:
            return np.zeros(0)
        if sse is None:
            _, sse = self.solve(S, tot)
        n = float(np.sum(cnt))
        ne = float(np.sum(cnt * np.asarray(ratio)))
        s2 = float(np.sum(sse)) / max(n - len(J), 1.0)
        try:
            # the estimating equations' sandwich A⁻¹ B A⁻ᵀ, B = Σ_c R_c R_cᵀ ∘ XᵀX_c (= A when every
            # channel is fitted)
            Ai = np.linalg.inv(tot.summed(self.R)[np.ix_(J, J)])
            R = self.R[:, J]
            B = np.einsum("ci,cj,cij->ij", R, R, XtX[:, J][:, :, J])
            cov = Ai @ B @ Ai.T * s2 * n / max(ne, 1.0)
            return np.sqrt(np.maximum(np.diag(cov), 0.0))
        except np.linalg.LinAlgError:
            return np.full(len(J), np.inf)

    def residual(self, S, theta, c, mask=None):
        """Weighted residual series of channel c for effects S with parameters theta."""
        J = self.cols_of(S)
        y = self.Y[c].copy()
        for e in S:
            if e in self.off and c in self.off[e]:
                y = y - self.off[e][c]
        if J:
            y = y - self.X[c][:, J] @ theta
        return y if mask is None else y[mask]

    def params(self, S, theta):
        """{effect: θ in the effect's own parameter order}."""
        out, k = {}, 0
        for e in S:
            n = len(self.cands[e].cols)
            out[e] = theta[k:k + n]
            k += n
        return out


class Regressors:
    """One channel's weighted regressor columns (N, P), of which only the columns J are stored
    (the others are zero in the channel); ``X[:, cols]`` is the dense (N, len(cols)) array."""

    def __init__(self, P: int, J, cols: list, n: int):
        self.shape, self.J = (n, P), np.asarray(J, int)
        self.data = np.column_stack(cols) if cols else np.zeros((n, 0))
        self.where = {int(j): k for k, j in enumerate(self.J)}

    def __getitem__(self, key):
        rows, cols = key
        if not (isinstance(rows, slice) and rows == slice(None)):
            raise IndexError("Regressors: index all rows, X[:, cols]")
        out = np.zeros((self.shape[0], len(cols)), order="F")     # the layout of X_dense[:, cols]
        for i, j in enumerate(cols):
            if int(j) in self.where:
                out[:, i] = self.data[:, self.where[int(j)]]
        return out


class Batch(tuple):
    """(XtX, Xty, yty, cnt, off) of many replicates (a leading axis), ``summed(R)`` as Totals'."""

    def summed(self, R):
        if not hasattr(self, "_A"):
            self._A = np.einsum("cp,bcpq->bpq", R, self[0])
        return self._A


class Totals(tuple):
    """(XtX, Xty, yty, cnt, off) of block-weighted training data, per channel; ``summed(R)``:
    XtX summed over the channels, each column's rows only where it is fitted (the design's R,
    Design.finalize): the normal matrix of every joint fit, computed once."""

    def summed(self, R):
        if not hasattr(self, "_A"):
            self._A = np.einsum("cp,cpq->pq", R, self[0])
        return self._A


def _quadratic(XtX, J, theta):
    """Per channel θᵀ XtX_c[J, J] θ (XtX: (C, P, P))."""
    th = np.zeros(XtX.shape[-1])
    th[J] = theta
    return (XtX[:, J, :] @ th) @ theta


def _blocks(b):
    """(block, first, end) of each run of the sorted block ids b (blocks are contiguous in time)."""
    if not len(b):
        return []
    blocks, starts = np.unique(b, return_index=True)
    return zip(blocks, starts, np.append(starts[1:], len(b)))


def _block_sum(out, b, x):
    """out[k] += Σ x[i] over the samples i of block k; b (block of each sample) is sorted
    (blocks are contiguous in time), so one reduceat replaces a scatter-add."""
    if not len(b):
        return
    blocks, starts = np.unique(b, return_index=True)
    out[blocks] += np.add.reduceat(x, starts, axis=0)


def _train_test(sig, st: Settings):
    """(train, test, holdout): the held-out window is the last `holdout` seconds recorded (gaps
    closed, Signals.t_recorded); filter edges (not valid) are in neither."""
    t = sig.t_recorded
    hold = st.holdout_for(t[-1] - t[0])
    test = t > t[-1] - hold
    return ~test & sig.valid, test & sig.valid, hold


def identify(log: Log, model: Model, st: Settings | None = None) -> dict:
    st = st or Settings()
    hold = st.holdout_for(log.duration)
    check_duration(log, hold, st.min_fit)
    checks = evidence.sensor_checks(log, model)        # sensor frames and limits first (evidence.py)
    ids = st.candidates or tuple(fx.EFFECTS)
    D, sig = design(log, model, st, st.residual, ids, checks)

    def floor_with(S, theta):
        """The sensors' floor of each channel for the model with the effects S at theta: what
        is left after them is judged against the machine they describe (a 600 kg payload
        carries the joint-acceleration noise into the arm torque through its inertia)."""
        m = _model_with(D, model, S, theta)
        if m is None or not st.noise_floor:
            return {}
        declared = float(log.meta.get("payload", 0.0) or 0.0)
        return noise_floor(log, m, st.residual, declared, channels(prepare(log, m, st.residual), m, declared))

    def offsets_with(S, flagged, factor):
        """{channel: the residual's mean after the effects S refitted with the smoothing window
        × factor} for the channels `flagged` (offsets.stable: a pipeline bias moves with it)."""
        opts = dataclasses.replace(st.residual, window=st.residual.window * factor)
        try:
            Dw, _ = design(log, model, dataclasses.replace(st, noise_floor=False), opts, S, checks)
        except Exception:          # a window too long/short for this log: no check
            return {}
        if not all(e in Dw.cands for e in S):
            return {}
        th = Dw.solve(S, Dw.stats_for(np.ones(Dw.nblocks)))[0] if S else np.zeros(0)
        return {c: float(np.mean(Dw.residual(S, th, c, Dw.M[c] & (Dw.train | Dw.test)))) * Dw.scale[c]
                for c in flagged if c in Dw.names and (Dw.M[c] & (Dw.train | Dw.test)).any()}
    result = _decide(D, sig, model, st, hold, floor_with, offsets_with)
    result["_checks"] = checks
    if st.bias_checks and result["_S"]:
        _window_checks(log, model, st, result)
    result["notices"] = list(log.left_out)       # the samples left out: gaps, spikes (logs.py)
    left = {c: why for c, why in {**result["left_out"], **checks["drop"]}.items()
            if log.acc is not None or not c.startswith("imu_")}      # no IMU logged: no IMU to be wrong
    unseen = evidence.unobservable(model, sig.geom.joints, candidates(model, sig.geom.joints, ids), set(D.chans), left)
    evidence.conclude(result, checks, unseen)
    return result


def design(log: Log, model: Model, st: Settings, opts: Options, ids, checks=None) -> tuple[Design, object]:
    """The weighted design of the candidate effects `ids` (less the model's own) on the log;
    ``checks`` (evidence.sensor_checks): the channels and samples they leave out."""
    sig = prepare(log, model, opts)
    declared = float(log.meta.get("payload", 0.0) or 0.0)
    chans = evidence.apply_checks(checks, log, sig, channels(sig, model, declared))
    train, test, _ = _train_test(sig, st)
    floor = noise_floor(log, model, opts, declared, chans) if st.noise_floor else {}
    D = Design(sig, chans, train, test, st, floor, model)
    for key, eff, const in candidates(model, sig.geom.joints, ids):
        if eff.id in model.effects or not any(c in chans for c in eff.channels_on(sig.geom.joints, const)):
            continue
        D.add(eff, const, key)
    sig.forget()                 # the fits' remembered lags and spectra: not needed again
    D.finalize()
    return D, sig


def candidates(model: Model, joints, ids):
    """[(key, effect, constants)] of the library effects `ids` that apply to the model: an effect in
    one joint (derive/effects/base.py JointEffect) once per manipulator joint, keyed by its id in
    the first (the CAT's arm) and ``<id>@<joint>`` in the others (``joint`` among its constants).
    A key of `ids` may itself name a joint (``<id>@<joint>``: the selected effects' refits)."""
    out = []
    for k in ids:
        eid, _, only = k.partition("@")
        eff = fx.EFFECTS[eid].for_model(model)
        if not eff.applies(model):
            continue
        const = {c.name: c.default for c in eff.constants}
        if "joint" not in eff.options:
            out.append((eid, eff, const))
            continue
        for i, j in enumerate(joints):
            key = eid if i == 0 else f"{eid}@{j}"
            if not only or only == j:
                out.append((key, eff, const if i == 0 else {**const, "joint": j}))
    return out


def effect_id(key: str) -> str:
    """The library id of a candidate's key (``<id>`` or ``<id>@<joint>``)."""
    return key.partition("@")[0]


def _window_checks(log, model, st: Settings, result: dict):
    """Systematic-bias check of every reported estimate: the selected effects refitted with
    the smoothing window halved and doubled (a bias of the derivative estimate shows as
    a drift), next to the estimates from the log's two halves; ``systematic`` is the
    largest deviation of these from the estimate, per parameter."""
    S = result["_S"]
    w0 = st.residual.window
    runs = {}
    for name, f in (("window_halved", 0.5), ("window_doubled", 2.0)):
        D = None             # (the last window's design and signals freed before the next is built)
        opts = dataclasses.replace(st.residual, window=w0 * f)
        try:       # (the floor only bounds the SSE from below: not needed for the estimates)
            D = design(log, model, dataclasses.replace(st, noise_floor=False), opts, S, result.get("_checks"))[0]
        except Exception:          # a window too long/short for this log: no check
            continue
        if not all(e in D.cands for e in S):
            continue
        th = D.solve(S, D.stats_for(np.ones(D.nblocks)))[0]
        runs[name] = {e: _model_values(D, D.cands[e], v) for e, v in D.params(S, th).items()}
    for x in result["effects"] + result["withheld"]:
        for name, vals in runs.items():
            if x["id"] in vals:
                x[name] = vals[x["id"]]
        alt = [x[n] for n in ("window_halved", "window_doubled") if n in x] + x.get("halves", [])
        x["systematic"] = {k: float(max(abs(a[k] - v) for a in alt)) if alt else float("nan")
                           for k, v in x["parameters"].items()}


# --- the decision ----------------------------------------------------------------------------
def _neff_ratio(D: Design, S, theta, only=None, base=None):
    """channel -> n_eff / n of the residual with effects S; with ``only`` (channel names)
    just those are recomputed and the rest taken from ``base``."""
    out = dict(base or {})
    key = (tuple(S), np.asarray(theta, float).tobytes())       # the same fit recurs along the selection
    for c in (only if only is not None else D.names):
        if (key, c) not in D.neff_cache:
            m = D.M[c] & D.train
            r = D.residual(S, theta, c, m)
            D.neff_cache[key, c] = n_effective(r) / max(len(r), 1) if len(r) > 3 else 1.0
        out[c] = D.neff_cache[key, c]
    return out


def _dbic(sse0, sse1, cnt, ratio, k, touched):
    """ΔBIC_eff of adding k parameters touching channels `touched` (indices)."""
    ne = np.array([cnt[i] * ratio[i] for i in range(len(cnt))])
    gain = float(np.sum([ne[i] * math.log(sse0[i] / sse1[i]) for i in touched if cnt[i] > 0]))
    n_tot = max(float(sum(ne[i] for i in touched)), 2.0)
    return gain - k * math.log(n_tot), gain


def _touched(D: Design, e):
    cs = set()
    for j in D.cands[e].cols:
        cs |= set(D.columns[j].x)
    return [i for i, c in enumerate(D.names) if c in cs]


class _Selector:
    def __init__(self, D: Design, st: Settings):
        self.D, self.st = D, st
        self.pool = [e for e, c in D.cands.items() if c.excited]
        self.m = max(len(self.pool), 1)
        self._base = (None, None, None)     # (S, totals, fit of S): shared by a step's candidates
        self._quick = {}                    # bootstrap batches: (batch, ratio, S, e) -> (ΔBIC_eff, θ) per replicate

    def quick(self, S, e, tot, ratio):
        """(ΔBIC_eff, θ) of adding e to S on a bootstrap replicate, computed for the replicate's
        whole batch at once and remembered (the replicates' selections ask the same questions)."""
        batch = getattr(tot, "batch", None)
        if batch is None:
            return None
        key = (id(batch), id(ratio), tuple(S), e)
        if key not in self._quick:
            if len(self._quick) > 512:
                self._quick.clear()
            D = self.D
            f0, f1 = D.solve_many(S, batch), D.solve_many(S + [e], batch)
            if f0 is None or f1 is None:
                self._quick[key] = None
            else:
                idx = _touched(D, e)
                rv = np.array([ratio[c] for c in D.names])
                cnt = batch[3][:, idx]
                ne = cnt * rv[idx]
                with np.errstate(divide="ignore", invalid="ignore"):
                    terms = np.where(cnt > 0, ne * np.log(f0[1][:, idx] / f1[1][:, idx]), 0.0)
                n_tot = np.maximum(ne.sum(axis=1), 2.0)
                dbic = terms.sum(axis=1) - len(D.cands[e].cols) * np.log(n_tot)
                self._quick[key] = (dbic, f1[0], batch, ratio)      # (holding them: their ids stay theirs)
        q = self._quick[key]
        return None if q is None else (float(q[0][tot.row]), q[1][tot.row])

    def evaluate(self, S, e, tot, ratio, folds=None):
        D = self.D
        if folds is None:
            q = self.quick(S, e, tot, ratio)
            if q is not None and not q[0] > self.st.bic_min:
                return {"dbic": q[0], "theta": q[1]}     # ineligible on its first test (see eligible)
        base_S, base_tot, base_fit = self._base     # the fit without e: the same for every e of a step
        if base_tot is not tot or base_S != tuple(S):        # (holding tot: its id cannot be reused)
            self._base = (tuple(S), tot, D.solve(S, tot))
        th0, sse0 = self._base[2]
        S1 = S + [e]
        th1, sse1 = D.solve(S1, tot)
        k = len(D.cands[e].cols)
        idx = _touched(D, e)
        cnt = tot[3]
        if folds is not None:
            # the full-data selection: effective sample sizes of the residual with e added (a large
            # slow residual before, e.g. an undeclared slope, counts for few samples; what is left
            # after e is what the information criterion must weigh)
            ratio = _neff_ratio(D, S1, th1, only=[D.names[i] for i in idx], base=ratio)
        dbic, lr = _dbic(sse0, sse1, cnt, [ratio[c] for c in D.names], k, idx)
        if folds is None and not dbic > self.st.bic_min:
            return {"dbic": dbic, "theta": th1}     # ineligible on its first test (see eligible)
        p = float(chdtrc(k, max(lr, 0.0)))
        se = D.standard_errors(S1, tot, [ratio[c] for c in D.names], sse=sse1)
        expl = float(1 - np.sum(sse1[idx]) / max(np.sum(sse0[idx]), 1e-300))
        out = {"dbic": dbic, "p": p, "theta": th1, "sse0": sse0, "sse1": sse1, "se": se,
               "bounds": self.in_bounds(S1, th1, se), "explained": expl}
        if folds is not None:        # the full-data selection (the bootstrap replicates only count inclusion)
            out["consistency"] = channel_consistency(D, S, e, tot, ratio)
        if folds is not None:
            out["cv"] = self.cv(S, S1, folds, idx)
        return out

    def cv(self, S0, S1, folds, idx):
        """Relative reduction of the blocked-CV error (normalised, on the channels idx the
        new effect shows in) from S0 to S1."""
        D = self.D
        err = {}
        for S in (S0, S1):
            tot_err = 0.0
            for f in folds:
                th, _ = D.solve(S, D.stats_for(1.0 - f))
                _, sse_held = D.solve_fixed(S, th, D.stats_for(f))
                tot_err += float(np.sum(sse_held[idx]))
            err[len(S)] = tot_err
        e0, e1 = err[len(S0)], err[len(S1)]
        return (e0 - e1) / e0 if e0 > 0 else 0.0

    def eligible(self, ev, e, check_cv=True):
        st = self.st
        # (the ΔBIC test first: evaluate leaves out the other fields when it fails)
        ok = (ev["dbic"] > st.bic_min and ev["p"] < st.alpha / self.m and ev["bounds"]
              and not self.negligible(e, ev)
              and ev["explained"] > st.min_explained
              and ev.get("consistency", {"p": 1.0})["p"] > st.consistency_alpha)
        if check_cv:
            ok = ok and ev.get("cv", 1.0) > st.cv_min
        return ok

    def forward(self, tot, ratio, folds=None):
        """Stepwise selection: add the best eligible effect, then drop any member that is no
        longer eligible given the others.  A dropped effect is not offered again, so every
        step either grows S for good or retires a candidate: at most 2 x pool steps (without
        it an effect the forward test admits and the backward test rejects, e.g. through its
        re-estimated effective sample size, was added and removed for ever)."""
        S, trace, dropped = [], [], set()
        for _ in range(2 * len(self.pool) + 1):
            best = None
            for e in self.pool:
                if e in S or e in dropped:
                    continue
                ev = self.evaluate(S, e, tot, ratio, folds)
                if self.eligible(ev, e, folds is not None) and (best is None or ev["dbic"] > best[1]["dbic"]):
                    best = (e, ev)
            if best is None:
                break
            S.append(best[0])
            trace.append(best)
            # backward check
            for e in list(S):
                if len(S) > 1:
                    rest = [x for x in S if x != e]
                    ev = self.evaluate(rest, e, tot, ratio, None)
                    if not self.eligible(ev, e, False):
                        S.remove(e)
                        dropped.add(e)
            if len(S) >= min(len(self.pool), self.st.max_effects):
                break
        return S, trace

    def negligible(self, e, ev) -> bool:
        """The estimate below what the log can resolve at all (a time offset under half a
        sample): not an effect, however significant statistically."""
        cand = self.D.cands[e]
        k = len(cand.cols)
        return cand.effect.negligible(_model_values(self.D, cand, ev["theta"][-k:]), self.D.sig)

    def in_bounds(self, S, theta, se=None):
        """Every estimate within its physical bounds (to within 2 standard errors)."""
        D = self.D
        vals = D.params(S, theta)
        ses = D.params(S, se) if se is not None else {}
        for e, th in vals.items():
            cand = D.cands[e]
            v = _model_values(D, cand, th)
            for k, p in enumerate(cand.effect.params):
                s = float(ses[e][k]) if e in ses and np.isfinite(ses[e][k]) else 0.0
                x = v[p.name]
                if x + 2 * s < p.lo or x - 2 * s > p.hi:
                    return False
        return True


def channel_consistency(D: Design, S, e, tot, ratio) -> dict:
    """Do the channels effect e shows in agree on its parameters?  A real effect has one
    value everywhere (a payload's mass is the same in the arm torque and in the wheel
    loads); a look-alike explains one channel with a value the others contradict.  Each
    channel with information on e is fitted alone (the effects S and e); the estimates
    are compared pairwise with a χ² test on their difference (covariances from the
    channel's own residual, inflated for its effective sample size).
    Returns {"p": smallest pairwise p-value (1 when fewer than two channels inform e),
    "per_channel": {channel: estimate}}."""
    XtX, _, _, cnt, _ = tot
    S1 = S + [e]
    J = D.cols_of(S1)
    ke = len(D.cands[e].cols)
    b_all, yy_all = _offset_corrected(tot, S1, J)
    fits = {}
    for ci in _touched(D, e):
        c = D.names[ci]
        if not D.cands[e].effect.fits_on(c):
            continue                   # a channel that only carries e's prediction
        A = XtX[ci][np.ix_(J, J)]
        n = cnt[ci]
        if n <= len(J) + 10:
            continue
        # only the parameters this channel determines: e's block must be well conditioned
        Ae = A[-ke:, -ke:]
        if not np.all(np.isfinite(Ae)) or np.linalg.matrix_rank(A, tol=1e-9 * max(np.trace(A), 1e-300)) < len(J):
            continue
        try:
            th = np.linalg.solve(A, b_all[ci])
            sse = yy_all[ci] - 2 * b_all[ci] @ th + th @ A @ th
            sse = max(sse, float(D.floor_w2[ci] * n), 1e-300)
            cov = np.linalg.inv(A) * sse / (n - len(J)) / max(ratio[c] if isinstance(ratio, dict) else ratio[ci], 1e-6)
        except np.linalg.LinAlgError:
            continue
        fits[c] = (th[-ke:], cov[-ke:, -ke:])
    pmin = 1.0
    names = list(fits)
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            (a, Ca), (b, Cb) = fits[names[i]], fits[names[j]]
            d = a - b
            try:
                q = float(d @ np.linalg.solve(Ca + Cb, d))
            except np.linalg.LinAlgError:
                continue
            pmin = min(pmin, float(chdtrc(ke, q)))
    return {"p": pmin, "per_channel": {c: [float(x) for x in th] for c, (th, _) in fits.items()}}


def remaining_structure(D: Design, sig, S, theta, c) -> dict:
    """What is left in channel c after the effects S: the spectrum's peak (Welch, of the
    residual), the signals it correlates with most, and the lag of the strongest
    cross-correlation (a delayed or advanced copy of a signal)."""
    m = D.M[c] & (D.train | D.test)
    r = D.residual(S, theta, c) * D.scale[c]
    out = {"channel": c}
    if m.sum() > 64:
        f, P = welch(r[m] - r[m].mean(), fs=1.0 / sig.dt, nperseg=min(4096, int(m.sum())))
        k = int(np.argmax(P[1:])) + 1
        out["spectrum_peak_hz"] = float(f[k])
        out["spectrum_peak_share"] = float(P[k] / max(P[1:].sum(), 1e-300))
    best = {}
    lag_best = {"signal": None, "lag_s": 0.0, "r": 0.0}
    maxlag = int(round(2.0 / sig.dt))
    for name, x in correlates(sig).items():
        xs = x[m]
        if np.std(xs) == 0 or np.std(r[m]) == 0:
            continue
        best[name] = float(np.corrcoef(r[m], xs)[0, 1])
        xm = np.where(m, x - xs.mean(), 0.0)
        lags, vals = fx.base.cross_correlation(np.where(m, r - r[m].mean(), 0.0), xm, maxlag)
        k = int(np.argmax(np.abs(vals)))
        if abs(vals[k]) > abs(lag_best["r"]):
            lag_best = {"signal": name, "lag_s": float(lags[k] * sig.dt), "r": float(vals[k])}
    out["correlates"] = dict(sorted(best.items(), key=lambda kv: -abs(kv[1]))[:4])
    out["best_lag"] = lag_best
    return out


def detection_limit(D: Design, sel, cand: Cand, ev: dict, tot, ratio) -> dict:
    """The smallest magnitude of each parameter (a change from the model's value for
    friction and wheel radii) that this log would have revealed: the thresholds of the
    selection turned into parameter units.  For a parameter with standard error σ the
    likelihood-ratio statistic of an estimate θ is about (θ/σ)², the share of its
    channels it explains about (θ/σ)² / n_eff; the limit is the θ at which both
    pass: σ √max(ΔBIC threshold + k ln n_eff, χ²-quantile, min_explained n_eff), and
    never below the effect's resolution (half a sample for a time offset)."""
    st = sel.st
    k = len(cand.cols)
    idx = _touched(D, next(e for e, c in D.cands.items() if c is cand))
    cnt = tot[3]
    ne = max(float(sum(cnt[i] * ratio[D.names[i]] for i in idx)), 2.0)
    lr = max(st.bic_min + k * math.log(ne), float(chi2.isf(st.alpha / sel.m, k)), st.min_explained * ne)
    res = cand.effect.resolution(D.sig)          # and never below what the log resolves at all
    return {p.name: max(float(se * math.sqrt(lr)), res.get(p.name, 0.0))
            for p, se in zip(cand.effect.params, ev["se"])}


def rejection_reason(row: dict, st: Settings, m: int) -> str:
    """Why a candidate did not enter (from its row of the candidate table)."""
    if not row.get("excited", True):
        return row.get("note") or "not excited by this log"
    why = []
    if row.get("dbic", -1e9) <= st.bic_min:
        why.append(f"ΔBIC_eff {row['dbic']:.1f} ≤ {st.bic_min:g}")
    if row.get("p", 1.0) >= st.alpha / m:
        why.append(f"p {row['p']:.2g} not significant")
    if row.get("cv_gain", 1.0) <= st.cv_min:
        why.append(f"no blocked-CV gain ({row['cv_gain']:.3g})")
    if not row.get("in_bounds", True):
        why.append("estimate outside its physical bounds")
    if row.get("explained", 1.0) <= st.min_explained:
        why.append(f"explains only {100 * row['explained']:.2g} % of its channels")
    if row.get("consistency_p", 1.0) <= st.consistency_alpha:
        why.append("its channels disagree on the value (" + ", ".join(
            f"{c}: " + ", ".join(f"{k} {x:.4g}" for k, x in v.items()) for c, v in row.get("per_channel", {}).items()) + ")")
    return "; ".join(why) or "a better candidate explained the same channels"


def _model_values(D: Design, cand: Cand, th):
    """The identified column values -> the effect's parameter values (an effect whose
    columns are changes of a model value adds the model's own: friction, wheel radii)."""
    return cand.effect.model_values(th, D.model)


def _offset_corrected(tot, S, J):
    """Per-channel Xᵀy and yᵀy for y' = y - Σ offsets(S) (the nonlinear effects' fixed
    parts; no two effects of the library share a channel)."""
    _, Xty, yty, _, off = tot
    b = Xty[:, J].copy()
    yy = yty.copy()
    for e in S:
        if e in off:
            oX, oy, oo = off[e]
            b = b - oX[:, J]
            yy = yy - 2 * oy + oo
    return b, yy


def _solve_fixed(self, S, theta, tot):
    """Per-channel SSE of fixed parameters on other data."""
    XtX, _, yty, _, _ = tot
    J = self.cols_of(S)
    if not J:
        return theta, self.floored(yty.copy(), tot[3])
    b, yy = _offset_corrected(tot, S, J)
    sse = yy - 2 * (b @ theta) + _quadratic(XtX, J, theta)
    return theta, self.floored(sse, tot[3])


Design.solve_fixed = _solve_fixed


def _folds(D: Design, k: int):
    """Contiguous folds over the training blocks: list of (nblocks,) 0/1 weights."""
    nb = D.nblocks
    k = max(2, min(k, nb))
    edges = np.linspace(0, nb, k + 1).round().astype(int)
    out = []
    for i in range(k):
        w = np.zeros(nb)
        w[edges[i]:edges[i + 1]] = 1.0
        out.append(w)
    return out


def _model_with(D: Design, model: Model, S, theta) -> Model | None:
    """The model with the machine effects of S (measurement effects are the sensors'; a Machine
    effect has no term in the model) at their estimates, or None when S has none."""
    table = {}
    for e, th in D.params(S, theta).items():
        cand = D.cands[e]
        if not cand.effect.measurement and cand.effect.in_model:
            table[cand.effect.id] = {**_model_values(D, cand, th), **cand.const}
    if not table:
        return None
    added = model_effects.apply_to_model(dataclasses.replace(model, effects=table))
    return dataclasses.replace(added, effects={**model.effects, **table})


def _decide(D: Design, sig, model, st: Settings, hold: float, floor_with=None, offsets_with=None) -> dict:
    rng = np.random.default_rng(st.seed)
    sel = _Selector(D, st)
    full = D.stats_for(np.ones(D.nblocks))
    folds = _folds(D, st.folds)
    ratio0 = _neff_ratio(D, [], np.zeros(0))
    # candidate table: each effect alone against the nominal model
    table = {}
    for e, cand in D.cands.items():
        row = {"id": e, "measurement": cand.effect.measurement, "excited": cand.excited, "note": cand.note}
        if cand.excited:
            th, _ = D.solve([e], full)
            ratio = _neff_ratio(D, [e], th)
            ev = sel.evaluate([], e, full, ratio, folds)
            idx = _touched(D, e)
            row.update(dbic=ev["dbic"], p=ev["p"], cv_gain=ev["cv"],
                       explained=float(1 - np.sum(ev["sse1"][idx]) / np.sum(ev["sse0"][idx])),
                       values=_model_values(D, cand, ev["theta"]), in_bounds=ev["bounds"],
                       se={p.name: float(x) for p, x in zip(cand.effect.params, ev["se"])},
                       consistency_p=ev["consistency"]["p"],
                       explains=[D.names[i] for i in idx if ev["sse1"][i] < (1 - st.min_explained) * ev["sse0"][i]],
                       per_channel={c: _model_values(D, cand, np.array(v))
                                    for c, v in ev["consistency"]["per_channel"].items()},
                       detection_limit=detection_limit(D, sel, cand, ev, full, ratio))
        table[e] = row
    # forward selection with effective sample sizes re-estimated along the path
    S, trace = [], []
    ratio = dict(ratio0)
    for _ in range(len(sel.pool)):
        S_new, tr = sel.forward(full, ratio, folds)
        th = D.solve(S_new, full)[0]
        ratio_new = _neff_ratio(D, S_new, th)
        if S_new == S:
            break
        S, trace, ratio = S_new, tr, ratio_new
    theta = D.solve(S, full)[0]
    # bootstrap: moving blocks over the training blocks
    nb = D.nblocks
    inc = {e: 0 for e in D.cands}
    boot = []
    B = st.bootstrap if nb >= 4 else 0
    W = np.array([np.bincount(rng.integers(0, nb, nb), minlength=nb) for _ in range(B)], float).reshape(B, nb)
    for tot in D.stats_many(W):
        Sb, _ = sel.forward(tot, ratio, None)
        for e in Sb:
            inc[e] += 1
        if S:
            boot.append(D.solve(S, tot)[0])
    inclusion = {e: (inc[e] / B if B else float("nan")) for e in D.cands}
    kept = [e for e in S if not B or inclusion[e] >= st.inclusion_min]
    selected_before_bootstrap = [e for e in S if e not in kept]
    if kept != S:
        S = kept
        theta = D.solve(S, full)[0]
        boot = []
        if S and nb >= 4:
            W = np.array([np.bincount(rng.integers(0, nb, nb), minlength=nb) for _ in range(100)], float)
            boot = [D.solve(S, tot)[0] for tot in D.stats_many(W)]
    sigma = _robust_sd(np.array(boot)) if len(boot) > 2 else np.full(len(theta), np.nan)
    # confounding
    confounded = []
    stacked = {}
    for e in S:
        for f in D.cands:
            if f == e or f in S or not D.cands[f].excited:
                continue
            # (the correlation only where the candidate table makes f a rival: it costs a pass over the data)
            if not (e in table and f in table and table[f].get("dbic", -1e9) > st.bic_min
                    and table[e]["dbic"] - table[f]["dbic"] < st.confound_bic):
                continue
            r = _column_corr(D, D.cands[e].cols, D.cands[f].cols, stacked)
            if abs(r) > st.confound_r:
                confounded.append({"effects": [e, f], "correlation": r,
                                   "separate_by": separating_manoeuvre(e, f)})
    # whiteness of what remains, per channel (training + held-out)
    dec = _sg_window(sig.dt, sig.opts)
    white, structure, rms_of, robust_of = {}, {}, {}, {}
    for c in D.names:
        m = D.M[c] & (D.train | D.test)
        r = D.residual(S, theta, c, m)
        _, p, _ = ljung_box(r, dec)
        white[c] = p
        structure[c] = ar_structure(r, dec)
        rms_of[c] = float(np.sqrt(np.mean(r ** 2))) * D.scale[c] if len(r) else 0.0
        # robust scale (MAD): a few spikes where the smoothing cannot follow a kink of the manoeuvre
        # are no missing effect
        robust_of[c] = 1.4826 * float(np.median(np.abs(r - np.median(r)))) * D.scale[c] if len(r) else 0.0
    a = st.white_alpha / max(len(D.names), 1)
    # the floor of the machine with the selected effects (never below the model's own)
    extra = floor_with(S, theta) if (floor_with and S) else {}
    floor = {c: max(D.floor.get(c, 0.0), extra.get(c, 0.0)) for c in D.names}
    # structured: not white, predictable, and the predictable part above the sensors' floor
    structured = [c for c in D.names if white[c] < a and structure[c] > st.structure_min
                  and math.sqrt(structure[c]) * rms_of[c] > floor[c]]
    # or far above what the sensors' noise leaves (a residual need not be predictable to be real:
    # a sensor gain error follows the torque's own spikes)
    structured += [c for c in D.names if c not in structured and floor[c] > 0
                   and robust_of[c] > st.excess_max * floor[c]]
    # or with a mean its standard error and the floor say is there (a constant offset: offsets.py)
    offset_of = {}
    for c in D.names:
        m = D.M[c] & (D.train | D.test)
        offset_of[c] = offsets.offset(D.residual(S, theta, c, m) * D.scale[c], sig.t[m], floor[c],
                                      len(D.names), st.white_alpha)
    # (judged where no selected effect acts: an effect's own channels keep the offset its estimate
    # leaves, which the systematic checks — halves, window — measure)
    touched = {D.names[i] for e in S for i in _touched(D, e)}
    for c in touched:
        offset_of[c]["significant"] = False
    offsets.stable(offset_of, [c for c in D.names if c not in structured], lambda f, cs: offsets_with(S, cs, f)
                   if offsets_with else {})
    structured += [c for c in D.names if c not in structured and offset_of[c]["significant"]]
    # a look-alike: a library effect that explains a channel significantly but with a value its other
    # channels contradict is evidence of something the library lacks, on the channels it explains
    # (judged against the final model: with an effect found, the others no longer look like it)
    for e, row in table.items():
        if e in S or not row.get("excited") or row.get("consistency_p", 1.0) > st.consistency_alpha:
            continue
        ev = sel.evaluate(S, e, full, ratio, folds) if S else None
        if ev is not None:
            if ev["consistency"]["p"] > st.consistency_alpha:
                continue
            idx = _touched(D, e)
            row = {"dbic": ev["dbic"], "p": ev["p"], "explained": ev["explained"],
                   "explains": [D.names[i] for i in idx if ev["sse1"][i] < (1 - st.min_explained) * ev["sse0"][i]]}
        if row["dbic"] > st.bic_min and row["p"] < st.alpha / sel.m and row["explained"] > st.min_explained:
            structured += [c for c in row["explains"] if c not in structured and c in D.names]
    physics_unexplained = [c for c in structured if not c.startswith("imu")]
    imu_unexplained = [c for c in structured if c.startswith("imu")]
    # before/after on the held-out window
    before, after, norm_b, norm_a = {}, {}, {}, {}
    for c in D.names:
        m = D.M[c] & D.test
        if not m.any():
            continue
        r0 = D.residual([], np.zeros(0), c, m) * D.scale[c]
        r1 = D.residual(S, theta, c, m) * D.scale[c]
        ref = D.chans[c].reference[m]
        rr = max(float(np.sqrt(np.mean(ref ** 2))), 1e-300)
        before[c], after[c] = float(np.sqrt(np.mean(r0 ** 2))), float(np.sqrt(np.mean(r1 ** 2)))
        norm_b[c], norm_a[c] = before[c] / rr, after[c] / rr
    # effects reported
    pars = D.params(S, theta)
    sig_p = D.params(S, sigma) if len(sigma) == len(theta) else {e: np.full(len(pars[e]), np.nan) for e in S}
    found = []
    withheld = []
    for e in S:
        cand = D.cands[e]
        chs = {D.names[i] for i in _touched(D, e)}
        vals = _model_values(D, cand, pars[e])
        entry = {"id": e, "parameters": vals,
                 "uncertainty": {p.name: float(s) for p, s in zip(cand.effect.params, sig_p[e])},
                 "measurement": cand.effect.measurement, "inclusion": inclusion[e], "channels": sorted(chs),
                 **_options(cand, e)}
        if chs & set(physics_unexplained) or (cand.effect.measurement and chs & set(imu_unexplained)):
            withheld.append(entry)
        else:
            found.append(entry)
    conf_ids = {x for c in confounded for x in c["effects"]}
    if physics_unexplained or (imu_unexplained and not any(x["measurement"] for x in found)):
        outcome = "unexplained"
    elif confounded:
        outcome = "confounded"
    elif any(not x["measurement"] for x in found):
        outcome = "effect_found"
    elif found:
        outcome = "sensor_artifact"
    else:
        outcome = "no_significant_effect"
    if outcome == "confounded":
        # the data cannot tell the pair apart: report each with its own fit
        for c in confounded:
            f = c["effects"][1]
            if all(x["id"] != f for x in found):
                row = table[f]
                found.append({"id": f, "parameters": row["values"], "uncertainty": row["se"],
                              "measurement": D.cands[f].effect.measurement, "inclusion": inclusion[f],
                              "channels": sorted(D.names[i] for i in _touched(D, f)), "confounded_with": c["effects"][0],
                              **_options(D.cands[f], f)})
    # what was tried and not taken, and what remains where the library gives out
    chosen = {x["id"] for x in found} | {x["id"] for x in withheld}
    rejected = [{"id": e, "reason": (f"selected, but only in {100 * inclusion[e]:.0f} % of the bootstrap "
                                     f"replicates (< {100 * st.inclusion_min:.0f} %)")
                 if e in selected_before_bootstrap else rejection_reason(row, st, sel.m)}
                for e, row in table.items() if e not in chosen]
    for x in withheld:
        rejected.append({"id": x["id"], "reason": "its channels stay structured after it is added: "
                                                    + ", ".join(sorted(set(x["channels"]) & set(structured)))})
    unexplained = [remaining_structure(D, sig, S, theta, c) for c in physics_unexplained + imu_unexplained]
    for u in unexplained:
        off = offset_of[u["channel"]]
        if off["significant"]:
            u["offset"] = {k: off[k] for k in ("mean", "se", "floor", "window_means") if k in off}
        if u["channel"] in ("traction", "rolling") and "rolling" in D.names:
            # a wheel's own offset (its slip where it grips): the wheel the per-wheel effects did not explain
            u["by_wheel"] = offsets.by_wheel(sig, D.M["rolling"] & (D.train | D.test), list(model.drive.wheels))
            w = offsets.wheel_pattern(u["by_wheel"], sig.geom.left, sig.geom.front)
            if w:
                u["wheels"] = w
        if u["channel"] in ("traction", "lateral", "rolling", "contact_height") and "contact_height" in D.names:
            # each wheel's contact height: a chassis leaning along a diagonal (one tyre smaller or softer)
            u["by_wheel_height"] = offsets.by_wheel_height(
                sig, D.M["contact_height"] & (D.train | D.test), list(model.drive.wheels), model.contact.stiffness)
            w = offsets.wheel_pattern(u["by_wheel_height"], sig.geom.left, sig.geom.front, offsets.HEIGHT_MIN)
            if w and "wheels" not in u:      # the lowest: its nominal point below the ground (a smaller or softer tyre)
                low = min(w["wheels"], key=lambda x: u["by_wheel_height"][x]["mean"])
                u["wheels"] = {**w, "evidence": "contact_height", "lowest": low}
    halves = _half_estimates(D, S, nb) if S else {}
    for x in found + withheld:
        if x["id"] in halves:
            x["halves"] = halves[x["id"]]
        if x["id"] in table and "detection_limit" in table[x["id"]]:
            x["detection_limit"] = table[x["id"]]["detection_limit"]
    return {"outcome": outcome, "effects": found, "withheld": withheld, "confounded": confounded,
            "rejected": rejected, "unexplained": unexplained,
            "rmse_before": before, "rmse_after": after, "normalised_before": norm_b, "normalised_after": norm_a,
            "candidates": table, "inclusion": inclusion, "whiteness_p": white, "structure": structure,
            "unexplained_channels": physics_unexplained + imu_unexplained, "holdout": hold, "offsets": offset_of,
            "selected_path": [e for e, _ in trace], "scales": D.scale, "noise_floor": D.floor,
            "left_out": unusable(model, sig.geom), "_design": D, "_theta": theta, "_S": S}


def _options(cand: Cand, key: str) -> dict:
    """A result entry's ``effect`` (library id) and ``options`` (the joint) when its key names a
    joint other than the default one (``candidates``)."""
    opts = {o: cand.const[o] for o in cand.effect.options if o in cand.const}
    return {"effect": cand.effect.id, "options": opts} if key != cand.effect.id else {}


def _half_estimates(D: Design, S, nb) -> dict:
    """{effect: [values from the first half of the training blocks, from the second]}:
    a drift between them is a systematic error (a changing effect, a model error)."""
    if nb < 8:
        return {}
    out = {}
    w1 = np.zeros(nb)
    w1[: nb // 2] = 1.0
    for w in (w1, 1.0 - w1):
        th = D.solve(S, D.stats_for(w))[0]
        for e, v in D.params(S, th).items():
            out.setdefault(e, []).append(_model_values(D, D.cands[e], v))
    return out


def ar_structure(r, decimate: int, p: int = 10) -> float:
    """Share of the variance of the decimated series that an AR(p) one-step predictor
    explains (least squares); white noise gives about p / n."""
    y = np.asarray(r, float)[::max(decimate, 1)]
    if len(y) == 0:
        return 0.0
    y = y - y.mean()
    n = len(y)
    p = int(min(p, n // 10))
    if p < 1 or n < 3 * p or not np.any(y):
        return 0.0
    X = np.column_stack([y[p - k - 1:n - k - 1] for k in range(p)])
    t = y[p:]
    coef = np.linalg.lstsq(X, t, rcond=None)[0]
    return float(max(0.0, 1.0 - np.sum((t - X @ coef) ** 2) / np.sum(t ** 2)))


def _robust_sd(x):
    """Half the central 68 % range of bootstrap replicates (a few ill-conditioned
    replicates must not dominate)."""
    lo, hi = np.percentile(x, [15.87, 84.13], axis=0)
    return (hi - lo) / 2


def _column_corr(D: Design, ca, cb, stacked=None):
    """Correlation of the regressor columns (summed) of two candidates on the training
    samples, all channels stacked (``stacked``: a dict remembering each candidate's column)."""
    stacked = {} if stacked is None else stacked
    for cols in (ca, cb):
        if tuple(cols) not in stacked:
            stacked[tuple(cols)] = np.concatenate([D.X[c][:, cols].sum(axis=1)[D.M[c] & D.train] for c in D.names])
    xa, xb = stacked[tuple(ca)], stacked[tuple(cb)]
    if np.std(xa) == 0 or np.std(xb) == 0:
        return 0.0
    return float(np.dot(xa, xb) / math.sqrt(np.dot(xa, xa) * np.dot(xb, xb)))


SEPARATE = {
    frozenset({"arm_viscous_friction", "arm_coulomb_friction"}):
        "move the arm at several distinctly different constant speeds in both directions (viscous torque grows "
        "with speed, Coulomb torque does not)",
    frozenset({"rolling_resistance", "aero_drag"}):
        "drive at several constant speeds forward and reverse, slow and fast (drag grows with v², rolling "
        "resistance does not)",
    frozenset({"payload", "arm_coulomb_friction"}):
        "hold the arm still at several angles, then move it slowly both ways (payload torque follows the cosine of the joint angle "
        "and needs no motion)",
    frozenset({"payload", "arm_viscous_friction"}):
        "hold the arm still at several angles (payload torque needs no motion, friction does)",
    frozenset({"drive_lag", "rolling_resistance"}):
        "drive at a constant speed for several seconds, then change the torque in steps (lag shows only in "
        "transients)",
}


def separating_manoeuvre(a: str, b: str) -> str:
    s = SEPARATE.get(frozenset({effect_id(a), effect_id(b)}))
    if s:
        return s
    ea, eb = fx.EFFECTS[effect_id(a)], fx.EFFECTS[effect_id(b)]
    return f"{a}: {ea.excite}; {b}: {eb.excite}"


def public(result: dict) -> dict:
    """The machine-readable decision (``ssmm identify --json``); ``notices`` (the log's notice
    lines of samples left out: gaps, isolated spikes) only when there are any."""
    def effect(e):
        out = {"id": e["id"], "parameters": e["parameters"], "uncertainty": e["uncertainty"]}
        for k in ("effect", "options", "systematic", "detection_limit", "halves", "window_halved", "window_doubled"):
            if k in e:
                out[k] = e[k]
        return out
    return {"outcome": result["outcome"],
            "effects": [effect(e) for e in result["effects"]],
            "unexplained": result["unexplained"],
            "rejected": result["rejected"],
            "detection_limits": {e: row["detection_limit"] for e, row in result["candidates"].items()
                                 if "detection_limit" in row},
            "rmse_before": result["rmse_before"], "rmse_after": result["rmse_after"],
            "left_out": result["left_out"], **({"notices": result["notices"]} if result.get("notices") else {}),
            **{k: result[k] for k in ("sensor_frames", "data_quality", "unobservable") if result.get(k)}}
