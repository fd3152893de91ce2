"""The fit: every candidate's weighted regressor columns on the channels it shows in (a linear
effect's own regressors; a nonlinear one fitted alone by bounded least squares and linearized
at its estimate), per-block sufficient statistics of the training samples, and least squares
of any subset of candidates on any block weighting (folds, bootstrap replicates) from them."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from derive import effects as model_effects
from derive.model import Model

from .. import effects as fx
from .. import heap
from .blocks import block_sum, blocks, whole_blocks
from .settings import Settings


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
    def add(self, eff: fx.Identified, const: dict, key: str | None = None, fitted: tuple | None = None):
        """The candidate `eff` with its constants (and options: a joint); ``key`` names it
        (default the effect's id; ``candidates``: one per manipulator joint); ``fitted``: a
        nonlinear one's (θ, note) of ``fit_nonlinear`` when made before (else fitted here)."""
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
            if fitted is None:               # (fitted here: its fit's lags and spectra let go)
                fitted = self.fit_nonlinear(eff, const)
                sig.forget()
            theta, note = fitted
            with sig.without_spectra():          # (a few evaluations at θ̂: no spectrum held)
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

    def fit_nonlinear(self, eff, const):
        """Bounded nonlinear least squares of the effect alone on the training samples: (θ, note)
        (from the signals, the channels and their scales alone, not the other candidates)."""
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
        """Per small time block and channel: XᵀX (over the channel's own columns: ``XtX[ci]``
        (nblocks, J, J)), Xᵀy, yᵀy, n (weighted, training samples)."""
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
        self.XtX = []            # per channel: (nblocks, J, J) of its own columns J (the others' are zero)
        self.Xty = np.zeros((self.nblocks, C, P))
        self.yty = np.zeros((self.nblocks, C))
        self.cnt = np.zeros((self.nblocks, C))
        self.Y, self.X, self.M = {}, {}, {}
        for ci, c in enumerate(self.names):
            ch = self.chans[c]
            y = ch.values / self.scale[c]
            # the channel's own residual series from now on is Y alone (weighted): the channel keeps
            # its mask and reference (what the decision reads), not its values
            self.chans[c] = ch = dataclasses.replace(ch, values=None)
            # only the columns this channel has (the others are zero in it): stored alone
            J = np.array([j for j, col in enumerate(self.columns) if c in col.x], int)
            X = Regressors(P, J, (self._take(j, c) for j in J), len(t))
            XtX = np.zeros((self.nblocks, len(J), len(J)))
            self.XtX.append(XtX)
            # nonlinear offsets move to the left-hand side only when that effect is in the model:
            # handled in fit(); here plain y
            self.Y[c], self.X[c], self.M[c] = y, X, ch.mask
            rows = np.flatnonzero(ch.mask & self.train)
            for k, lo, hi in blocks(self.block_id[rows]):
                Xb, yb = X.rows(rows[lo:hi]), y[rows[lo:hi]]     # (one block's rows at a time)
                XtX[k] = Xb.T @ Xb
                self.Xty[k, ci, J] = yb @ Xb
                self.yty[k, ci] = yb @ yb
                self.cnt[k, ci] = hi - lo
            heap.trim()          # (the columns' freed series handed back before the next channel's)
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
                rows = np.flatnonzero(m)
                for lo, hi in whole_blocks(b):      # (a few blocks' rows at a time: the same sums)
                    xo = X.data[rows[lo:hi]]
                    xo *= om[lo:hi, None]            # (in place: the product X.data[m] * om gave)
                    block_sum(part, b[lo:hi], xo)
                oX[:, ci, X.J] = part
                block_sum(oy[:, ci], b, self.Y[c][m] * om)
                block_sum(oo[:, ci], b, om * om)
            self.off_stats[eid] = (oX, oy, oo)
        # (the columns' and offsets' series were dropped as they went into X and off: the channels
        # each column has are kept as keys, the series held once)

    def _take(self, j, c):
        """Column j's weighted series of channel c, which from now on lives in the channel's
        Regressors alone (the column's own is let go as it is taken)."""
        x, self.columns[j].x[c] = self.columns[j].x[c], None
        return x / self.scale[c]

    def cols_of(self, S):
        return [j for e in S for j in self.cands[e].cols]

    def stats_for(self, w):
        """Block-weighted totals (w: (nblocks,) multiplicities) -> per channel arrays."""
        key = np.asarray(w, float).tobytes()          # the folds' weights recur in every CV
        if key not in self.stats_cache:
            if len(self.stats_cache) > 64:
                self.stats_cache.clear()
            XtX = np.einsum("b,bcij->cij", w, self.dense_XtX())     # (made for the sum alone: dense_XtX)
            Xty = np.einsum("b,bci->ci", w, self.Xty)
            off = {e: (np.einsum("b,bci->ci", w, oX), w @ oy, w @ oo) for e, (oX, oy, oo) in self.off_stats.items()}
            self.stats_cache[key] = Totals((XtX, Xty, w @ self.yty, w @ self.cnt, off))
        return self.stats_cache[key]

    def stats_many(self, W):
        """stats_for of every row of W (replicates, nblocks) in one matrix product each."""
        nb, B = self.nblocks, len(W)

        def prod(a):
            return (W @ a.reshape(nb, -1)).reshape((B,) + a.shape[1:])
        XtX = prod(self.dense_XtX())
        Xty, yty, cnt = prod(self.Xty), W @ self.yty, W @ self.cnt
        off = {e: (prod(oX), W @ oy, W @ oo) for e, (oX, oy, oo) in self.off_stats.items()}
        batch = Batch((XtX, Xty, yty, cnt, off))
        out = []
        for r in range(B):
            tot = Totals((XtX[r], Xty[r], yty[r], cnt[r], {e: (a[r], b[r], c[r]) for e, (a, b, c) in off.items()}))
            tot.batch, tot.row = batch, r
            out.append(tot)
        return out

    def dense_XtX(self):
        """(nblocks, C, P, P): every channel's block XᵀX with zeros in the columns it lacks, made
        for a weighted sum over the blocks and let go after it (held, it is most of the design's
        statistics; the sums are those of this dense layout: a sum's order, in einsum or a matrix
        product, may depend on the operands' shapes)."""
        P = len(self.columns)
        out = np.zeros((self.nblocks, len(self.names), P, P))
        for ci, c in enumerate(self.names):
            J = self.X[c].J
            out[:, ci][:, J[:, None], J[None, :]] = self.XtX[ci]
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
        b, yy = offset_corrected(tot, S, J)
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

    def solve_fixed(self, S, theta, tot):
        """Per-channel SSE of fixed parameters on other data."""
        XtX, _, yty, _, _ = tot
        J = self.cols_of(S)
        if not J:
            return theta, self.floored(yty.copy(), tot[3])
        b, yy = offset_corrected(tot, S, J)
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

    def __init__(self, P: int, J, cols, n: int):
        self.shape, self.J = (n, P), np.asarray(J, int)
        self.data = np.empty((n, len(self.J)))        # (np.column_stack's array, filled a column at a time)
        for k, x in enumerate(cols):
            self.data[:, k] = x
        self.where = {int(j): k for k, j in enumerate(self.J)}

    def rows(self, idx):
        """The stored columns at the rows idx (indices), in Fortran order
        (np.asfortranarray(data[idx])), copied a column at a time."""
        out = np.empty((len(idx), self.data.shape[1]), order="F")
        for k in range(self.data.shape[1]):
            out[:, k] = self.data[idx, k]
        return out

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


def offset_corrected(tot, S, J):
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


def model_values(D: Design, cand: Cand, th):
    """The identified column values -> the effect's parameter values (an effect whose
    columns are changes of a model value adds the model's own: friction, wheel radii)."""
    return cand.effect.model_values(th, D.model)


def model_with(D: Design, model: Model, S, theta) -> Model | None:
    """The model with the machine effects of S (measurement effects are the sensors'; a Machine
    effect has no term in the model) at their estimates, or None when S has none."""
    table = {}
    for e, th in D.params(S, theta).items():
        cand = D.cands[e]
        if not cand.effect.measurement and cand.effect.in_model:
            table[cand.effect.id] = {**model_values(D, cand, th), **cand.const}
    if not table:
        return None
    added = model_effects.apply_to_model(dataclasses.replace(model, effects=table))
    return dataclasses.replace(added, effects={**model.effects, **table})
