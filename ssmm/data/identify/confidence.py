"""Confidence in what the selection chose: the moving-block bootstrap (inclusion probability
of every candidate, σ of the estimates), the systematic-bias checks (the estimates from the
log's halves and with the smoothing window halved and doubled) and the detection limit of
every candidate (the smallest magnitude this log would have revealed)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.stats import chi2

from .candidates import design
from .fit import Cand, Design, model_values
from .selection import touched
from .settings import Settings


def bootstrap(D: Design, sel, S, theta, full, ratio, st: Settings, rng):
    """(S, theta, sigma, inclusion, not_kept): the selection repeated on moving-block bootstrap
    replicates of the training blocks; an effect chosen in fewer than ``inclusion_min`` of them
    is dropped (``not_kept``: those), S refitted without it; sigma the estimates' spread over
    the replicates (``robust_sd``)."""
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
    not_kept = [e for e in S if e not in kept]
    if kept != S:
        S = kept
        theta = D.solve(S, full)[0]
        boot = []
        if S and nb >= 4:
            W = np.array([np.bincount(rng.integers(0, nb, nb), minlength=nb) for _ in range(100)], float)
            boot = [D.solve(S, tot)[0] for tot in D.stats_many(W)]
    sigma = robust_sd(np.array(boot)) if len(boot) > 2 else np.full(len(theta), np.nan)
    return S, theta, sigma, inclusion, not_kept


def robust_sd(x):
    """Half the central 68 % range of bootstrap replicates (a few ill-conditioned
    replicates must not dominate)."""
    lo, hi = np.percentile(x, [15.87, 84.13], axis=0)
    return (hi - lo) / 2


def half_estimates(D: Design, S, nb) -> dict:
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
            out.setdefault(e, []).append(model_values(D, D.cands[e], v))
    return out


def with_halves_and_limits(D: Design, S, table: dict, entries: list) -> None:
    """Each reported entry gets the estimates from the log's halves and its detection limit
    (from the candidate table)."""
    halves = half_estimates(D, S, D.nblocks) if S else {}
    for x in entries:
        if x["id"] in halves:
            x["halves"] = halves[x["id"]]
        if x["id"] in table and "detection_limit" in table[x["id"]]:
            x["detection_limit"] = table[x["id"]]["detection_limit"]


def window_checks(log, model, st: Settings, result: dict):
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
        runs[name] = {e: model_values(D, D.cands[e], v) for e, v in D.params(S, th).items()}
    for x in result["effects"] + result["withheld"]:
        for name, vals in runs.items():
            if x["id"] in vals:
                x[name] = vals[x["id"]]
        alt = [x[n] for n in ("window_halved", "window_doubled") if n in x] + x.get("halves", [])
        x["systematic"] = {k: float(max(abs(a[k] - v) for a in alt)) if alt else float("nan")
                           for k, v in x["parameters"].items()}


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
    idx = touched(D, next(e for e, c in D.cands.items() if c is cand))
    cnt = tot[3]
    ne = max(float(sum(cnt[i] * ratio[D.names[i]] for i in idx)), 2.0)
    lr = max(st.bic_min + k * math.log(ne), float(chi2.isf(st.alpha / sel.m, k)), st.min_explained * ne)
    res = cand.effect.resolution(D.sig)          # and never below what the log resolves at all
    return {p.name: max(float(se * math.sqrt(lr)), res.get(p.name, 0.0))
            for p, se in zip(cand.effect.params, ev["se"])}
