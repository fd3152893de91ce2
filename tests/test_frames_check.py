"""Sensor frames against the model (ssmm/data/frames_check.py): a yawed IMU and an odometry
of a frame below the base are found with their rotation and offset; a clean log, a
small mounting tilt and a real ground slope are not frame errors."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from derive.model import load_model
from ssmm.data import synth
from ssmm.data.frames_check import frame_findings, imu_frame, odometry_frame
from ssmm.data.logs import read_log


@pytest.fixture(scope="module")
def model():
    return load_model()


@pytest.fixture(scope="module")
def clean_log():
    return synth.make_log(synth.Scenario(duration=20.0, effects={}))


def test_a_clean_log_has_no_frame_error(model, clean_log):
    assert frame_findings(read_log(clean_log), model) == []


@pytest.mark.parametrize("yaw", [90.0, -30.0, 180.0])
def test_a_yawed_imu_is_found_with_its_rotation(model, clean_log, yaw):
    log = read_log(clean_log)
    R = Rotation.from_euler("z", yaw, degrees=True).as_matrix()
    log.acc = log.acc @ R                         # the IMU reads R^T f: its axes yawed by `yaw`
    f = imu_frame(log, model)
    assert f is not None and f["sensor"] == "imu"
    assert abs(((f["rpy_deg"][2] - yaw + 180) % 360) - 180) < 1.0, f     # the IMU's own yaw, within 1 deg
    assert f["misfit_after"] < 0.5 * f["misfit_before"]             # the rotation explains the misfit


def test_a_mounting_tilt_within_tolerance_is_not_a_frame_error(model, clean_log):
    log = read_log(clean_log)
    log.acc = log.acc @ Rotation.from_euler("y", 2.0, degrees=True).as_matrix()
    assert imu_frame(log, model) is None


def test_an_odometry_of_base_footprint_is_an_offset_not_a_ground(model, clean_log):
    log = read_log(clean_log)
    log.q[:, 2] -= 0.65
    f = odometry_frame(log, model)
    assert f is not None and f["offset_z"] == pytest.approx(-0.65, abs=0.01)
    log.q[:, 2] += 0.65 - 0.03                     # 3 cm: tyre deflection, not a frame
    assert odometry_frame(log, model) is None


def test_a_real_slope_is_not_a_frame_error(model):
    p = synth.make_log(synth.Scenario(duration=20.0, effects={"ground_slope": {"slope_x": 0.05, "slope_y": -0.03}}))
    assert frame_findings(read_log(p), model) == []
