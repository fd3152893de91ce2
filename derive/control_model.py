"""A control-oriented model of the machine: the same rigid-body dynamics with a
smooth, soft wheel–ground force at one point per wheel and no tangential states.

The full model (derive/simulation.py) is the plant: its contact law is stiff
(K = 6.89e9 N/m^1.5, contact modes near 55 Hz, almost undamped), non-smooth
(max, where, a slip switch) and carries two tangential states per contact point.
An NMPC with a 20–50 ms step cannot integrate it explicitly, and a gradient-based
solver does not like its kinks.  The reduction, step by step:

1. **Wheels lumped into the base.**  Each wheel (an axisymmetric leaf on the base)
   is locked to the base at angle 0 and its spatial inertia added to the base's.
   Its spin is not a state: the wheel is quasi-static about its axle, so the
   torque balance τ_i = r f_l,i gives the longitudinal (traction) force at the
   contact directly, f_l,i = τ_i / r.  What is neglected: the spin inertia's
   share of the translational mass (4 I_w / r² ≈ 94 kg of ≈ 3.7 t, 2.6 %) and the
   gyroscopic terms of the spinning wheels.  The motor reaction torque is internal
   to the lumped body, so the base sees exactly the contact forces.  Friction
   saturation of the traction is not in the law; the controller keeps
   |τ_i / r| ≤ μ_c f_n,i as a constraint instead.
2. **One contact point per wheel:** the lowest point of the wheel circle below the
   ground's tangent plane, as in the plant's continuous-rim option.  Base-box
   corners and the bucket tip have no contact in this model (the controller keeps
   the arm inside its angle limits instead).
3. **Normal force** — the plant's Hunt–Crossley law f_n = √δ (K δ + D δ̇), softened
   and smoothed: δ⁺ = (δ + √(δ² + ε_δ²)) / 2 replaces max(δ, 0), and the result
   passes through the same smooth positive part with a width of F_ε.  The exponent
   1.5 is kept so that the load shares of the four wheels (statically
   indeterminate) follow the same law as the plant's.
4. **Lateral force** — a smooth Coulomb law on the lateral slip velocity v_s of
   the wheel's contact point (spin does not move it sideways):
   f_s = −μ f_n v_s / √(v_s² + ε_v²).  No bristle states.
5. **Runtime inputs:** the payload at the arm tip (mass, kg) so that one emitted
   function serves every load; an extra wrench on the base (a disturbance
   estimate, zero normally); the ground (derive/ground.py) and gravity.

Parameters (``default_params``; derived from the model, CAT 262C values) and why:

    δ_nom = 3 cm   static sink at the nominal load W/4 (W: machine weight without
                   payload) -> K_c = (W/4) / δ_nom^1.5 ≈ 1.7e6 N/m^1.5 (plant: 6.89e9,
                   sink ≈ 0.1 mm).  A tyre-like stiffness: the body modes (bounce, pitch,
                   roll) lie at 1.6–4 Hz, so one RK4 step of 40 ms is stable and accurate
                   (|λ| dt ≲ 2.5; a 1 cm sink put the roll mode at |λ| ≈ 220 1/s).
    ζ = 0.4        damping ratio of the bounce mode at the nominal load ->
                   D_c = 2 ζ √(k W/(4g)) / √δ_nom ≈ 9.2e4 N s/m^1.5, k = 1.5 K_c √δ_nom
                   (roll, with its small inertia, is damped about twice as much).
    ε_v = 0.7 m/s  lateral slip smoothing.  Lateral friction at the ground acts on
                   the roll/sway mode as a damper μ f_n / ε_v; with 40 ms RK4 steps
                   it must stay below ≈ 60 1/s (ε_v = 0.3 gives 125 1/s: unstable).
                   The price: sideways resistance at small slip is a viscous
                   μ f_n v_s / ε_v instead of Coulomb's μ f_n — turning is predicted
                   easier than it is; feedback corrects it.
    ε_δ = 1 mm, F_ε = 10 N   smoothing widths (≲ 0.3 % of the nominal values).

State (15 for the CAT 262C; ``nx = 7 + nj + 6 + nj`` with nj non-wheel joints):

    xc = [x, y, z, qw, qx, qy, qz, q_arm, ωx, ωy, ωz, vx, vy, vz, dq_arm]

the plant's state without the wheel angles and wheel rates (same conventions:
ω and v of the base in F1).  Inputs: ``tau`` in the plant's order (4 wheel
torques, arm torque).  Outputs: ẋc and the four wheel normal loads.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import sympy as sp

from . import scalar as sc
from . import spatial as sv
from .dynamics import _identity, _vec, aba
from .ground import frame, height_and_slope
from .model import Model, Tree, build_tree
from .simulation import quaternion_rate


@dataclass(frozen=True)
class ControlParams:
    """Constants of the control model's wheel–ground law (see the module doc)."""
    stiffness: float        # K_c [N/m^1.5]
    damping: float          # D_c [N s/m^1.5]
    friction: float         # μ (lateral smooth Coulomb law)
    eps_delta: float        # ε_δ [m]: smoothing width of max(δ, 0)
    eps_force: float        # F_ε [N]: smoothing width of max(f_n, 0)
    eps_slip: float         # ε_v [m/s]: smoothing width of sign(v_s)
    nominal_deflection: float
    damping_ratio: float


NOMINAL_DEFLECTION = 0.03   # m at the nominal wheel load
DAMPING_RATIO = 0.4
EPS_DELTA = 1e-3
EPS_FORCE = 10.0
EPS_SLIP = 0.7


@dataclass(frozen=True)
class Wheel:
    body: int               # index in the model's bodies
    tau_index: int          # index in the plant's tau
    hub: np.ndarray         # wheel centre in F1 (3)
    axis: np.ndarray        # axle direction in F1 (3, unit)
    radius: float


@dataclass(frozen=True)
class ControlLayout:
    """The reduced tree and how the plant maps onto it."""
    tree: Tree                  # base (+ lumped wheels) and the non-wheel joints
    wheels: tuple               # Wheel per wheel, in model order
    kept: tuple                 # model body index of each reduced-tree body
    joint_tau: tuple            # plant tau index of each non-wheel joint
    payload_body: int           # reduced-tree body carrying the runtime payload
    payload_point: np.ndarray   # payload position in that body's frame
    mass: float                 # total mass without the payload [kg]
    params: ControlParams

    @property
    def nj(self) -> int:
        return self.tree.nb - 1

    @property
    def nx(self) -> int:
        return 13 + 2 * self.nj

    @property
    def ntau(self) -> int:
        return len(self.wheels) + self.nj

    @property
    def state_names(self) -> tuple:
        """Names of the entries of xc, in order (the module docstring's layout): base
        position and quaternion, joint angles, base ω and v in F1, joint rates ('d' + name)."""
        joints = tuple(self.tree.names[1:])
        return (("x", "y", "z", "qw", "qx", "qy", "qz") + joints + ("wx", "wy", "wz", "vx", "vy", "vz")
                + tuple("d" + n for n in joints))


def with_payload(lay: ControlLayout, m) -> Tree:
    """The reduced tree with a point mass m (kg, a number or a symbol) at the tip: added
    to the inertia of the body that carries it (the payload is a run-time input)."""
    I = list(lay.tree.I)
    I[lay.payload_body] = sv.array(np.asarray(I[lay.payload_body], dtype=object)
                                   + sv.mcI(m, lay.payload_point, np.zeros((3, 3))))
    return Tree(lay.tree.names, lay.tree.parent, lay.tree.joints, lay.tree.Xtree, tuple(I),
                lay.tree.contact_points, lay.tree.gravity, lay.tree.rims)


def applies_to(model: Model) -> bool:
    """The control model lumps rim-contact wheels into the base: a model without any
    (e.g. models/paper_closed_forms.toml) has no control model."""
    return any(b.contact_kind == "rim" for b in model.bodies)


def layout(model: Model, params: ControlParams | None = None) -> ControlLayout:
    """Reduce the model's tree: wheels (rim-contact leaves on the base) lumped into
    the base, the model's own payload removed (the payload is a runtime input)."""
    full = build_tree(model)
    vals = model.values()

    def ev(e):
        return float(sp.sympify(e).subs({model.symbol(k): v for k, v in vals.items()}))

    is_wheel = [b.contact_kind == "rim" for b in model.bodies]
    if not any(is_wheel):
        raise ValueError("control model: the model has no rim-contact wheels")
    for i, b in enumerate(model.bodies):
        if is_wheel[i] and (b.parent != 0 or any(c.parent == i for c in model.bodies)):
            raise ValueError(f"control model: wheel {b.name} must be a leaf on the base")
    joint_order = [i for i in range(1, len(model.bodies))]        # plant tau order
    kept = [0] + [i for i in joint_order if not is_wheel[i]]
    I = [np.array(full.I[i], dtype=float) for i in kept]
    wheels = []
    for i in joint_order:
        if not is_wheel[i]:
            continue
        X = np.array(full.Xtree[i], dtype=float)           # base -> wheel frame (angle 0)
        I[0] = I[0] + X.T @ np.array(full.I[i], dtype=float) @ X
        E = X[:3, :3]
        hub = -E.T @ X[3:, :3]                              # skew(r): X = plux(E, r)
        hub = np.array([hub[2, 1], hub[0, 2], hub[1, 0]])
        axis = E.T @ np.array(model.bodies[i].joint.direction, dtype=float)
        wheels.append(Wheel(i, joint_order.index(i), hub, axis, ev(model.bodies[i].rim_radius)))
    payload_body, payload_point = 0, np.zeros(3)
    if model.payload is not None:
        pb, pm, ppos = model.payload
        if is_wheel[pb]:
            raise ValueError("control model: the payload must not sit on a wheel")
        payload_body, payload_point = kept.index(pb), np.array([ev(x) for x in ppos])
        I[payload_body] = I[payload_body] - np.array(sv.mcI(ev(pm), payload_point, np.zeros((3, 3))))
    parent = tuple(-1 if i == 0 else kept.index(model.bodies[i].parent) for i in kept)
    if any(model.bodies[i].parent in [w.body for w in wheels] for i in kept[1:]):
        raise ValueError("control model: no body may hang on a wheel")
    tree = Tree(names=tuple(model.bodies[i].name for i in kept), parent=parent,
                joints=tuple(full.joints[i] for i in kept), Xtree=tuple(full.Xtree[i] for i in kept),
                I=tuple(I), contact_points=tuple(() for _ in kept), gravity=full.gravity,
                rims=tuple(None for _ in kept))
    mass = float(sum(np.asarray(Ii)[5, 5] for Ii in I))
    if params is None:
        params = default_params(model, mass, len(wheels))
    return ControlLayout(tree, tuple(wheels), tuple(kept),
                         tuple(joint_order.index(i) for i in kept[1:]), payload_body, payload_point,
                         mass, params)


def default_params(model: Model, mass: float, nwheels: int) -> ControlParams:
    """K_c from δ_nom at the nominal load W / n_wheels, D_c from ζ of the bounce mode."""
    g = float(np.linalg.norm(model.gravity))
    load = mass * g / nwheels
    K = load / NOMINAL_DEFLECTION ** 1.5
    k_local = 1.5 * K * math.sqrt(NOMINAL_DEFLECTION)          # d f_n / d δ at δ_nom
    c = 2 * DAMPING_RATIO * math.sqrt(k_local * mass / nwheels)
    D = c / math.sqrt(NOMINAL_DEFLECTION)
    return ControlParams(K, D, model.contact.friction, EPS_DELTA, EPS_FORCE, EPS_SLIP,
                         NOMINAL_DEFLECTION, DAMPING_RATIO)


def _smooth_pos(x, eps):
    """(x + √(x² + ε²)) / 2: a smooth max(x, 0)."""
    return (x + sc.sqrt(x * x + eps * eps)) / 2


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a, b):
    return sv.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def wheel_forces(lay: ControlLayout, xc, tau, ground, let=_identity):
    """Per wheel: (contact point in F1, force on the machine in F1, f_n) — the
    control model's wheel–ground law.  With tau=None the traction is left out
    (the normal loads do not depend on it)."""
    xc = _vec(xc)
    P = lay.params
    nq = 7 + lay.nj
    pos, quat = xc[:3], xc[3:7]
    w, vl = xc[nq:nq + 3], xc[nq + 3:nq + 6]
    R = let(sv.quat_to_rot(*quat))
    out = []
    for k, wh in enumerate(lay.wheels):
        c = let(pos + R @ wh.hub)                              # hub, world
        a = let(R @ wh.axis)                                   # axle, world
        _, hx, hy = height_and_slope(ground, c[0], c[1])
        n, _, _ = frame(*let([hx, hy]))
        n = let(n)
        na = _dot(n, a)
        d = let(n - sv.scale(na, a))                           # normal projected onto the wheel plane
        dn = let(sc.sqrt(_dot(d, d)))
        rw = let(sv.scale(-wh.radius / dn, d))                 # hub -> contact point, world
        p = c + rw
        h, _, _ = height_and_slope(ground, p[0], p[1])
        delta = let((h - p[2]) * n[2])
        rb = let(R.T @ rw)
        pb = let(wh.hub + rb)                                   # contact point in F1
        vb = let(vl + _cross(w, pb))                            # its velocity (no spin), F1
        nb = let(R.T @ n)
        lb = _cross(sv.array(list(wh.axis)), nb)                # rolling direction, F1
        lb = let(sv.scale(1 / sc.sqrt(_dot(lb, lb)), lb))
        sb = let(_cross(nb, lb))                                # lateral direction, F1
        ddot = let(-_dot(nb, vb))
        vs = let(_dot(sb, vb))
        dp = let(_smooth_pos(delta, P.eps_delta))
        fn = let(_smooth_pos(sc.sqrt(dp) * (P.stiffness * dp + P.damping * ddot), P.eps_force))
        fs = let(-P.friction * fn * vs / sc.sqrt(vs * vs + P.eps_slip ** 2))
        fl = tau[wh.tau_index] / wh.radius if tau is not None else 0
        F = let(sv.scale(fn, nb) + sv.scale(fs, sb) + (sv.scale(fl, lb) if tau is not None else 0))
        out.append((pb, F, fn))
    return out


def control_dynamics(lay: ControlLayout, xc, tau, payload, fext, gravity, ground, let=_identity):
    """ẋc and the wheel normal loads (n_wheels).  fext: an extra wrench
    [moment; force] on the base in F1 (a disturbance estimate; zero normally)."""
    xc, tau = _vec(xc), _vec(tau)
    nj, nq = lay.nj, 7 + lay.nj
    q, v = xc[:nq], xc[nq:]
    wrench = _vec(fext)
    fns = []
    for pb, F, fn in wheel_forces(lay, xc, tau, ground, let):
        wrench = wrench + np.concatenate([_cross(pb, F), F])
        fns.append(fn)
    fext = [np.zeros(6, dtype=object) for _ in range(lay.tree.nb)]
    fext[0] = let(wrench)
    # the payload: a point mass at the tip, added to the tree's inertia at run time
    tree = with_payload(lay, payload[0] if hasattr(payload, "__len__") else payload)
    tau_j = sv.array([tau[i] for i in lay.joint_tau])
    vdot = aba(tree, q, v, tau_j, np.concatenate(fext), gravity, let)
    R = sv.quat_to_rot(*q[3:7])
    qdot = np.concatenate([R @ v[3:6], quaternion_rate(*q[3:7], v[:3]), v[6:6 + nj]])
    return np.concatenate([qdot, vdot]), sv.array(fns)


def wheel_loads(lay: ControlLayout, xc, ground, let=_identity):
    """The four wheel normal loads f_n (the load-margin constraint)."""
    return sv.array([fn for _, _, fn in wheel_forces(lay, xc, None, ground, let)])


# --- mapping between the plant's state and the control state -------------------------
def plant_to_control(lay: ControlLayout, nq_full: int, x_full):
    """xc from the plant's x = [q, v, ...] (drops wheel angles and rates)."""
    x_full = np.asarray(x_full, dtype=float)
    q, v = x_full[:nq_full], x_full[nq_full:2 * nq_full - 1]
    jq = [7 + i for i in lay.joint_tau]
    jv = [6 + i for i in lay.joint_tau]
    return np.concatenate([q[:7], q[jq], v[:6], v[jv]])


def control_to_plant(lay: ControlLayout, xc, wheel_angles, wheel_rates):
    """(q, v) of the plant from xc and the wheels' angles and rates (plant_to_control's inverse)."""
    xc = np.asarray(xc, dtype=float)
    qj, vj = np.zeros(lay.ntau), np.zeros(lay.ntau)
    for w, a, r in zip(lay.wheels, wheel_angles, wheel_rates):
        qj[w.tau_index], vj[w.tau_index] = a, r
    k = 7 + lay.nj
    qj[list(lay.joint_tau)] = xc[7:k]
    vj[list(lay.joint_tau)] = xc[k + 6:]
    return np.concatenate([xc[:7], qj]), np.concatenate([xc[k:k + 6], vj])
