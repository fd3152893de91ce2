"""What the decision says besides its outcome: why a candidate was not taken, what remains in a
channel no effect explains (its spectrum's peak, what it correlates with, at which lag), and the
manoeuvre that would separate two confounded effects."""
from __future__ import annotations

import numpy as np
from scipy.signal import welch

from .. import effects as fx
from ..residual import correlates
from .candidates import effect_id
from .fit import Design
from .settings import Settings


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
