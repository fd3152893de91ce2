"""PNG figures of a closed-loop run (matplotlib, Agg): reference vs actual path,
manipulator joints, wheel normal loads, solve times, tracking error, disturbance estimate —
one file, six panels."""
from __future__ import annotations

import io
import textwrap
from pathlib import Path

import numpy as np

from ..transaction import write_atomic


def _joints(a, mpc, t, ref, rows, cols):
    """Each manipulator joint against its reference (dashed), its limits dotted."""
    for i, j in enumerate(mpc.lay.joints):
        a.plot(t, ref[:, 5 + i], f"C{i}--", lw=1)
        a.plot(t, rows[:, cols.joint_q(j.name)], f"C{i}", label=f"{j.name} [{j.unit}] (plant; dashed: reference)")
        for b in (j.lower, j.upper):
            if np.isfinite(b):
                a.axhline(b, color=f"C{i}", lw=0.8, ls=":")
    a.set_xlabel("t [s]")
    a.set_ylabel("joint position (dotted: limits)")
    a.legend(loc="best", fontsize=8)
    a.set_title("manipulator")


def plot_result(res, out_dir: Path) -> dict:
    import matplotlib  # lazy: Matplotlib only when plotting
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: after the backend is chosen
    task, rows, steps, cols = res.task, res.rows, res.steps, res.layout
    mpc = res.extra["mpc"]
    px, py = rows[:, cols.base("x")], rows[:, cols.base("y")]
    t = rows[:, 0]
    ref = mpc.reference(t)
    fig, ax = plt.subplots(3, 2, figsize=(12, 12))
    a = ax[0, 0]
    tt = np.linspace(0, max(task.duration, t[-1] if len(t) else 0), 400)
    rr = mpc.reference(tt)
    a.plot(rr[:, 0], rr[:, 1], "k--", lw=1, label="reference")
    a.plot(px, py, "C0", lw=1.5, label="F1 origin (plant)")
    a.set_xlabel("x [m]")
    a.set_ylabel("y [m]")
    a.axis("equal")
    a.legend(loc="best")
    a.set_title("path")
    _joints(ax[0, 1], mpc, t, ref, rows, cols)
    L = task.limits
    a = ax[1, 0]
    ts = np.array([s["t"] for s in steps])
    fa = np.array([s["fn_avg"] for s in steps]) if steps else np.zeros((0, len(cols.wheel_bodies)))
    for i, (w, c) in enumerate(zip(cols.columns()[-len(cols.wheel_bodies):], cols.wheel_fn)):
        a.plot(t, rows[:, c], f"C{i}", lw=0.4, alpha=0.35)
        if len(fa):
            a.step(ts, fa[:, i], f"C{i}", where="post", lw=1.3, label=f"{w} (mean over a step)")
    a.axhline(L.load_margin, color="r", lw=1, ls="--", label="load margin")
    a.set_xlabel("t [s]")
    a.set_ylabel("wheel normal load [N]")
    if len(fa):
        a.set_ylim(-0.05 * fa.max(), 1.4 * fa.max())
    a.legend(loc="best", fontsize=7)
    a.set_title("wheel loads (thin: instantaneous, 100 Hz samples)")
    a = ax[1, 1]
    sm = np.array([s["solve_ms"] for s in steps])
    st = np.array([s["status"] for s in steps])
    a.plot(ts, sm, "C0.", ms=3, label="solve time (wall)")
    a.plot(ts, [s["cpu_ms"] for s in steps], "C2.", ms=2, alpha=0.6, label="step (process CPU)")
    bad = st > 0
    if bad.any():
        a.plot(ts[bad], sm[bad], "rx", label="reused plan / safe fallback")
    a.axhline(1e3 * res.summary["dt_s"], color="k", lw=0.8, ls=":", label="sample time")
    a.set_xlabel("t [s]")
    a.set_ylabel("ms")
    a.legend(loc="best", fontsize=8)
    a.set_title(f"solver {res.summary['solver']}, N = {res.summary['horizon']}, dt = {res.summary['dt_s']} s")
    a = ax[2, 0]
    err = np.hypot(px - ref[:, 0], py - ref[:, 1])
    a.plot(t, 100 * err, "C0")
    a.set_xlabel("t [s]")
    a.set_ylabel("cm")
    a.set_title(f"tracking error |F1 origin - reference| (rms {100 * res.summary['tracking_rms_m']:.1f} cm)")
    a = ax[2, 1]
    if steps:
        a.step(ts, [s["dist_fx"] for s in steps], "C0", where="post", label="f_x [N]")
        a.step(ts, [s["dist_fy"] for s in steps], "C1", where="post", label="f_y [N]")
        a.step(ts, [s["dist_mz"] for s in steps], "C2", where="post", label="m_z [N m]")
    a.axhline(0, color="k", lw=0.5)
    a.set_xlabel("t [s]")
    a.legend(loc="best", fontsize=8)
    a.set_title(f"disturbance estimate on the base (gain {res.summary['disturbance_gain']:g})")
    fig.suptitle(textwrap.fill(f"ssmm mpc: {task.name} — {res.plant_description}", 130), fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, metadata={"Software": None})
    plt.close(fig)
    p = Path(out_dir) / f"{task.name}_mpc.png"
    write_atomic(p, buf.getvalue())
    return {"plot": p}
