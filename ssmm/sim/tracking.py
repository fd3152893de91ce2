"""Did the controller do what it was asked?  A check of a run against its control program
(ssmm/sim/integrate.py ``Program``), per joint over the logged rows:

* saturation: the share of rows with |tau| at its limit (limit > 0); more than
  ``SATURATED_SHARE`` of the run is "saturates most of the time";
* tracking: the rms of the error to the joint's own targets -- the angle (or position)
  target when kp > 0, the rate target when kd > 0, the worse of the two -- against the
  target's largest magnitude over the run (at least ``FLOOR`` rad, m, rad/s or m/s; a short
  run's ramp start, where a P loop lags, stays below it); an error above ``MISS_RATIO`` of
  it "misses the commanded motion by far".

``warning`` makes the one line ``ssmm simulate`` prints on stderr and keeps in the log's
sidecar (LOG.json, key "notes"; ``write_note``).
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .log import sidecar_name
from ..transaction import write_atomic

SATURATED_SHARE = 0.5
MISS_RATIO = 0.5
FLOOR = {"position": 0.1, "speed": 0.5}
AT_LIMIT = 1.0 - 1e-9
PREFIX = "warning: the controller "


@dataclass(frozen=True)
class JointCheck:
    joint: str
    saturated: float           # share of rows at the torque limit (0 without a limit)
    kind: str                  # "position", "speed" or "" (torque only: nothing to track)
    error: float               # rms tracking error (rad, m, rad/s or m/s)
    scale: float               # the target's largest magnitude (at least FLOOR)

    @property
    def misses(self) -> bool:
        return bool(self.kind) and self.error > MISS_RATIO * self.scale

    @property
    def saturates(self) -> bool:
        return self.saturated > SATURATED_SHARE


def _at(tab, t):
    if tab is None:
        return np.zeros_like(t)
    return np.full_like(t, tab[1][0]) if len(tab[0]) == 1 else np.interp(t, tab[0], tab[1])


def check(program, traj, joint_names) -> list[JointCheck]:
    """Per controlled joint of the run ``traj`` (a Trajectory) under ``program``."""
    if len(traj.t) == 0:
        return []
    t, out = np.asarray(traj.t, dtype=float), []
    for j, name in enumerate(joint_names):
        kp, kd, limit, _ = program.gains[j]
        ff, qref, vref = program.tables[j]
        if not (kp or kd or ff is not None):
            continue
        tau = traj.tau[:, j]
        sat = float(np.mean(np.abs(tau) >= AT_LIMIT * limit)) if limit > 0 else 0.0
        kind, err, scale = "", 0.0, 0.0
        for k, tab, got in (("position", qref if kp else None, traj.q[:, 7 + j]),
                            ("speed", vref if kd else None, traj.v[:, 6 + j])):
            if tab is None:
                continue
            ref = _at(tab, t)
            e = float(np.sqrt(np.mean((ref - got) ** 2)))
            sc = max(float(np.max(np.abs(ref))), FLOOR[k])
            if not kind or e / sc > err / scale:            # the worse of the two
                kind, err, scale = k, e, sc
        out.append(JointCheck(name, sat, kind, err, scale))
    return out


def warning(checks: list[JointCheck], most: int = 3) -> str | None:
    """One line naming the joints whose controller saturates or misses its target, or None."""
    sat = [c for c in checks if c.saturates]
    miss = [c for c in checks if c.misses]
    if not sat and not miss:
        return None
    parts = []
    if sat:
        parts.append("saturates (|tau| at its limit) " + ", ".join(f"{c.joint} {c.saturated:.0%}" for c in sat[:most])
                     + (f" (+{len(sat) - most} more)" if len(sat) > most else "") + " of the run")
    if miss:
        parts.append("misses its target: " + ", ".join(
            f"{c.joint} by {c.error:.3g} rms (target up to {c.scale:.3g})" for c in miss[:most])
            + (f" (+{len(miss) - most} more)" if len(miss) > most else ""))
    return PREFIX + "; ".join(parts) + "; set the control's gains or limits (defaults from the " \
        "model: ssmm/sim/gains.py)"



NOTE_KEYS = {"scenario", "notes"}


def sidecar(log: Path) -> Path:
    """The JSON sidecar of a log (ssmm/sim/log.py ``sidecar_name``)."""
    return sidecar_name(log)


def write_note(log, scenario: str, note: str | None) -> Path | None:
    """Keep the run's warning in the log's sidecar (other keys of an existing one kept); without
    a warning, remove a note an earlier run left there (a sidecar holding only that: deleted)."""
    side = sidecar(Path(log))
    try:
        meta = json.loads(side.read_text(encoding="utf-8")) if side.is_file() else {}
    except (OSError, ValueError):
        meta = None                       # not ours to rewrite
    if not isinstance(meta, dict):
        return None
    ours = str(meta.get("notes", "")).startswith(PREFIX)
    if note is None:
        if not ours:
            return None
        if set(meta) <= NOTE_KEYS:
            side.unlink()
            return None
        meta.pop("notes")
    else:
        meta.update(scenario=scenario, notes=note)
    write_atomic(side, json.dumps(meta, indent=1, sort_keys=True) + "\n")
    return side
