"""The effect library (derive/effects): the [effects] table of a model file is
validated, and each effect's term enters the derivation as documented (numeric
evaluation of the same scalar-generic code the generator runs on SymPy)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from derive import effects as fx
from derive.dynamics import aba, rnea
from derive.model import DEFAULT_MODEL, ModelError, build_tree, load_model
from derive.simulation import state_derivative
from ssmm.cli import main

SRC = DEFAULT_MODEL.read_text()


def with_effects(tmp_path, text):
    p = tmp_path / "fx.toml"
    p.write_text(SRC + "\n" + text)
    return p


BAD = [
    ("unknown_effect", "[effects.arm_viscous]\nb = 1.0\n", "effects.arm_viscous: unknown effect (did you mean 'arm_viscous_friction'?)"),
    ("unknown_parameter", "[effects.arm_viscous_friction]\nb = 1.0\nk = 2.0\n", "effects.arm_viscous_friction.k: unknown parameter"),
    ("missing_parameter", "[effects.rolling_resistance]\neps = 0.1\n", "effects.rolling_resistance.f_rr: missing parameter"),
    ("out_of_bounds", "[effects.rolling_resistance]\nf_rr = 0.9\n", "effects.rolling_resistance.f_rr: 0.9 - is outside the physical bounds"),
    ("negative_friction", "[effects.arm_viscous_friction]\nb = -5.0\n", "effects.arm_viscous_friction.b:"),
    ("not_a_number", "[effects.aero_drag]\nCdA = \"big\"\n", "effects.aero_drag.CdA: expected a number"),
    ("measurement_effect", "[effects.imu_bias]\nbx = 0.1\nby = 0\nbz = 0\n", "effects.imu_bias: a measurement effect"),
    ("constant_out_of_bounds", "[effects.arm_coulomb_friction]\nc = 10.0\neps = 0.0\n", "effects.arm_coulomb_friction.eps:"),
]


@pytest.mark.parametrize("case,text,needle", BAD, ids=[b[0] for b in BAD])
def test_bad_effects_table(tmp_path, capsys, case, text, needle):
    p = with_effects(tmp_path, text)
    with pytest.raises(ModelError) as e:
        load_model(p)
    assert needle in str(e.value) and "\n" not in str(e.value), str(e.value)
    assert main(["urdf", "--model", str(p)]) == 2
    assert needle in capsys.readouterr().err


def test_effects_table_parsed_with_defaults(tmp_path):
    m = load_model(with_effects(tmp_path, "[effects.arm_coulomb_friction]\nc = 300.0\n"
                                          "[effects.payload]\nmass = 250\n[effects.friction_change]\nmu = 0.5\n"))
    assert m.effects["arm_coulomb_friction"] == {"c": 300.0, "eps": 0.02}
    assert m.contact.friction == 0.5
    base = load_model()
    mass = lambda mm: sum(float(np.asarray(I)[5, 5]) for I in build_tree(mm).I)  # noqa: E731
    assert mass(m) == pytest.approx(mass(base) + 250.0)


def _state(model, rng):
    tree = build_tree(model)
    q = np.zeros(model.nq)
    q[2], q[3] = 0.6499, 1.0
    q[7:] = rng.uniform(-1, 1, model.nq - 7)
    q[11] = -0.2
    v = rng.normal(size=model.nv)
    return tree, q, v


def test_generalized_force_terms_in_the_dynamics():
    rng = np.random.default_rng(1)
    base = load_model()
    m = dataclasses.replace(base, effects={"arm_viscous_friction": {"b": 300.0},
                                           "arm_coulomb_friction": {"c": 80.0, "eps": 0.02},
                                           "aero_drag": {"CdA": 5.0, "rho": 1.2}})
    tree, q, v = _state(base, rng)
    tau = rng.normal(size=5) * 100
    g = np.array(base.gravity)
    fext = np.zeros(36)
    tq = -300.0 * v[10] - 80.0 * np.tanh(v[10] / 0.02)
    speed = np.linalg.norm(v[3:6])
    drag = np.zeros(36)
    drag[3:6] = -0.5 * 1.2 * 5.0 * speed * v[3:6]
    # forward dynamics with the effects = plain ABA with the terms added by hand
    te, fe = fx.applied(m, tree, q, v, tau, fext)
    want = aba(tree, q, v, tau + np.r_[0, 0, 0, 0, tq], drag, g)
    assert np.allclose(aba(tree, q, v, te, fe, g), want)
    # inverse dynamics: H vdot + C = [0; tau + Q] + J^T F  => tau = ID - Q
    vd = rng.normal(size=11)
    r = fx.rnea(m, tree, q, v, vd, fext, g)
    r0 = rnea(tree, q, v, vd, drag, g)
    assert np.allclose(r[:10], r0[:10]) and np.isclose(r[10], r0[10] - tq)


def test_contact_effect_terms_in_state_derivative():
    """Rolling resistance (needs the normal force), ground slope, drive lag (state extension)."""
    rng = np.random.default_rng(2)
    base = load_model()
    base = dataclasses.replace(base, contact=dataclasses.replace(base.contact, wheel_contact="rim"))
    tree = build_tree(base)
    nc = sum(len(p) for p in tree.contact_points) + sum(r is not None for r in tree.rims)
    q = np.zeros(12)
    q[2], q[3], q[11] = 0.6498, 1.0, -0.2
    v = np.zeros(11)
    v[3], v[6:10] = 1.0, 2.2
    x = np.concatenate([q, v, np.zeros(2 * nc)])
    tau, fext, g = np.full(5, 50.0), np.zeros(36), np.array(base.gravity)
    flat = [0.0, 0, 0, 0, 0, 0, 1]
    xd0, fn0, _, _ = state_derivative(tree, base.contact, x, tau, fext, g, flat)
    # rolling resistance: -f_rr r N tanh(rate/eps) about each axle, N the wheel's normal force
    m = dataclasses.replace(base, effects={"rolling_resistance": {"f_rr": 0.05, "eps": 0.05}})
    xd, fn, _, _ = state_derivative(tree, m.contact, x, tau, fext, g, flat, model=m)
    fb = np.zeros(36)
    for i in range(1, 5):
        fb[6 * i + 1] = -0.05 * 0.45 * fn0[i] * np.tanh(2.2 / 0.05)
    xd_want, _, _, _ = state_derivative(tree, base.contact, x, tau, fb, g, flat)
    assert np.allclose(xd, xd_want) and not np.allclose(xd, xd0)
    # ground slope: the model's ground is the input ground plus the slope
    m = dataclasses.replace(base, effects={"ground_slope": {"slope_x": 0.1, "slope_y": -0.02, "z0": 0.01}})
    xd, fn, _, _ = state_derivative(tree, m.contact, x, tau, fext, g, flat, model=m)
    xd_want, fn_want, _, _ = state_derivative(tree, base.contact, x, tau, fext, g, [0.01, 0.1, -0.02, 0, 0, 0, 1])
    assert np.allclose(xd, xd_want) and np.allclose(fn, fn_want)
    # drive lag: four states appended; the wheels get them as torques, they follow the command
    m = dataclasses.replace(base, effects={"drive_lag": {"T": 0.1}})
    z = np.array([10.0, 20.0, 30.0, 40.0])
    xd, _, _, _ = state_derivative(tree, m.contact, np.concatenate([x, z]), tau, fext, g, flat, model=m)
    xd_want, _, _, _ = state_derivative(tree, base.contact, x, np.r_[z, tau[4]], fext, g, flat)
    assert len(xd) == len(x) + 4
    assert np.allclose(xd[:len(x)], xd_want) and np.allclose(xd[len(x):], (tau[:4] - z) / 0.1)


def test_library_ids_and_descriptions():
    ids = set(fx.EFFECTS)
    assert {"rolling_resistance", "arm_viscous_friction", "arm_coulomb_friction", "payload", "ground_slope",
            "drive_lag", "friction_change", "aero_drag", "wheel_radius", "turning_resistance", "imu_bias",
            "time_offset", "torque_time_offset"} <= ids
    cat = load_model()
    for e in fx.EFFECTS.values():
        d = e.for_model(cat).describe()         # (wheel_radius: one parameter per wheel of the machine)
        assert d["parameters"] and all(p["unit"] and p["bounds"][0] <= p["bounds"][1] for p in d["parameters"].values())
        assert e.excite and e.channels
    assert {e.id for e in fx.MEASUREMENT} == {"imu_bias", "time_offset", "torque_time_offset"}


def test_payload_regressor_is_exact():
    """The payload's regressors equal the change of the derived inverse dynamics per kg."""
    from pathlib import Path

    from ssmm.data import kernels, signals
    from ssmm.data.logs import Log
    rng = np.random.default_rng(3)
    n = 300
    t = np.arange(n) * 0.01
    q = np.zeros((n, 12))
    q[:, 2], q[:, 3] = 0.65, 1.0
    q[:, 11] = -0.2 + 0.3 * np.sin(t)
    v = np.zeros((n, 11))
    v[:, 10] = 0.3 * np.cos(t)
    v[:, 2], v[:, 3] = 0.2 * np.sin(2 * t), 1 + 0.5 * np.sin(t)
    q[:, 7:11] = rng.normal(size=(n, 4))
    log = Log(Path("x"), t, q, v, rng.normal(size=(n, 5)), None)
    m = load_model()
    sig = signals.prepare(log, m)
    m1 = fx.apply_to_model(dataclasses.replace(m, effects={"payload": {"mass": 1.0}}))
    d = kernels.kernel(m1)(sig.q, sig.v, sig.vdot) - sig.id
    regs = fx.EFFECTS["payload"].regressors(sig, {})
    assert np.allclose(regs["arm"][0][:, 0], d[:, 10], atol=1e-9 * np.abs(d[:, 10]).max())
    f = sig.tip_load
    assert np.allclose(np.hstack([np.cross(sig.tip_F1, f), f]), d[:, :6], atol=1e-8)


def test_one_inverse_dynamics_kernel_serves_every_estimate(tmp_path, monkeypatch):
    """The residual's inverse-dynamics kernel takes the generalized-force effects' parameters
    and the payload mass as inputs: models that differ only in those values share one
    emitted kernel (identification evaluates the model at each estimate), and each value
    gives the derivation's inverse dynamics (derive.effects.rnea evaluated in floats)."""
    from ssmm.data import kernels
    monkeypatch.setenv("SSMM_CACHE", str(tmp_path))
    m = load_model()
    rng = np.random.default_rng(5)
    q = rng.normal(size=(4, m.nq))
    q[:, 3:7] /= np.linalg.norm(q[:, 3:7], axis=1, keepdims=True)
    v, vd = rng.normal(size=(4, m.nv)), rng.normal(size=(4, m.nv))
    results = []
    for c, cda, mass in ((100.0, 2.0, 50.0), (900.0, 30.0, 650.0)):
        table = fx.validate({"arm_coulomb_friction": {"c": c}, "aero_drag": {"CdA": cda}, "payload": {"mass": mass}},
                            fx.base.Fields(source="test"))
        mm = fx.apply_to_model(dataclasses.replace(m, effects=table))
        got = kernels.kernel(mm)(q, v, vd)
        tree = build_tree(mm)
        want = np.array([np.asarray(fx.rnea(mm, tree, q[k], v[k], vd[k], np.zeros(36), np.array(mm.gravity)),
                                    dtype=float) for k in range(4)])
        assert np.allclose(got, want, rtol=1e-12, atol=1e-9 * np.abs(want).max())
        results.append(got)
    assert np.abs(results[0] - results[1]).max() > 100.0            # the values do reach it
    assert len(list((tmp_path / "kernels").glob("id_*.py"))) == 1


def test_kernels_are_shared_where_the_derivation_reads_the_same(tmp_path, monkeypatch):
    """The residual's kernels are cached by what their derivation reads: another file with
    the same machine, or effects without a term in the inverse dynamics (a contact force, the
    ground, a friction change), reuse the model's inverse-dynamics kernel; an effect with a
    term (arm viscous friction) gets its own, whose values agree with the derivation.  The
    wheel-depth kernel ignores inertia: a heavier payload shares it, bigger wheels do not."""
    from derive.model import DEFAULT_MODEL
    from ssmm.data import kernels
    monkeypatch.setenv("SSMM_CACHE", str(tmp_path / "cache"))
    copy = tmp_path / "machine.toml"
    copy.write_text("# a copy, with a comment\n" + DEFAULT_MODEL.read_text())
    m, c = load_model(), load_model(copy)
    cached = tmp_path / "cache" / "kernels"

    def files(kind):
        return sorted(p.name for p in cached.glob(f"{kind}_*.py"))
    rng = np.random.default_rng(3)
    q = rng.normal(size=(3, m.nq))
    q[:, 3:7] /= np.linalg.norm(q[:, 3:7], axis=1, keepdims=True)
    v, vd = rng.normal(size=(3, m.nv)), rng.normal(size=(3, m.nv))
    base = kernels.kernel(m)(q, v, vd)
    termless = fx.validate({"rolling_resistance": {"f_rr": 0.02}, "ground_slope": {"slope_x": 0.1, "slope_y": 0.0},
                            "friction_change": {"mu": 0.5}}, fx.base.Fields(source="test"))
    for other in (c, dataclasses.replace(c, effects=termless)):
        assert np.array_equal(kernels.kernel(other)(q, v, vd), base)
    assert len(files("id")) == 1
    viscous = fx.validate({"arm_viscous_friction": {"b": 800.0}}, fx.base.Fields(source="test"))
    mv = dataclasses.replace(c, effects=viscous)
    got = kernels.kernel(mv)(q, v, vd)
    assert len(files("id")) == 2
    tree = build_tree(mv)
    want = np.array([np.asarray(fx.rnea(mv, tree, q[k], v[k], vd[k], np.zeros(36), np.array(mv.gravity)), dtype=float)
                     for k in range(3)])
    assert np.allclose(got, want, rtol=1e-12, atol=1e-9 * np.abs(want).max())
    assert not np.allclose(got, base)
    ground = np.tile(np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]), (3, 1))
    heavy = fx.apply_to_model(dataclasses.replace(
        c, effects=fx.validate({"payload": {"mass": 900.0}}, fx.base.Fields(source="test"))))
    depth = kernels.wheel_depth_kernel(m)(q, ground)
    assert np.array_equal(kernels.wheel_depth_kernel(heavy)(q, ground), depth) and len(files("wheel_depth")) == 1
    bigger = tmp_path / "bigger.toml"
    bigger.write_text(DEFAULT_MODEL.read_text().replace("\nr = 0.45 ", "\nr = 0.5 ", 1))
    assert not np.array_equal(kernels.wheel_depth_kernel(load_model(bigger))(q, ground), depth)
    assert len(files("wheel_depth")) == 2
