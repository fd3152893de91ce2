"""The fleet summary of many identifications: per log, per effect, outliers.

* per log: machine id, outcome (or the error), the effects found with their
  estimates and σ (the bootstrap standard deviation of ``identify``), whether it
  came from the cache; the effects its channels could not see (``unobservable``: an
  ``inconclusive`` log is not a clean one) and its sensor-frame and data-quality
  findings (``findings``, one line each: ssmm/data/evidence.py);
* per effect parameter: in how many logs the effect was found, and the fleet
  distribution of its estimate (median, MAD, 5/25/75/95 % quantiles, range);
* outliers: estimates whose robust z-score z = 0.6745 (x − median) / MAD exceeds
  3.5 in magnitude (Iglewicz and Hoaglin, "How to Detect and Handle Outliers",
  ASQC 1993, §3.2: the modified z-score).  When MAD = 0 (half the estimates are
  equal) the mean absolute deviation stands in for it, z = (x − median) /
  (1.253314 · MeanAD); at least 3 estimates are needed.

``summary(results)`` is plain JSON data; ``to_csv`` gives one row per log,
``effects_csv`` one row per effect parameter, ``plot`` a PNG (bytes).
"""
from __future__ import annotations

import csv
import io

import numpy as np

from ..data.evidence import lines

Z_LIMIT = 3.5
MIN_FOR_OUTLIERS = 3


def robust_z(x) -> np.ndarray:
    """The modified z-score of every value (zeros when the spread is zero)."""
    x = np.asarray(x, dtype=float)
    med = np.median(x)
    mad = np.median(np.abs(x - med))
    if mad > 0:
        return 0.6745 * (x - med) / mad
    mean_ad = np.mean(np.abs(x - med))
    return (x - med) / (1.253314 * mean_ad) if mean_ad > 0 else np.zeros_like(x)


def _per_log(r) -> dict:
    row = {"log": str(r.path), "machine": r.machine, "cached": r.cached, "seconds": r.seconds,
           "notices": list(r.notices)}
    res = r.result
    if res is None:
        row.update(outcome="error", error=r.error, effects=[], estimates={})
        return row
    est = {}
    for e in res["effects"]:
        for p, v in e["parameters"].items():
            est[f"{e['id']}.{p}"] = {"value": v, "sigma": e["uncertainty"].get(p)}
    row.update(outcome=res["outcome"], error=None, effects=[e["id"] for e in res["effects"]], estimates=est,
               unobservable=res.get("unobservable", {}), findings=lines(res))
    return row


def summary(results) -> dict:
    logs = [_per_log(r) for r in results]
    ok = [row for row in logs if row["outcome"] != "error"]
    outcomes: dict[str, int] = {}
    for row in logs:
        outcomes[row["outcome"]] = outcomes.get(row["outcome"], 0) + 1
    names = sorted({k for row in ok for k in row["estimates"]})
    effects = {}
    for name in names:
        rows = [row for row in ok if name in row["estimates"]]
        x = np.array([row["estimates"][name]["value"] for row in rows], dtype=float)
        z = robust_z(x) if len(x) >= MIN_FOR_OUTLIERS else np.zeros(len(x))
        flagged = [rows[i]["log"] for i in np.flatnonzero(np.abs(z) > Z_LIMIT)]
        q = np.quantile(x, [0.05, 0.25, 0.75, 0.95])
        effects[name] = {"found_in": len(rows), "share": len(rows) / len(ok) if ok else 0.0,
                         "median": float(np.median(x)), "mad": float(np.median(np.abs(x - np.median(x)))),
                         "q05": float(q[0]), "q25": float(q[1]), "q75": float(q[2]), "q95": float(q[3]),
                         "min": float(x.min()), "max": float(x.max()), "outliers": flagged}
        for row, zi in zip(rows, z):
            row["estimates"][name]["robust_z"] = float(zi)
            row["estimates"][name]["outlier"] = bool(abs(zi) > Z_LIMIT)
    for row in logs:
        row["outlier"] = any(e.get("outlier") for e in row["estimates"].values())
    return {"logs": logs, "outcomes": dict(sorted(outcomes.items())), "effects": effects,
            "counts": {"logs": len(logs), "identified": len(ok), "failed": len(logs) - len(ok),
                       "from_cache": sum(row["cached"] for row in logs),
                       "with_unobservable": sum(bool(row.get("unobservable")) for row in ok),
                       "outliers": sum(row["outlier"] for row in logs)},
            "outlier_rule": f"|0.6745 (x - median) / MAD| > {Z_LIMIT} (Iglewicz & Hoaglin 1993)"}


def to_csv(s: dict) -> str:
    """One row per log: machine, outcome, effects, each estimate and σ, outlier flags, error."""
    names = sorted(s["effects"])
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["log", "machine", "outcome", "effects", "unobservable", "outlier", "cached"]
               + [c for n in names for c in (n, f"{n}.sigma", f"{n}.robust_z")] + ["error"])
    for row in s["logs"]:
        cells = []
        for n in names:
            e = row["estimates"].get(n)
            cells += [repr(e["value"]), repr(e["sigma"]), repr(e["robust_z"])] if e else ["", "", ""]
        w.writerow([row["log"], row["machine"], row["outcome"], ";".join(row["effects"]),
                    ";".join(sorted(row.get("unobservable") or {})),
                    int(row["outlier"]), int(row["cached"])] + cells + [row["error"] or ""])
    return buf.getvalue()


def effects_csv(s: dict) -> str:
    cols = ["found_in", "share", "median", "mad", "q05", "q25", "q75", "q95", "min", "max"]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["parameter"] + cols + ["outliers"])
    for n, d in s["effects"].items():
        w.writerow([n] + [repr(d[c]) for c in cols] + [";".join(d["outliers"])])
    return buf.getvalue()


def plot(s: dict) -> bytes:
    """Outcome counts, and per estimated parameter every machine's estimate ± σ with the
    fleet median and the outlier band; outliers in red."""
    import matplotlib  # lazy: Matplotlib only when plotting
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: after the backend is chosen
    names = list(s["effects"])[:8]
    fig, axes = plt.subplots(1 + len(names), 1, figsize=(9, 2.6 * (1 + len(names))), squeeze=False)
    ax = axes[0, 0]
    ax.bar(list(s["outcomes"]), list(s["outcomes"].values()), color="0.5")
    ax.set_ylabel("logs")
    ax.set_title(f"{s['counts']['logs']} logs: outcome")
    for ax, n in zip(axes[1:, 0], names):
        rows = [row for row in s["logs"] if n in row["estimates"]]
        x = np.arange(len(rows))
        val = np.array([row["estimates"][n]["value"] for row in rows])
        sig = np.array([row["estimates"][n]["sigma"] or 0.0 for row in rows])
        out = np.array([row["estimates"][n]["outlier"] for row in rows], dtype=bool)
        d = s["effects"][n]
        ax.errorbar(x[~out], val[~out], yerr=sig[~out], fmt="o", color="C0", label="estimate ± σ")
        if out.any():
            ax.errorbar(x[out], val[out], yerr=sig[out], fmt="o", color="C3", label="outlier")
        ax.axhline(d["median"], color="k", lw=0.8, label="fleet median")
        if d["mad"] > 0:
            band = Z_LIMIT * d["mad"] / 0.6745
            ax.axhspan(d["median"] - band, d["median"] + band, color="0.85", zorder=0, label="|robust z| <= 3.5")
        ax.set_xticks(x, [row["machine"] for row in rows], rotation=60, fontsize=7)
        ax.set_ylabel(n)
        ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()
