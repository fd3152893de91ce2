"""A sweep's table (CSV; Parquet as well when pyarrow is installed) and its plots.

``runs.csv``: one row per run — run index, the swept values, the key figures
(ssmm/fleet/kpi.py), failed, error — floats as ``repr`` (exact), no timings (so
the same arguments give the same bytes, serial or distributed).  Plots:
``kpi_vs_<NAME>.png`` (every key figure against the swept value, failed runs
marked) and ``failure.png`` (the failure region over the first two swept values,
or along the one).
"""
from __future__ import annotations

import csv
import io
import math

import numpy as np

from .kpi import NAMES


def table_csv(rows: list[dict], axes: list[str]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["run", *axes, *NAMES, "failed", "error"])
    for r in rows:
        err = r.get("error")
        kp = ["" if err else repr(float(r[k])) for k in NAMES]
        w.writerow([r["run"], *[repr(float(r[a])) for a in axes], *kp, "" if err else int(r["failed"]), err or ""])
    return buf.getvalue()


def table_parquet(rows: list[dict], axes: list[str]) -> bytes | None:
    """The table as Parquet when pyarrow is installed (not a dependency), else None."""
    try:
        import pyarrow as pa  # lazy: Arrow only for the Parquet table
        import pyarrow.parquet as pq  # lazy: Arrow only for the Parquet table
    except ImportError:
        return None
    cols = {"run": [r["run"] for r in rows]}
    for a in axes:
        cols[a] = [float(r[a]) for r in rows]
    for k in NAMES:
        cols[k] = [math.nan if r.get("error") else float(r[k]) for r in rows]
    cols["failed"] = [None if r.get("error") else bool(r["failed"]) for r in rows]
    cols["error"] = [r.get("error") or "" for r in rows]
    buf = io.BytesIO()
    pq.write_table(pa.table(cols), buf)
    return buf.getvalue()


def _plt():
    import matplotlib  # lazy: Matplotlib only when plotting
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: after the backend is chosen
    return plt


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, metadata={"Software": None})
    _plt().close(fig)
    return buf.getvalue()


def _status(rows):
    ok = np.array([not r.get("error") and not r["failed"] for r in rows], dtype=bool)
    bad = np.array([bool(r.get("error")) or bool(r.get("failed")) for r in rows], dtype=bool)
    return ok, bad


def kpi_plot(rows: list[dict], axis: str, title: str) -> bytes:
    plt = _plt()
    fig, axs = plt.subplots(2, 3, figsize=(12, 6.5), squeeze=False)
    x = np.array([r[axis] for r in rows], dtype=float)
    ok, bad = _status(rows)
    for ax, k in zip(axs.ravel(), NAMES):
        y = np.array([math.nan if r.get("error") else r[k] for r in rows], dtype=float)
        order = np.argsort(x, kind="stable")
        ax.plot(x[order][ok[order]], y[order][ok[order]], "o", color="C0", ms=4, label="run")
        if bad.any():
            ax.plot(x[bad], y[bad], "x", color="C3", ms=6, label="failed")
        ax.set_xlabel(axis)
        ax.set_title(k, fontsize=9)
    axs[0, 0].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    return _png(fig)


def failure_plot(rows: list[dict], axes: list[str], title: str) -> bytes:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 5))
    ok, bad = _status(rows)
    x = np.array([r[axes[0]] for r in rows], dtype=float)
    y = (np.array([r[axes[1]] for r in rows], dtype=float) if len(axes) > 1
         else np.array([math.nan if r.get("error") else r["tipover_margin"] for r in rows], dtype=float))
    ax.scatter(x[ok], y[ok], c="C2", s=18, label="ok")
    ax.scatter(x[bad], y[bad], c="C3", marker="x", s=30, label="failed (diverged or tipped)")
    ax.set_xlabel(axes[0])
    ax.set_ylabel(axes[1] if len(axes) > 1 else "tipover_margin")
    ax.legend(fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    return _png(fig)
