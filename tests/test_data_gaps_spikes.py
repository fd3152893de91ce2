"""Gaps and isolated spikes in measured logs (ssmm/data/logs.py): each reported in
one notice line that reaches ``ssmm residual`` / ``ssmm identify`` (stderr and the JSON),
left out of the fit and never interpolated; every stretch between gaps long enough for the
smoothing is used and processed on its own (ssmm/data/smoothing.py).

The spike test must flag nothing on clean logs: the synthetic logs (realistic sensor noise,
several manoeuvres) and a MuJoCo log hold genuine transients -- a wheel slipping, the
controller answering it, an impact -- that move several streams at once or come in trains."""
from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest

from derive.model import load_model
from ssmm.cli import main
from ssmm.data import log_gaps, logs as L
from ssmm.data import synth
from ssmm.data.identify import Settings, identify, public
from ssmm.data.logs import read_log
from ssmm.data.channels import channels
from ssmm.data.residual import residual_report
from ssmm.data.signals import prepare

DURATION = 31.0          # the logs tests/test_data_identify.py makes (cached)


def clean(effects=None, **kw):
    return synth.make_log(synth.Scenario(duration=DURATION, effects=effects or {}, **kw))


@pytest.fixture(scope="module")
def model():
    return load_model()


def rewrite(src, dst, keep=None, edits=()):
    """Copy the CSV `src` to `dst` keeping the rows where keep(t) holds and adding
    (row, column, delta) to single values (rows of the source file, 0 = first data row)."""
    lines = src.read_text().splitlines()
    head = lines[0].split(",")
    rows = [r.split(",") for r in lines[1:]]
    for i, col, delta in edits:
        j = head.index(col)
        rows[i][j] = repr(float(rows[i][j]) + delta)
    if keep is not None:
        rows = [r for r in rows if keep(float(r[0]))]
    dst.write_text(lines[0] + "\n" + "\n".join(",".join(r) for r in rows) + "\n")
    return dst


def run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


# three gaps; the stretch 20.5 .. 21 s (50 samples) is too short for the 0.41-s smoothing (123 samples)
def _gappy(t):
    return not (10.0 <= t < 12.0 or 20.0 <= t < 20.5 or 21.0 <= t < 22.0)


@pytest.fixture(scope="module")
def gap_log(tmp_path_factory):
    return rewrite(clean(), tmp_path_factory.mktemp("gaps") / "gaps.csv", keep=lambda t: _gappy(round(t, 6)))


def test_every_long_stretch_between_gaps_is_used(gap_log):
    log = read_log(gap_log)
    assert [hi - lo for lo, hi in log.stretches] == [1000, 800, 901]
    assert log.n == 2701 and log.duration == pytest.approx(9.99 + 7.99 + 9.0)
    assert not np.any((log.t > 20.0 - 1e-9) & (log.t < 22.0 - 1e-9))       # the short stretch is left out
    [note] = log.notices
    # the short stretch: the rows of 20.5 .. 20.99 s, lines counted in the gap file
    t = [float(r.split(",")[0]) for r in gap_log.read_text().splitlines()[1:]]
    lo = next(i for i, x in enumerate(t) if x >= 20.5 - 1e-9)
    assert note.startswith("gaps.csv: 3 gap(s) in the recording") and "2.01 s after line 1001 (t = 9.99 s)" in note
    assert "using 3 stretch(es) without a gap, lines 2..1001, 1002..1801, 1852..2752 (2701 of 2751 samples)" in note
    assert f"left out, shorter than 123 samples: lines {lo + 2}..{lo + 51}" in note
    assert "not interpolated" in note and note.count("\n") == 0


def test_the_residual_uses_both_sides_of_a_gap_and_nothing_across(gap_log, model):
    log = read_log(gap_log)
    sig = prepare(log, model)
    assert len(sig.t) == sum(hi - lo for lo, hi in log.stretches) == 2701
    assert list(sig.bounds) == [(0, 1000), (1000, 1800), (1800, 2701)]
    assert not np.any((sig.t > 9.99 + 1e-9) & (sig.t < 12.0 - 1e-9))
    assert not np.any((sig.t > 19.99 + 1e-9) & (sig.t < 22.0 - 1e-9))
    arm = channels(sig, model)["arm"]
    used = sig.t[arm.mask]
    for a, b in ((9.99, 12.0), (19.99, 22.0)):
        assert np.any(used <= a) and np.any(used >= b)                        # rows from both sides
    # the filter edges are cut at every stretch's ends (half a window, 20 samples)
    assert not sig.valid[980:1020].any() and sig.valid[979] and sig.valid[1020]
    # nothing reaches across a gap: the middle stretch alone gives the same numbers
    alone = prepare(log.slice(slice(1000, 1800)), model)
    np.testing.assert_array_equal(alone.vdot, sig.vdot[1000:1800])
    np.testing.assert_array_equal(alone.tau, sig.tau[1000:1800])
    np.testing.assert_array_equal(alone.shift(alone.acc_pred, 0.03), sig.shift(sig.acc_pred, 0.03)[1000:1800])
    np.testing.assert_array_equal(alone.lagged_wheel_torque(0.1), sig.lagged_wheel_torque(0.1)[1000:1800])
    rep = residual_report(log, model)
    assert rep["samples"] == 2701 and len(rep["stretches"]) == 3 and rep["notices"] == log.notices


def test_residual_cli_prints_the_gap_notice(gap_log):
    rc, out, err = run(["residual", str(gap_log)])
    assert rc == 0, err
    notes = [ln for ln in err.splitlines() if "gap(s)" in ln]
    assert len(notes) == 1 and notes[0].startswith("note: gaps.csv: 3 gap(s)")
    assert "2701 samples in 3 stretches between gaps" in out


def test_a_longer_window_leaves_out_the_stretches_it_cannot_smooth(gap_log, model):
    """--window 2.8 s needs 3 x 281 samples: only the first and last stretches qualify."""
    from ssmm.data.signals import Options
    log = read_log(gap_log, window=2.8)
    assert [hi - lo for lo, hi in log.stretches] == [1000, 901]
    assert "left out, shorter than 843 samples: lines 1002..1801, 1802..1851" in log.notices[0]
    sig = prepare(log, model, Options(window=2.8))
    assert list(sig.bounds) == [(0, 1000), (1000, 1901)]


# --- spikes ----------------------------------------------------------------------------------
SPIKES = [(1234, "q_arm", 0.05), (2077, "tau_fl", 5000.0)]     # 50 x the encoder noise; +5 kN m


@pytest.fixture(scope="module")
def spike_log(tmp_path_factory):
    return rewrite(clean(), tmp_path_factory.mktemp("spikes") / "spikes.csv", edits=SPIKES)


def test_injected_spikes_are_found_and_left_out(spike_log):
    base = read_log(clean())
    log = read_log(spike_log)
    assert log.n == base.n - 2 and len(log.stretches) == 3
    assert not np.isin(base.t[[1234, 2077]], log.t).any()          # the spikes' rows are left out
    assert [hi - lo for lo, hi in log.stretches] == [1234, 842, 1023]
    [note] = log.notices
    q = base.q[1234, 11] + 0.05
    assert note.startswith("spikes.csv: 2 isolated spike(s)") and "in q_arm (1), tau_fl (1)" in note
    assert f"the first at line 1236, column 'q_arm' = {q:.6g}" in note and "left out of the fit" in note


def test_every_column_finds_a_spike_of_fifty_times_its_noise():
    """One sample off by 50 x the sensor's noise (a torque by 5 kN m), one column at a time, at
    instants while the driving goes on.  (Not flagged by design: a spike within one sample of
    another stream's transient or within 0.25 s of the column's own -- about 15 % of the instants
    of these manoeuvres.)"""
    raw = {}
    read_log(clean(), raw=raw)
    t, n = raw["t"], len(raw["t"])
    noise = synth.Noise()
    size = {"x": noise.pos, "q_arm": noise.joint, "q_rl": noise.joint, "wz": noise.omega, "vx": noise.vel,
            "dq_arm": noise.joint_rate, "dq_fr": noise.joint_rate, "tau_arm": noise.tau_abs * 20,
            "tau_rr": noise.tau_abs * 20, "acc_y": noise.acc}
    for k, (c, s) in enumerate(size.items()):
        cols = {c2: raw[c2] for c2 in L.STATE_COLUMNS[1:] + L.IMU_COLUMNS}
        cols[c] = cols[c].copy()
        i = 333 + 271 * k
        cols[c][i] += 50 * s
        assert [(r, c2) for r, c2, *_ in log_gaps.find_spikes(t, cols, [(0, n)])] == [(i, c)], c


def test_steps_are_not_spikes(tmp_path):
    """A step (an impact, a load picked up) in the arm torque and a joint angle is no spike."""
    src = clean()
    lines = src.read_text().splitlines()
    head = lines[0].split(",")
    ja, jq = head.index("tau_arm"), head.index("q_rl")
    rows = [r.split(",") for r in lines[1:]]
    for r in rows[1500:]:
        r[ja] = repr(float(r[ja]) + 3000.0)
        r[jq] = repr(float(r[jq]) + 0.5)
    p = tmp_path / "step.csv"
    p.write_text(lines[0] + "\n" + "\n".join(",".join(r) for r in rows) + "\n")
    log = read_log(p)
    assert log.notices == [] and log.breaks == ()


@pytest.mark.parametrize("kw", [
    {},
    {"effects": {"arm_viscous_friction": {"b": 1500.0}}, "arm_profile": "triangle"},
    {"effects": {"drive_lag": {"T": 0.08}}},
    {"effects": {"ground_slope": {"slope_x": 0.05, "slope_y": -0.03}}},
    {"effects": {"payload": {"mass": 300.0}}},
    {"cycle": [(d, 0.4 * wl, 0.4 * wr) for d, wl, wr in synth.CYCLE], "arm_scale": 0.5, "seed": 12},
], ids=["nominal", "triangle", "drive_lag", "slope", "payload", "slow"])
def test_clean_synthetic_logs_have_no_spikes(kw):
    """Realistic sensor noise (the generator's default), several manoeuvres, with and without
    the IMU columns: not one sample flagged."""
    raw = {}
    log = read_log(clean(**kw), raw=raw)
    assert log.notices == [] and log.breaks == ()
    cols = {c: raw[c] for c in L.STATE_COLUMNS[1:]}
    assert log_gaps.find_spikes(raw["t"], cols, [(0, len(raw["t"]))]) == []


def test_a_mujoco_log_has_no_spikes(tmp_path):
    """The MuJoCo engine's mixed scenario with sensor noise (wheels slipping and landing, the
    controller answering): not one sample flagged."""
    out = tmp_path / "mj.csv"
    rc, _, err = run(["simulate", "--engine", "mujoco", "--scenario", "mixed", "--sensor-noise", "--seed", "1",
                      "--duration", "30", "--out", str(out), "--no-progress"])
    assert rc == 0, err
    assert read_log(out).notices == []


def test_a_transient_of_several_streams_and_a_train_of_impacts_are_no_spikes(monkeypatch):
    """What a machine does, not a sensor fault: a wheel landing moves the three IMU axes and the
    wheel's rate in one sample; contact impacts dip acc_z for one sample every 90 ms.  Neither is
    flagged -- though the per-column test alone flags both: without the first veto (other
    streams moving within one sample) the landing, without the second (alone in its column for
    0.25 s) the train."""
    raw = {}
    read_log(clean(), raw=raw)
    t, n, noise = raw["t"], len(raw["t"]), synth.Noise()
    base = {c: raw[c].copy() for c in L.STATE_COLUMNS[1:] + L.IMU_COLUMNS}
    landing, train = dict(base), dict(base)
    i = 1601
    for c in ("acc_x", "acc_y", "acc_z"):
        landing[c] = landing[c].copy()
        landing[c][i] += 50 * noise.acc
    landing["dq_fl"] = landing["dq_fl"].copy()
    landing["dq_fl"][i] += 50 * noise.joint_rate
    train["acc_z"] = train["acc_z"].copy()
    rows = np.arange(1400, 1500, 9)                                # every 90 ms for 1 s
    train["acc_z"][rows] -= 50 * noise.acc
    whole = [(0, n)]
    assert log_gaps.find_spikes(t, landing, whole) == [] and log_gaps.find_spikes(t, train, whole) == []
    with monkeypatch.context() as m:
        m.setattr(log_gaps, "MOVING_MIN", 99)
        assert i in {r for r, c, *_ in log_gaps.find_spikes(t, landing, whole) if c.startswith("acc_")}
    with monkeypatch.context() as m:
        m.setattr(log_gaps, "SPIKE_ALONE", 0.0)
        assert {r for r, c, *_ in log_gaps.find_spikes(t, train, whole) if c == "acc_z"} & set(rows)


def test_identify_reports_the_spikes_in_its_output_and_json(spike_log, tmp_path):
    rc, out, err = run(["identify", str(spike_log), "--json", "--bootstrap", "20"])
    assert rc == 0, err
    res = json.loads(out)
    [note] = [ln for ln in err.splitlines() if "spike" in ln]
    assert note == "note: " + res["notices"][0] and "2 isolated spike(s)" in note
    assert res["outcome"] == "no_significant_effect"


def test_identification_with_gaps_and_spikes_finds_what_the_clean_log_finds(tmp_path, model):
    """The same effect, the same value within its uncertainty, with the gap windows and the
    spikes left out; on the clean log read_log changes nothing (no notices, one stretch, so
    the JSON carries no notices key)."""
    src = clean({"arm_viscous_friction": {"b": 1500.0}})
    st = Settings(bootstrap=50)
    base = read_log(src)
    assert base.notices == [] and base.breaks == ()
    ref = public(identify(base, model, st))
    assert "notices" not in ref and ref["outcome"] == "effect_found"
    p = rewrite(src, tmp_path / "both.csv", keep=lambda t: not 8.0 <= round(t, 6) < 10.0,
                edits=[(1500, "tau_arm", 5000.0), (2500, "dq_arm", 0.5)])
    log = read_log(p)
    assert len(log.notices) == 2 and len(log.stretches) == 4
    res = public(identify(log, model, st))
    assert res["outcome"] == "effect_found" and [e["id"] for e in res["effects"]] == ["arm_viscous_friction"]
    b, b0 = res["effects"][0]["parameters"]["b"], ref["effects"][0]["parameters"]["b"]
    assert abs(b - b0) < 3 * res["effects"][0]["uncertainty"]["b"] and abs(b - 1500.0) < 150.0
    assert res["notices"] == log.notices
