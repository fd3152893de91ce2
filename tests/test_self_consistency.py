"""Self-consistency of the data loop: a log simulated from a model file and identified
against the same model file names no effect — noise-free (as ``ssmm simulate`` writes it)
and with the default sensor noise (``--sensor-noise``) — for the built-in machine and every
example machine (models/examples/: six wheels, a telescopic loader, the Husky with a UR5) on
straight, turn_in_place and the 40-s mixed manoeuvre, and for the paper's machine (32-point
polygon rims) on the mixed manoeuvre, where the channels its wheel geometry makes unusable
are left out and named (never read as an effect). ``no_significant_effect`` where every
effect of the library was observable; ``inconclusive``, naming the effects only the left-out
channels would show, for the paper's machine (contact and IMU channels) — unchecked is not
clean."""
import json

import pytest

from derive.model import BUILTIN_MODELS, DEFAULT_MODEL, load_model
from ssmm.cli import main

PAPER = BUILTIN_MODELS / "cat262c_paper.toml"
EXAMPLES = [BUILTIN_MODELS / "examples" / f"{n}.toml" for n in ("six_wheel", "loader_telescopic", "husky_ur5")]
# every shipped machine on three standard scenarios (the paper's machine on the mixed one)
CASES = [(m, s, d) for m in (DEFAULT_MODEL, *EXAMPLES)
         for s, d in (("straight", 30.0), ("turn_in_place", 30.0), ("mixed", None))] + [(PAPER, "mixed", None)]
# the effects of the library that only a machine's left-out channels show (evidence.unobservable)
UNSEEN = {PAPER: {"rolling_resistance", "aero_drag", "drive_lag", "friction_change", "ground_slope", "imu_bias",
                  "time_offset", "turning_resistance", "wheel_radius"}}


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """(model, scenario, noise) -> log path, simulated once per module."""
    d = tmp_path_factory.mktemp("selfcons")
    cache = {}

    def get(model, scenario, duration, noisy):
        key = (model, scenario, noisy)
        if key not in cache:
            out = d / f"{model.stem}_{scenario}_{'noisy' if noisy else 'clean'}.csv"
            argv = ["simulate", "--model", str(model), "--scenario", scenario, "--out", str(out),
                    "--no-progress"] + (["--duration", str(duration)] if duration else []) \
                + (["--sensor-noise", "--seed", "3"] if noisy else [])
            assert main(argv) == 0
            cache[key] = out
        return cache[key]
    return get


def _identify(log, model, capsys):
    capsys.readouterr()
    assert main(["identify", str(log), "--model", str(model), "--json"]) == 0
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


@pytest.mark.parametrize("noisy", [False, True], ids=["noise_free", "sensor_noise"])
@pytest.mark.parametrize("model, scenario, duration", CASES,
                         ids=[f"{m.stem}-{s}" for m, s, _ in CASES])
def test_a_models_own_log_has_no_effect(logs, capsys, model, scenario, duration, noisy):
    log = logs(model, scenario, duration, noisy)
    out = _identify(log, model, capsys)
    assert out["effects"] == [] and out["unexplained"] == [], out
    if model in UNSEEN:
        assert out["outcome"] == "inconclusive" and set(out["unobservable"]) == UNSEEN[model], out
    else:
        assert out["outcome"] == "no_significant_effect" and "unobservable" not in out, out
    if model == DEFAULT_MODEL:            # round tyres: every channel is used
        assert out["left_out"] == {}
        assert {"arm", "traction", "contact_height", "imu_x", "imu_y", "imu_z"} <= set(out["rmse_before"])
        if scenario != "straight":
            assert "lateral" in out["rmse_before"]          # sliding wheels excite the yaw balance
    elif model in EXAMPLES:               # one channel per manipulator joint, named after it
        assert set(load_model(model).drive.manipulator) <= set(out["rmse_before"])
        if scenario == "turn_in_place":
            assert "lateral" in out["rmse_before"]          # the yaw balance on two or three axles


def test_the_paper_polygon_is_left_out_and_named(logs, capsys, monkeypatch):
    """The paper's 32-gon rims hop (2.2 mm between rim points against a 0.1 mm sink): the
    contact channels and the IMU check are left out with the reason; read as if the
    wheels were round, the same log would name effects the model does not lack."""
    from ssmm.data.identify import decision
    log = logs(PAPER, "mixed", None, False)
    out = _identify(log, PAPER, capsys)
    assert out["outcome"] == "inconclusive" and out["effects"] == [], out
    assert out["unobservable"]["rolling_resistance"] == ["traction", "lateral"]
    assert set(out["left_out"]) == {"traction", "lateral", "rolling", "contact_height", "imu_x", "imu_y", "imu_z"}
    assert all("polygon" in why and "hop" in why for why in out["left_out"].values())
    assert set(out["rmse_before"]) == {"arm"}
    capsys.readouterr()
    assert main(["residual", str(log), "--model", str(PAPER)]) == 0
    text = capsys.readouterr().out
    assert "traction        left out: 32-point polygon rims" in text
    # without the guard: the polygon's own cogging and hopping read as effects
    from ssmm.data import channels
    monkeypatch.setattr(channels, "unusable", lambda model, geom=None: {})
    monkeypatch.setattr(decision, "unusable", lambda model, geom=None: {})
    wrong = _identify(log, PAPER, capsys)
    assert wrong["outcome"] not in ("no_significant_effect", "inconclusive"), wrong
