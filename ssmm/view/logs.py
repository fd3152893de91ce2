"""A log read for one model, for the commands that draw or re-publish it (``ssmm view``,
``ssmm bag export``): the joints' columns are named as ssmm/sim/log.py names them
(``columns(model.joint_names, model.drive.wheels)``: q_<joint>, dq_<joint>, tau_<joint>,
fn_<wheel>; ``wheel_`` dropped from a name).

A log in the measured-log schema (the built-in CAT 262C's columns) or a ROS 2 bag goes
through the measured-log reader (ssmm/data/logs.py: gaps, spikes, plausibility); a log of
another machine is checked for the base's columns and those of the model's joints it has
(present in threes, finite, time increasing) and read as written.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from derive.validate import did_you_mean

from ..data.errors import LogError
from ..data.log_format import IMU_COLUMNS, STATE_COLUMNS
from ..data.log_source import source_for
from ..data.log_sidecar import read_meta
from ..data.logs import Log, read_log
from ..sim.log import BASE_COLUMNS, short

MEASURED_JOINTS = tuple(c[2:] for c in STATE_COLUMNS if c.startswith("q_"))   # the reader's q_* order


@dataclass
class ModelLog:
    log: Log
    joints: tuple            # the column suffix of each joint entry of log.q[:, 7:], log.v[:, 6:], log.tau


def _header(path: Path) -> list[str]:
    try:
        with open(path, encoding="utf-8") as fh:
            return [h.strip() for h in fh.readline().split(",")]
    except (OSError, UnicodeDecodeError) as exc:
        raise LogError(f"{path}: cannot read: {exc.__class__.__name__}") from None


def read_model_log(path, model, min_samples: int = 2, raw: dict | None = None,
                   every_joint: bool = False, topic_map=None) -> ModelLog:
    """The log at ``path`` for ``model`` (see the module docstring); ``raw`` receives every
    column as written; ``every_joint``: a joint of the model without its columns is an error;
    ``topic_map``: a bag's topic map (ssmm/bag), its joints those of ``model``."""
    path = Path(path)
    if source_for(path, topic_map) is not None:      # a bag (ssmm/bag registers it): through its importer
        log = read_log(path, min_samples=min_samples, raw=raw, topic_map=topic_map, model=model)
        return ModelLog(log, log.layout.joints)
    if not path.is_file() or set(STATE_COLUMNS) <= set(_header(path)):
        got = ModelLog(read_log(path, min_samples=min_samples, raw=raw), MEASURED_JOINTS)
    else:
        got = _read_columns(path, model, min_samples, raw)
    missing = [short(n) for n in model.joint_names if short(n) not in got.joints]
    if every_joint and missing:
        raise LogError(f"{path}: missing column 'q_{missing[0]}' (model {model.name}'s joint "
                       f"{model.joint_names[[short(n) for n in model.joint_names].index(missing[0])]})")
    return got


def _read_columns(path: Path, model, min_samples: int, raw: dict | None) -> ModelLog:
    """A log of another machine: the base's columns, the model's joints it has, fn_*, acc_*."""
    header = _header(path)
    for c in BASE_COLUMNS:
        if c not in header:
            raise LogError(f"{path}: missing column {c!r}{did_you_mean(c, header, cutoff=0.5)}")
    joints = tuple(j for j in (short(n) for n in model.joint_names)
                   if all(f"{p}_{j}" in header for p in ("q", "dq", "tau")))
    try:
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except ValueError as exc:
        raise LogError(f"{path}: not a table of numbers ({str(exc).splitlines()[0]})") from None
    if data.shape[1] != len(header):
        raise LogError(f"{path}: {data.shape[1]} values a row, {len(header)} columns in the header")
    cols = {h: data[:, i] for i, h in enumerate(header)}
    if raw is not None:
        raw.update(cols)
    need = BASE_COLUMNS + [f"{p}_{j}" for p in ("q", "dq", "tau") for j in joints]
    _check(path, cols, need, min_samples)
    q = np.stack([cols[c] for c in BASE_COLUMNS[1:8]] + [cols[f"q_{j}"] for j in joints], axis=1)
    q[:, 3:7] /= np.linalg.norm(q[:, 3:7], axis=1, keepdims=True)
    v = np.stack([cols[c] for c in BASE_COLUMNS[8:14]] + [cols[f"dq_{j}"] for j in joints], axis=1)
    tau = np.stack([cols[f"tau_{j}"] for j in joints], axis=1) if joints else np.zeros((len(data), 0))
    acc = np.stack([cols[c] for c in IMU_COLUMNS], axis=1) if all(c in cols for c in IMU_COLUMNS) else None
    extra = {c: x for c, x in cols.items() if c.startswith("fn_")}
    return ModelLog(Log(path, cols["t"].copy(), q, v, tau, acc, read_meta(path), [], extra), joints)


def _check(path: Path, cols: dict, need: list, min_samples: int) -> None:
    n = len(cols["t"])
    if n < min_samples:
        raise LogError(f"{path}: too few samples: {n} rows (at least {min_samples} needed)")
    for c in need:
        bad = ~np.isfinite(cols[c])
        if bad.any():
            k = int(np.argmax(bad))
            raise LogError(f"{path}: line {k + 2}, column {c!r}: not a finite number ({float(cols[c][k])!r})")
    dt = np.diff(cols["t"])
    if (dt <= 0).any():
        k = int(np.argmax(dt <= 0)) + 1
        raise LogError(f"{path}: line {k + 2}, column 't': time {float(cols['t'][k])!r} does not increase")
