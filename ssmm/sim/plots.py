"""PNG figures of simulation logs (matplotlib, Agg backend).

``plot_log(csv, out_dir)`` writes <stem>_trajectory.png (x-y path), <stem>_velocities.png
(base velocities in F1 and yaw rate), <stem>_arm.png (the manipulator's joint positions and
torques: every joint whose log has no fn_* column) and <stem>_normal_forces.png (fn per wheel).  ``plot_compare({label: csv}, out)``
overlays several logs (e.g. polygon vs continuous rim) in one figure.
"""
from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from ..transaction import write_atomic
from .log import read_log



def _joints(d: dict) -> tuple[list, list]:
    """(manipulator joints, wheels) of a log by column suffix: the wheels carry fn_*."""
    wheels = [c[3:] for c in d if c.startswith("fn_")]
    joints = [c[2:] for c in d if c.startswith("q_")]
    return [j for j in joints if j not in wheels], wheels


def _plt():
    import matplotlib  # lazy: Matplotlib only when plotting
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: after the backend is chosen
    return plt


def _save(fig, path: Path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, metadata={"Software": None})
    write_atomic(path, buf.getvalue())
    return path


def plot_log(csv: Path | str, out_dir: Path | str, title: str | None = None) -> list[Path]:
    plt = _plt()
    d = read_log(csv)
    out_dir = Path(out_dir)
    stem = Path(csv).stem
    title = title or stem
    t = d["t"]
    paths = []

    fig, ax = plt.subplots(figsize=(6, 5))
    ax.plot(d["x"], d["y"], lw=1.2)
    ax.plot(d["x"][:1], d["y"][:1], "go", label="start")
    ax.plot(d["x"][-1:], d["y"][-1:], "rs", label="end")
    ax.set_xlabel("x [m]"); ax.set_ylabel("y [m]"); ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3); ax.legend(); ax.set_title(f"{title}: trajectory of the F1 origin")
    paths.append(_save(fig, out_dir / f"{stem}_trajectory.png")); plt.close(fig)

    fig, axs = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for c in ("vx", "vy", "vz"):
        axs[0].plot(t, d[c], lw=0.8, label=c)
    axs[0].set_ylabel("velocity in F1 [m/s]"); axs[0].legend(ncol=3)
    for c in ("wx", "wy", "wz"):
        axs[1].plot(t, d[c], lw=0.8, label=c)
    axs[1].set_ylabel("angular velocity [rad/s]"); axs[1].legend(ncol=3)
    axs[2].plot(t, d["acc_z"], lw=0.6, label="acc_z")
    axs[2].set_ylabel("IMU specific force z [m/s²]"); axs[2].set_xlabel("t [s]")
    for a in axs:
        a.grid(True, alpha=0.3)
    axs[0].set_title(f"{title}: base velocities")
    paths.append(_save(fig, out_dir / f"{stem}_velocities.png")); plt.close(fig)

    arm, wheels = _joints(d)
    fig, axs = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for j in arm:
        axs[0].plot(t, d[f"q_{j}"], lw=1, label=j)
        axs[1].plot(t, d[f"tau_{j}"], lw=1, label=j)
    axs[0].set_ylabel("joint position [rad or m]")
    axs[1].set_ylabel("joint torque [N m or N]"); axs[1].set_xlabel("t [s]")
    for a in axs:
        a.grid(True, alpha=0.3)
    if arm:
        axs[0].legend(fontsize=7, ncol=3)
    axs[0].set_title(f"{title}: manipulator")
    paths.append(_save(fig, out_dir / f"{stem}_arm.png")); plt.close(fig)

    fig, axs = plt.subplots(max(len(wheels), 1), 1, figsize=(8, 2 * max(len(wheels), 1)), sharex=True,
                            sharey=True, squeeze=False)
    axs = axs[:, 0]
    for a, w in zip(axs, wheels):
        fn = d[f"fn_{w}"]
        a.plot(t, fn / 1e3, lw=0.6)
        share = float(np.mean(fn <= 0))
        a.set_ylabel(f"fn_{w} [kN]")
        a.text(0.99, 0.9, f"no load in {100 * share:.0f} % of samples", transform=a.transAxes,
               ha="right", va="top", fontsize=8)
        a.grid(True, alpha=0.3)
    axs[-1].set_xlabel("t [s]")
    axs[0].set_title(f"{title}: wheel normal forces")
    paths.append(_save(fig, out_dir / f"{stem}_normal_forces.png")); plt.close(fig)
    return paths


def plot_compare(logs: dict, out: Path | str, title: str = "polygon vs continuous rim") -> Path:
    """Overlay the first wheel's normal force, acc_z and vx of several logs {label: csv}."""
    plt = _plt()
    fig, axs = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for label, csv in logs.items():
        d = read_log(csv)
        fn = next(c for c in d if c.startswith("fn_"))
        axs[0].plot(d["t"], d[fn] / 1e3, lw=0.6, label=label)
        axs[1].plot(d["t"], d["acc_z"], lw=0.6, label=label)
        axs[2].plot(d["t"], d["vx"], lw=0.8, label=label)
    axs[0].set_ylabel("first wheel's fn [kN]"); axs[1].set_ylabel("acc_z [m/s²]"); axs[2].set_ylabel("vx [m/s]")
    axs[2].set_xlabel("t [s]")
    for a in axs:
        a.grid(True, alpha=0.3); a.legend(fontsize=8)
    axs[0].set_title(title)
    p = _save(fig, Path(out)); plt.close(fig)
    return p
