"""One tyre smaller than the others (issue 33 item 4): the machine leans along a diagonal, and
the unexplained entry names it from each wheel's contact height (ssmm/data/offsets.py
``by_wheel_height``), never a wrong library name."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from derive.model import load_model
from ssmm.data import offsets, synth
from ssmm.data import channels as C, signals as S
from ssmm.data.identify import identify
from ssmm.data.logs import read_log


@pytest.fixture(scope="module")
def model():
    return load_model()


def test_the_wheel_pattern_needs_the_least_size_too():
    left, front = np.array([1, 0, 1, 0], bool), np.array([1, 1, 0, 0], bool)
    per = {"fl": {"mean": -0.012, "se": 1e-4}, "fr": {"mean": 0.0, "se": 1e-4},
           "rl": {"mean": 0.0, "se": 1e-4}, "rr": {"mean": 0.012, "se": 1e-4}}
    assert offsets.wheel_pattern(per, left, front, offsets.HEIGHT_MIN) == {"pattern": "diagonal", "wheels": ["fl", "rr"]}
    small = {w: {"mean": v["mean"] / 20, "se": v["se"] / 20} for w, v in per.items()}     # 0.6 mm: no evidence
    assert offsets.wheel_pattern(small, left, front, offsets.HEIGHT_MIN) is None
    assert offsets.wheel_pattern(small, left, front) is not None                          # (the slips' rule: no least)


def test_a_no_effect_logs_contact_heights_stand_out_nowhere(model):
    log = read_log(synth.make_log(synth.Scenario(duration=30.0, seed=11)))
    sig = S.prepare(log, model)
    ch = C.channels(sig, model)
    per = offsets.by_wheel_height(sig, ch["contact_height"].mask, list(model.drive.wheels), model.contact.stiffness)
    assert set(per) == set(model.drive.wheels)
    assert max(abs(v["mean"]) for v in per.values()) < 0.1 * offsets.HEIGHT_MIN


def test_one_smaller_tyre_is_named_by_its_diagonal(model):
    """wheel_fl 3 % smaller (30 s): unexplained, the diagonal wheel_fl / wheel_rr named from the
    contact heights, wheel_fl the lowest (its nominal contact point below the ground)."""
    log = read_log(synth.make_log(synth.Scenario(duration=30.0, effects={"wheel_radius": {"s_fl": 0.97}}, seed=400)))
    log = dataclasses.replace(log, meta={k: v for k, v in log.meta.items() if k not in ("truth", "source")}, extra={})
    res = identify(log, model)
    assert res["outcome"] == "unexplained" and res["effects"] == []
    named = [u["wheels"] for u in res["unexplained"] if u.get("wheels")]
    assert named and all(w == {"pattern": "diagonal", "wheels": ["wheel_fl", "wheel_rr"],
                               "evidence": "contact_height", "lowest": "wheel_fl"} for w in named)
    h = next(u["by_wheel_height"] for u in res["unexplained"] if u.get("wheels"))
    assert h["wheel_fl"]["mean"] < -5e-3 < 5e-3 < h["wheel_rr"]["mean"]        # m: ~ -/+ 12 mm


def test_a_wheel_radius_changed_in_memory_has_its_own_depth_kernel(model):
    """A model whose tyres are scaled in memory (as identify's floor applies a wheel-radius
    estimate: the same model file) gets a depth kernel of its own geometry: at rest on the
    ground plane a 10 % larger tyre reaches 10 % of its radius deeper."""
    from ssmm.data import kernels
    big = dataclasses.replace(model, bodies=[
        dataclasses.replace(b, rim_radius=1.1 * b.rim_radius,
                            contact_points=tuple(tuple(1.1 * c for c in p) for p in b.contact_points))
        if b.rim_radius else b for b in model.bodies])
    q = np.zeros((1, model.nq))
    q[0, 3], q[0, 2] = 1.0, 0.5
    ground = np.array([[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]])
    d0, d1 = kernels.wheel_depth_kernel(model)(q, ground), kernels.wheel_depth_kernel(big)(q, ground)
    import sympy as sp
    radii = np.array([float(sp.sympify(b.rim_radius).xreplace(model.parameters)) for b in model.bodies if b.rim_radius])
    assert np.allclose(d1 - d0, 0.1 * radii, atol=1e-12), (d0, d1)
