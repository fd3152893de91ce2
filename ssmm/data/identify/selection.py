"""The selection: forward stepwise selection of candidates with a backward check, each entry
judged by ΔBIC with effective sample sizes, the likelihood-ratio test (Bonferroni), blocked
cross-validation, physical bounds, practical significance and the agreement of its channels
(``channel_consistency``); ``select`` re-estimates the effective sample sizes along the path."""
from __future__ import annotations

import math

import numpy as np
from scipy.special import chdtrc     # chi2.sf(x, k) as a plain ufunc (without scipy.stats' per-call overhead)

from ..statistics import n_effective
from .fit import Design, model_values, offset_corrected
from .settings import Settings


def neff_ratio(D: Design, S, theta, only=None, base=None):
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


def delta_bic(sse0, sse1, cnt, ratio, k, touched):
    """ΔBIC_eff of adding k parameters touching channels `touched` (indices)."""
    ne = np.array([cnt[i] * ratio[i] for i in range(len(cnt))])
    gain = float(np.sum([ne[i] * math.log(sse0[i] / sse1[i]) for i in touched if cnt[i] > 0]))
    n_tot = max(float(sum(ne[i] for i in touched)), 2.0)
    return gain - k * math.log(n_tot), gain


def touched(D: Design, e):
    cs = set()
    for j in D.cands[e].cols:
        cs |= set(D.columns[j].x)
    return [i for i, c in enumerate(D.names) if c in cs]


class Selector:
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
                idx = touched(D, e)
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
        idx = touched(D, e)
        cnt = tot[3]
        if folds is not None:
            # the full-data selection: effective sample sizes of the residual with e added (a large
            # slow residual before, e.g. an undeclared slope, counts for few samples; what is left
            # after e is what the information criterion must weigh)
            ratio = neff_ratio(D, S1, th1, only=[D.names[i] for i in idx], base=ratio)
        dbic, lr = delta_bic(sse0, sse1, cnt, [ratio[c] for c in D.names], k, idx)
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
        return cand.effect.negligible(model_values(self.D, cand, ev["theta"][-k:]), self.D.sig)

    def in_bounds(self, S, theta, se=None):
        """Every estimate within its physical bounds (to within 2 standard errors)."""
        D = self.D
        vals = D.params(S, theta)
        ses = D.params(S, se) if se is not None else {}
        for e, th in vals.items():
            cand = D.cands[e]
            v = model_values(D, cand, th)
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
    b_all, yy_all = offset_corrected(tot, S1, J)
    fits = {}
    for ci in touched(D, e):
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


def cv_folds(D: Design, k: int):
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


def select(D: Design, sel: Selector, full, folds, ratio0):
    """(S, trace, ratio): forward selection on the full training data with the effective
    sample sizes re-estimated along the path (the residual's after the effects chosen), until
    the selection repeats itself; ratio: the effective sample sizes of the final residual."""
    S, trace = [], []
    ratio = dict(ratio0)
    for _ in range(len(sel.pool)):
        S_new, tr = sel.forward(full, ratio, folds)
        th = D.solve(S_new, full)[0]
        ratio_new = neff_ratio(D, S_new, th)
        if S_new == S:
            break
        S, trace, ratio = S_new, tr, ratio_new
    return S, trace, ratio
