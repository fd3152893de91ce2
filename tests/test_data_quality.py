"""Sensor limits and lost rows are data-quality findings (ssmm/data/quality.py): an IMU
clipping at 1 g, a torque pinned at its effort limit, 1 % dropped rows — each found with its
size; a clean log has none."""
from __future__ import annotations

import numpy as np
import pytest

from derive.model import load_model
from ssmm.data import quality, synth
from ssmm.data.logs import read_log


@pytest.fixture(scope="module")
def clean():
    return synth.make_log(synth.Scenario(duration=20.0, effects={}))


def test_a_clean_log_has_no_finding(clean):
    assert quality.findings(read_log(clean), load_model()) == []


def test_an_imu_clipping_at_one_g_is_found_and_masked(clean):
    log = read_log(clean)
    g = 9.80665
    z = np.minimum(log.acc[:, 2], g)              # acc_z reads ~g at rest: clipped at 1 g
    f = quality.clipping("acc_z", z)
    assert f is not None and f["limit"] == g and f["share"] == pytest.approx(np.mean(z == g)), f
    assert f["share"] > 0.2
    assert quality.clipped_mask(z, f).sum() == f["samples"]
    assert quality.clipping("acc_z", log.acc[:, 2]) is None                 # the measured one is not


def test_a_torque_at_its_effort_limit_is_saturated():
    t = np.linspace(0, 10, 1001)
    tau = np.clip(3000 * np.sin(t), -2000, 2000)
    s = quality.saturation("tau_x", tau, 2000.0)
    assert s is not None and s["share"] == pytest.approx(np.mean(np.abs(tau) == 2000), abs=1e-12)
    assert quality.saturation("tau_x", 1500 * np.sin(t), 2000.0) is None


def test_dropped_rows_are_counted(clean):
    log = read_log(clean)
    keep = np.ones(log.n, dtype=bool)
    rng = np.random.default_rng(1)
    drop = rng.choice(np.arange(10, log.n - 10), size=log.n // 100, replace=False)
    keep[drop] = False
    d = quality.dropped_rows(log.t[keep])
    runs = np.diff(np.flatnonzero(np.diff(np.concatenate([[1], keep.astype(int), [1]])) != 0))[::2]
    assert d is not None and d["rows"] == len(drop) and d["holes"] == len(runs)
    assert "dropped" in quality.describe(d) and quality.dropped_rows(log.t) is None


def test_a_constant_column_is_not_clipped():
    """A noise-free log's zero axis (round-off around one value) has no range to clip."""
    x = 8.7e-12 + 1e-20 * np.sin(np.arange(3000))
    assert quality.clipping("acc_y", x) is None
    y = 2.0 + 1e-13 * np.sin(np.arange(3000))
    assert quality.clipping("acc_y", y) is None
    assert quality.clipping("acc_y", np.r_[np.full(3000, 2.0), 2.5]) is not None     # a range, sitting at its minimum
    rest = np.r_[np.zeros(500), 100 + np.sin(np.arange(1000))]          # a torque off at rest, then driving
    assert quality.clipping("tau", rest) is None and quality.clipping("tau", rest - 5.0) is not None


def test_a_torque_at_the_effort_limit_is_told_from_a_pinned_stream():
    t = np.linspace(0, 10, 1001)
    at_limit = quality.saturation("tau_x", np.clip(3000 * np.sin(t), -2000, 2000), 2000.0)
    pinned = quality.saturation("tau_x", np.minimum(3000 * np.sin(t), 1234.5), 2000.0)
    assert at_limit["effort_limit"] and not pinned["effort_limit"] and pinned["limit"] == 1234.5
    assert "effort limit" in quality.describe(at_limit) and "not data" in quality.describe(pinned)
