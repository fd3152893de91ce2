"""An effect defined here, in no library, planted in both registries: its model term
(derive/effects: a force and an extra state) becomes a force element of the tree and shows
in forward dynamics, inverse dynamics, bias forces and the simulator's right-hand side,
each through derive/forces.py; its identification half (ssmm/data/effects, the same id)
is a candidate of identify, which picks it among the library's in a synthetic log simulated
with it and recovers its parameter.

The planted effect: cubic damping in the arm joint, Q_j = -k q̇_j³, with the energy it
dissipates as its extra state, ż = -Q_j q̇_j = k q̇_j⁴."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from derive import effects as fx
from derive import forces
from derive.dynamics import aba, rnea
from derive.effects.base import JointEffect, Param, zeros
from derive.model import build_tree, load_model
from derive.simulation import state_derivative
from ssmm.data import effects as identified
from ssmm.data import synth
from ssmm.data.effects.base import JOINTS, JointIdentified
from ssmm.data.identify import identify, public
from ssmm.data.logs import read_log

K = 6000.0                  # N m s³/rad³


class CubicDamping(JointEffect):
    id = "planted_cubic_damping"
    title = "cubic damping in a manipulator joint (planted by a test)"
    kind = "generalized_force"
    params = (Param("k", "N m s^3/rad^3", 0.0, 1e6, "cubic damping coefficient"),)

    def joint_force(self, p, model, q, v, let):
        j = model.joint_index(self.joint_of(p, model))
        tau = zeros(model.nv - 6)
        tau[j] = -p["k"] * v[6 + j] ** 3
        return tau

    def n_states(self, model):
        return 1

    def state_rate(self, p, model, q, v, z, tau, let):
        """The energy the damper dissipates: dz/dt = k q̇_j⁴ (tau unchanged)."""
        j = model.joint_index(self.joint_of(p, model))
        return tau, [let(p["k"] * v[6 + j] ** 4)]


class CubicDampingIdentified(JointIdentified):
    term = CubicDamping()
    channels = (JOINTS,)
    in_inverse_dynamics = True
    excite = "arm motion at several speeds (the torque grows with the speed cubed)"

    def regressors(self, sig, const):
        # tau = ID + k q̇³: a nonlinear function of the state, smoothed like the channel
        j = self.joint_channel(sig, const)
        return {j: (sig.smooth(sig.joint_rate(j) ** 3)[:, None], None)}


PLANTED = CubicDampingIdentified()
EID = PLANTED.term.id


@pytest.fixture
def planted(monkeypatch):
    """Both registries with the planted effect (after the library's), for this test only."""
    monkeypatch.setitem(fx.EFFECTS, EID, PLANTED.term)
    monkeypatch.setitem(identified.EFFECTS, EID, PLANTED)
    base = load_model()
    table = fx.validate({EID: {"k": K}}, fx.base.Fields(source="test"), tuple(base.drive.wheels))
    return base, fx.apply_to_model(dataclasses.replace(base, effects=table))


def _state(model, seed=1):
    rng = np.random.default_rng(seed)
    q = np.zeros(model.nq)
    q[2], q[3] = 0.6499, 1.0
    q[7:] = rng.uniform(-1, 1, model.nq - 7)
    return q, rng.normal(size=model.nv), rng.normal(size=model.nv - 6) * 100, rng.normal(size=model.nv)


def test_the_planted_effect_is_a_force_element_in_every_algorithm(planted):
    base, m = planted
    plain, tree = build_tree(base), build_tree(m)
    assert plain.elements == () and [e.id for e in tree.elements] == [EID] and forces.n_states(tree) == 1
    q, v, tau, vd = _state(m)
    g, fext = np.array(m.gravity), np.zeros(6 * len(m.bodies))
    j = m.joint_index("arm")
    Q = np.zeros(m.nv - 6)
    Q[j] = -K * v[6 + j] ** 3                       # by hand
    assert abs(Q[j]) > 1.0                          # (a torque the checks below can see)
    # forward dynamics: ABA of the bare tree with tau + Q
    want = aba(plain, q, v, tau + Q, fext, g)
    assert np.allclose(forces.forward_dynamics(tree, q, v, tau, fext, g), want, rtol=1e-12, atol=1e-12)
    assert not np.allclose(forces.forward_dynamics(plain, q, v, tau, fext, g), want)
    # inverse dynamics: H vdot + C = [0; tau + Q]  =>  tau = RNEA - Q; bias forces at vdot = 0
    r0 = rnea(plain, q, v, vd, fext, g)
    r = forces.inverse_dynamics(tree, q, v, vd, fext, g)
    assert np.allclose(r[:6 + j], r0[:6 + j]) and np.isclose(r[6 + j], r0[6 + j] - Q[j])
    assert np.allclose(r[7 + j:], r0[7 + j:])
    c0 = rnea(plain, q, v, np.zeros(m.nv), fext, g)
    assert np.allclose(forces.bias_forces(tree, q, v, fext, g), np.r_[c0[:6], c0[6:] - Q])
    # the simulator's right-hand side: one more state, its rate k q̇⁴, the force in vdot
    nc = sum(len(p) for p in plain.contact_points) + sum(r is not None for r in plain.rims)
    x = np.concatenate([q, v, np.zeros(2 * nc)])
    flat = [0.0, 0, 0, 0, 0, 0, 1]
    xd, _, _, _ = state_derivative(tree, m.contact, np.r_[x, 3.0], tau, fext, g, flat, model=m)
    xd_want, _, _, _ = state_derivative(plain, base.contact, x, tau + Q, fext, g, flat)
    assert len(xd) == len(x) + 1
    assert np.allclose(xd[:len(x)], xd_want) and np.isclose(xd[-1], K * v[6 + j] ** 4)
    xd_plain, _, _, _ = state_derivative(plain, base.contact, x, tau, fext, g, flat)
    assert not np.allclose(xd[:len(x)], xd_plain)


def test_the_planted_effect_is_identified_from_a_log_simulated_with_it(planted):
    base, _ = planted
    log = read_log(synth.make_log(synth.Scenario(duration=31.0, effects={EID: {"k": K}})))
    res = identify(log, base)                  # every candidate: the library's and the planted one
    assert {"arm_viscous_friction", "arm_coulomb_friction", EID} <= set(res["candidates"])   # it competes with them
    out = public(res)
    assert out["outcome"] == "effect_found", out
    assert [e["id"] for e in out["effects"]] == [EID], out
    assert abs(out["effects"][0]["parameters"]["k"] - K) <= 0.1 * K, out["effects"]
    assert out["rmse_before"]["arm"] > 1.1 * out["rmse_after"]["arm"], out
