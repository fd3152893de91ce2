"""The identification's evidence checks (ssmm/data/evidence.py): a misplaced sensor frame is a
sensor-frame artifact with its rotation or offset, never physics; a clipped IMU or a saturated
torque is a data-quality finding, never an IMU bias; dropped rows are counted and reported; an
effect found on the channels that remain is still found."""
from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from derive.model import load_model
from ssmm.cli import main
from ssmm.data import synth
from ssmm.data.identify import identify, public
from ssmm.data.logs import read_log, write_log

DURATION = 30.0


@pytest.fixture(scope="module")
def model():
    return load_model()


@pytest.fixture(scope="module")
def clean():
    return synth.make_log(synth.Scenario(duration=DURATION, effects={}))


def _yawed(log, deg=90.0):
    log.acc = log.acc @ Rotation.from_euler("z", deg, degrees=True).as_matrix()    # IMU axes yawed by deg
    return log


def test_a_yawed_imu_is_a_sensor_frame_artifact_not_unexplained_imu(model, clean):
    out = public(identify(_yawed(read_log(clean)), model))
    assert out["outcome"] == "sensor_artifact", out
    assert out["effects"] == [] and out["unexplained"] == []
    (f,) = out["sensor_frames"]
    assert f["sensor"] == "imu" and abs(f["rpy_deg"][2] - 90.0) < 1.0, f      # the IMU frame's own yaw
    assert {"imu_x", "imu_y", "imu_z"} <= set(out["left_out"])
    assert all("sensor frame" in out["left_out"][c] for c in ("imu_x", "imu_y", "imu_z"))
    assert not any(c.startswith("imu") for c in out["rmse_before"])


def test_an_odometry_of_base_footprint_is_an_offset_not_a_ground_slope(model, clean):
    log = read_log(clean)
    log.q[:, 2] -= 0.65
    out = public(identify(log, model))
    assert out["outcome"] == "sensor_artifact", out
    assert all(e["id"] != "ground_slope" for e in out["effects"])
    (f,) = out["sensor_frames"]
    assert f["sensor"] == "odometry" and f["offset_z"] == pytest.approx(-0.65, abs=0.01)
    assert "contact_height" in out["left_out"] and "contact_height" not in out["rmse_before"]


def test_an_effect_on_the_other_channels_is_still_found_beside_the_frame(model):
    log = _yawed(read_log(synth.make_log(synth.Scenario(duration=DURATION,
                                                         effects={"rolling_resistance": {"f_rr": 0.03}}))))
    out = public(identify(log, model))
    assert out["outcome"] == "effect_found" and [e["id"] for e in out["effects"]] == ["rolling_resistance"], out
    assert abs(out["effects"][0]["parameters"]["f_rr"] - 0.03) < 0.003
    assert [f["sensor"] for f in out["sensor_frames"]] == ["imu"]


def test_an_imu_clipping_at_one_g_is_data_quality_not_imu_bias(model, clean):
    log = read_log(clean)
    log.acc[:, 2] = np.minimum(log.acc[:, 2], 9.80665)
    share = float(np.mean(log.acc[:, 2] == 9.80665))
    assert share > 0.3
    out = public(identify(log, model))
    assert out["outcome"] == "data_quality", out
    assert all(e["id"] != "imu_bias" for e in out["effects"])
    (f,) = [x for x in out["data_quality"] if x["id"] == "clipping"]
    assert f["column"] == "acc_z" and f["share"] == pytest.approx(share)
    assert "imu_z" in out["left_out"] and "imu_x" in out["rmse_before"]


def test_a_pinned_torque_stream_is_reported_and_its_samples_are_left_out(model, clean):
    log = read_log(clean)
    k = list(model.joint_names).index("arm")
    lim = float(np.quantile(log.tau[:, k], 0.9))
    log.tau[:, k] = np.minimum(log.tau[:, k], lim)          # the torque sensor pinned at a constant
    res = identify(log, model)
    out = public(res)
    assert out["outcome"] == "no_significant_effect" and out["effects"] == [], out
    (f,) = [x for x in out["data_quality"] if x["id"] == "saturated_torque"]
    assert not f["effort_limit"]
    assert f["column"] == "tau_arm" and f["share"] == pytest.approx(np.mean(log.tau[:, k] == lim))
    # the pinned samples are not in the arm channel (nor a smoothing window around them)
    D = res["_design"]
    t_pinned = log.t[log.tau[:, k] == lim]
    used = D.sig.t[D.chans["arm"].mask]
    assert np.min(np.abs(used[:, None] - t_pinned[None, :])) > 0.1


def test_dropped_rows_are_counted_and_reported_not_silently_resampled(tmp_path, model, clean, capsys):
    log = read_log(clean)
    keep = np.ones(log.n, bool)
    keep[np.random.default_rng(3).choice(np.arange(10, log.n - 10), log.n // 100, replace=False)] = False
    p = write_log(tmp_path / "dropped.csv", log.t[keep], log.q[keep], log.v[keep], log.tau[keep], log.acc[keep])
    assert main(["identify", str(p), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["outcome"] == "no_significant_effect", out            # dropped rows alone are no finding
    (d,) = out["data_quality"]
    assert d["id"] == "dropped_rows" and d["rows"] == int((~keep).sum())
    assert main(["identify", str(p)]) == 0
    text = capsys.readouterr().out
    assert f"data quality: {d['rows']} row(s) dropped" in text


def test_the_cli_report_and_json_name_the_frame(tmp_path, model, clean, capsys):
    log = _yawed(read_log(clean))
    p = write_log(tmp_path / "yawed.csv", log.t, log.q, log.v, log.tau, log.acc)
    assert main(["identify", str(p), "--report", str(tmp_path / "rep")]) == 0
    text = capsys.readouterr().out
    assert text.splitlines()[0] == "outcome: sensor_artifact"
    assert "sensor frame (imu): the IMU's axes are rotated 90.0 deg" in text
    rep = (tmp_path / "rep" / "README.md").read_text()
    assert "**outcome: sensor_artifact**" in rep and "sensor frame (imu)" in rep
    assert main(["identify", str(p), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["sensor_frames"][0]["sensor"] == "imu"
