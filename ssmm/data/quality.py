"""Sensor limits and lost rows, as data-quality findings (never read as physics).

* clipping: a column that sits at one constant extreme for a share of its samples (an
  accelerometer at its ±1 g range, an encoder at its end): a measured signal reaches its
  maximum or minimum once, a clipped one many times; those samples are not data
  (``clipped_mask``) — an extreme at exactly zero is not a limit (a torque off at rest);
* saturated torques: a joint's torque at its effort limit (the model's ``Joint.limits``:
  the actuator saturated, the logged torque is still what it delivers — reported) or at
  another constant extreme (a torque stream pinned: those samples are not data), for a
  share of the log;
* dropped rows: intervals of two or more sample periods that are not gaps (the reader's gap
  rule, log_format.py): counted, never silently resampled over.
"""
from __future__ import annotations

import numpy as np

from .log_format import GAP_FACTOR, GAP_MIN

CLIP_SHARE = 0.01        # a column at one extreme for at least this share of its samples is clipped
CLIP_MIN = 5             # ... and at least this many (a continuous signal reaches its extreme once)
SATURATION_SHARE = 0.05  # a torque at its limit this share of the time is saturated


def clipping(name: str, x: np.ndarray) -> dict | None:
    """The column's clipping, or None: the extreme it sits at and the share of samples there."""
    x = np.asarray(x, dtype=float)
    if len(x) < 50 or not np.isfinite(x).all():
        return None
    best = None
    for limit in (float(np.max(x)), float(np.min(x))):
        tol = 1e-9 * max(1.0, abs(limit))
        if np.ptp(x) <= 1e3 * tol:           # a constant column (a noise-free log's zero axis): no range to clip
            return None
        if abs(limit) <= 1e-6 * float(np.max(np.abs(x))):
            continue                         # an exact zero at the extreme: a stream off or a machine at rest
        at = np.abs(x - limit) <= tol
        n = int(at.sum())
        if n >= max(CLIP_SHARE * len(x), CLIP_MIN) and (best is None or n > best["samples"]):
            best = {"id": "clipping", "column": name, "limit": limit, "samples": n, "share": n / len(x)}
    return best


def clipped_mask(x: np.ndarray, finding: dict | None) -> np.ndarray:
    """True where the column is at its clipping limit (not data)."""
    x = np.asarray(x, dtype=float)
    if finding is None:
        return np.zeros(len(x), dtype=bool)
    lim = finding["limit"]
    return np.abs(x - lim) <= 1e-9 * max(1.0, abs(lim))


def saturation(name: str, tau: np.ndarray, effort: float | None) -> dict | None:
    """A torque at the joint's effort limit (or clipped at a constant) for SATURATION_SHARE."""
    tau = np.asarray(tau, dtype=float)
    if effort is not None and len(tau):
        at = np.abs(np.abs(tau) - effort) <= 1e-6 * effort
        if at.mean() >= SATURATION_SHARE:
            return {"id": "saturated_torque", "column": name, "limit": float(effort), "share": float(at.mean()),
                    "effort_limit": True}
    c = clipping(name, tau)
    if c is not None and c["share"] >= SATURATION_SHARE:
        return dict(c, id="saturated_torque", effort_limit=False)
    return None


def dropped_rows(t: np.ndarray) -> dict | None:
    """Rows missing between samples (intervals of 1.5 to GAP_FACTOR periods, shorter than a
    gap): how many and where the first is."""
    t = np.asarray(t, dtype=float)
    if len(t) < 3:
        return None
    d = np.diff(t)
    med = float(np.median(d))
    if med <= 0:
        return None
    hole = (d > 1.5 * med) & ~((d > GAP_FACTOR * med) & (d > GAP_MIN))
    if not hole.any():
        return None
    missing = int(np.sum(np.round(d[hole] / med) - 1))
    k = int(np.argmax(hole))
    return {"id": "dropped_rows", "rows": missing, "holes": int(hole.sum()), "share": missing / (len(t) + missing),
            "first_at": float(t[k])}


def findings(log, model=None) -> list:
    """Every data-quality finding of a log: clipped IMU and joint columns, saturated torques,
    dropped rows."""
    out = []
    if log.acc is not None:
        out += [c for c in (clipping(f"acc_{a}", log.acc[:, i]) for i, a in enumerate("xyz")) if c]
    names = list(model.joint_names) if model is not None else [f"joint{k}" for k in range(log.tau.shape[1])]
    for k, name in enumerate(names[:log.tau.shape[1]]):
        effort = model.joints[k].joint.limits.effort if model is not None else None
        s = saturation(f"tau_{name}", log.tau[:, k], effort)
        if s:
            out.append(s)
    d = dropped_rows(log.t)
    if d:
        out.append(d)
    return out


def describe(f: dict) -> str:
    """One line for a finding."""
    if f["id"] == "clipping":
        return (f"{f['column']} clipped at {f['limit']:.6g} in {100 * f['share']:.1f} % of the samples "
                "(a sensor at its range: those samples are not data)")
    if f["id"] == "saturated_torque" and f.get("effort_limit"):
        return (f"{f['column']} at the joint's effort limit {f['limit']:.6g} for {100 * f['share']:.1f} % of the log "
                "(the actuator saturated: the logged torque is what it can deliver)")
    if f["id"] == "saturated_torque":
        return (f"{f['column']} pinned at {f['limit']:.6g} for {100 * f['share']:.1f} % of the log (a torque "
                "stream at a constant extreme: those samples are not data)")
    return (f"{f['rows']} row(s) dropped in {f['holes']} hole(s) ({100 * f['share']:.2f} %), the first at "
            f"t = {f['first_at']:.6g} s")
