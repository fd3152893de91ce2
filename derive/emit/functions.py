"""The functions every target emits, derived once as expression graphs.

Signatures (identical in every target; see generated/README.md):
    forward_dynamics(q, v, tau, fext, gravity) -> vdot
    mass_matrix(q) -> H
    bias_forces(q, v, fext, gravity) -> C           (H vdot + C = [0; tau])
    inverse_dynamics(q, v, vdot, fext, gravity) -> tau_full   ([base wrench; tau])
    forward_dynamics_split(q, v, tau, fext, gravity) -> vdot_c, vdot_ext
        the paper's split: vdot = vdot_c + sum_b vdot_ext[b]; vdot_c holds the
        velocity-product, joint-torque and gravity terms, vdot_ext[b] the part
        due to the external force on body b (paper: a_1ext is b = base,
        a_1/6ext is b = arm; q̈_6ext and q̈_6/1ext likewise).
    contact_kinematics(q, v, ground) -> p, pdot      (world frame, n x 3)
    contact_gaps(q, v, ground) -> depth, vt          (per point: h(x, y) - z; velocity
        along the ground tangents t1, t2, n x 2: the simulator loop's ground geometry)
    contact_force(p, pdot, u, ground) -> f, udot, fn, lam (the contact law at one
        point: force on the machine, world frame (3); tangential state rate (2);
        normal force; relaxation rate of u)
    configuration_rate(q, v) -> qdot
    state_derivative(x, tau, fext, gravity, ground) -> xdot, fn, imu, lam
        the simulator's whole right-hand side (derive/simulation.py)
    control_dynamics(xc, tau, payload, fext, gravity, ground) -> xcdot, fn
    wheel_loads(xc, ground) -> fn
        the control-oriented model for the NMPC (derive/control_model.py)
    forward_dynamics_derivatives(q, v, tau, fext, gravity) -> dvdot_dq, dvdot_dv, dvdot_dtau, dvdot_dfext
        (q in the tangent space, see generated/README.md)
    control_dynamics_jacobian(xc, tau, payload, fext, gravity, ground) -> dxcdot_dxc, dxcdot_dtau
    wheel_loads_jacobian(xc, ground) -> dfn_dxc
        sparse Jacobians: structural non-zeros in CSC order, the pattern in the header
    contact_force_jacobian(p, pdot, u, ground) -> df_dp, df_dpdot, df_du
    contact_linearization(q, v, ground) -> p, pdot, depth, vt, dpdot_dv, dvt_dv
        (the simulator's implicit step)
    state_derivative_jacobian(x, tau, fext, gravity, ground) -> dxdot_dx, dxdot_dtau
        (models with at most STATE_JACOBIAN_POINTS contact points)

A model with ``[parameters] runtime = [...]`` adds a last input ``params`` (one entry per
run-time parameter, in that order) to every function but the control model's.

``derive_functions(model, only=names)`` derives only those functions (and the programs their
derivatives are taken of): a caller that uses a few of them (the simulator's cached model
variants) does not pay for the rest.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import symengine as se

from .. import control_model as ctl, dynamics as dyn, effects as fx
from ..contact import contact_kinematics, contact_law, gaps_of
from ..ground import NGROUND
from ..model import RUNTIME_CONTACT, Model, build_tree, runtime_symbols
from ..simulation import configuration_rate, state_derivative
from . import derivatives as dv
from .graph import Function, Tape, finish, symbol


def symbols(name: str, n: int) -> np.ndarray:
    return np.array([symbol(f"{name}_{i}") for i in range(n)], dtype=object)


def engine(x):
    """x with every SymPy expression in it (the model file's, parsed by derive/model.py: a
    run-time parameter's symbol and what it enters) converted to SymEngine, the derivation's
    engine; floats and ints stay as they are (the algorithms skip their zeros)."""
    if isinstance(x, np.ndarray):
        return np.array([engine(e) for e in x.ravel()], dtype=x.dtype).reshape(x.shape) \
            if x.dtype == object else x
    if isinstance(x, (tuple, list)):
        return type(x)(engine(e) for e in x)
    if type(x).__module__.startswith("sympy"):
        return se.sympify(x)
    return x


def engine_tree(tree):
    """The model's tree (derive/model.py's build_tree) with its SymPy entries in SymEngine."""
    return dataclasses.replace(tree, Xtree=engine(tree.Xtree), I=engine(tree.I),
                               contact_points=engine(tree.contact_points), rims=engine(tree.rims))


def ncontact(tree) -> int:
    return sum(len(p) for p in tree.contact_points) + sum(r is not None for r in tree.rims)


STATE_JACOBIAN_POINTS = 32


# the program each derivative function is taken of (derived whenever the derivative is wanted)
BASE = {"forward_dynamics_derivatives": "forward_dynamics", "state_derivative_jacobian": "state_derivative",
        "control_dynamics_jacobian": "control_dynamics", "wheel_loads_jacobian": "wheel_loads",
        "contact_force_jacobian": "contact_force", "contact_linearization": "contact_geometry"}


def derive_functions(model: Model, cse: bool = True, state_jacobian: bool = True,
                     only=None) -> list[Function]:
    """The emitted functions, in their fixed order; only: the names to derive (None: all)."""
    wanted = (lambda name: True) if only is None else set(only).__contains__
    needed = (lambda name: True) if only is None else \
        (set(only) | {BASE[n] for n in only if n in BASE}).__contains__
    # [parameters] runtime: those values stay symbols, read from a trailing `params` input of
    # every function of the full model (the control model's functions are built at the
    # baked-in values); without it, nothing changes
    rt = runtime_symbols(model)
    tree = engine_tree(build_tree(model, runtime=rt))
    rt = {k: se.sympify(s) for k, s in rt.items()}
    par = [("params", np.array(list(rt.values()), dtype=object))] if rt else []
    con = model.contact
    if rt:
        con = dataclasses.replace(con, **{k: s for k, s in rt.items() if k in RUNTIME_CONTACT})
    nq, nv, nb = model.nq, model.nv, len(model.bodies)
    q, v, vdot = symbols("q", nq), symbols("v", nv), symbols("vdot", nv)
    tau, fext, g = symbols("tau", nv - 6), symbols("fext", 6 * nb), symbols("gravity", 3)
    zero = lambda n: np.full(n, se.Integer(0), dtype=object)  # noqa: E731
    fns, made = [], {}
    tau_e, fext_e = fx.applied(model, tree, q, v, tau, fext)   # the model's active effects; none: code unchanged

    def make(name, doc, inputs, outputs, build, full_model=True, emit=True, tape=None):
        if not needed(name):
            return None
        inputs = inputs + par if full_model else inputs
        tape = tape if tape is not None else Tape()
        results = build(tape)
        outs = [(n, shape, r) for (n, shape), r in zip(outputs, results)]
        fn = made[name] = finish(name, doc, inputs, outs, tape, cse=cse)
        if emit and wanted(name):
            fns.append(fn)
        return fn

    make("forward_dynamics", "vdot = dv/dt (ABA; base part: spatial acceleration in F1)",
         [("q", q), ("v", v), ("tau", tau), ("fext", fext), ("gravity", g)], [("vdot", (nv,))],
         lambda L: [dyn.aba(tree, q, v, tau_e, fext_e, g, let=L)])
    make("mass_matrix", "joint-space inertia H(q) (CRBA)", [("q", q)], [("H", (nv, nv))],
         lambda L: [dyn.crba(tree, q, let=L)])
    make("bias_forces", "C(q, v): H vdot + C = [0; tau]",
         [("q", q), ("v", v), ("fext", fext), ("gravity", g)], [("C", (nv,))],
         lambda L: [fx.bias_forces(model, tree, q, v, fext, g, let=L)])
    make("inverse_dynamics", "[base wrench; joint torques] for a given vdot (RNEA)",
         [("q", q), ("v", v), ("vdot", vdot), ("fext", fext), ("gravity", g)], [("tau_full", (nv,))],
         lambda L: [fx.rnea(model, tree, q, v, vdot, fext, g, let=L)])

    def split(L):
        c = dyn.aba(tree, q, v, *fx.applied(model, tree, q, v, tau, zero(6 * nb)), g, let=L)
        parts = []
        for b in range(nb):
            fb = zero(6 * nb)
            fb[6 * b:6 * b + 6] = fext[6 * b:6 * b + 6]
            parts.append(dyn.aba(tree, q, zero(nv), zero(nv - 6), fb, zero(3), let=L))
        return [c, np.array(parts, dtype=object)]
    make("forward_dynamics_split", "the paper's split of vdot into velocity-product/torque/gravity "
         "part and one part per body's external force",
         [("q", q), ("v", v), ("tau", tau), ("fext", fext), ("gravity", g)],
         [("vdot_c", (nv,)), ("vdot_ext", (nb, nv))], split)

    ground = symbols("ground", NGROUND)
    npts = ncontact(tree)
    # one program for contact_kinematics, contact_gaps and contact_geometry (the base of
    # contact_linearization): contact_gaps is gaps_of(contact_kinematics), so each is the
    # same tape finished on its own outputs (dead-code elimination drops the rest)
    geo_tape, geo = Tape(), []

    def geometry(L):
        if not geo:
            p, pd = contact_kinematics(tree, q, v, ground, let=L)
            geo.extend([p, pd, *gaps_of(p, pd, ground, let=L)])
        return geo

    make("contact_kinematics", "world positions and velocities of all contact points",
         [("q", q), ("v", v), ("ground", ground)], [("p", (npts, 3)), ("pdot", (npts, 3))],
         lambda L: geometry(L)[:2], tape=geo_tape)

    make("contact_gaps", "per contact point: depth below the ground (vertical) and velocity along the "
         "ground tangents t1, t2", [("q", q), ("v", v), ("ground", ground)],
         [("depth", (npts,)), ("vt", (npts, 2))],
         lambda L: geometry(L)[2:], tape=geo_tape)

    # not emitted itself: the base of contact_linearization (below)
    contact_geometry = make("contact_geometry", "", [("q", q), ("v", v), ("ground", ground)],
                            [("p", (npts, 3)), ("pdot", (npts, 3)), ("depth", (npts,)), ("vt", (npts, 2))],
                            geometry, emit=False, tape=geo_tape)

    P, Pd, U = symbols("p", 3), symbols("pdot", 3), symbols("u", 2)
    make("contact_force", "the compliant contact law at one point; batch over points with the leading axis",
         [("p", P), ("pdot", Pd), ("u", U), ("ground", ground)], [("f", (3,)), ("udot", (2,)), ("fn", (1,)), ("lam", (1,))],
         lambda L: list(contact_law(P, Pd, U, con.stiffness, con.damping, con.friction, ground, L)))

    make("configuration_rate", "dq/dt from q and v", [("q", q), ("v", v)], [("qdot", (nq,))],
         lambda L: [configuration_rate(q, v)])

    x = symbols("x", nq + nv + 2 * npts + fx.n_states(model))   # [q, v, u, effect states]
    make("state_derivative", "the simulator's right-hand side: x = [q, v, u] -> dx/dt, normal force "
         "per body, IMU specific force in F1",
         [("x", x), ("tau", tau), ("fext", fext), ("gravity", g), ("ground", ground)],
         [("xdot", (len(x),)), ("fn", (nb,)), ("imu", (3,)), ("lam", (npts,))],
         lambda L: list(state_derivative(tree, con, x, tau, fext, g, ground, let=L, model=model)))

    # the control-oriented model (derive/control_model.py): NMPC prediction model;
    # a model without wheels has none
    if ctl.applies_to(model):
        lay = ctl.layout(model)
        xc, mp, fb = symbols("xc", lay.nx), symbols("payload", 1), symbols("fext", 6)
        make("control_dynamics", "control model (smooth soft wheel-ground force, wheels lumped, no tangential "
             "states): xc = [pos, quat, manipulator joints, w, v, their rates] -> dxc/dt, wheel normal loads",
             [("xc", xc), ("tau", tau), ("payload", mp), ("fext", fb), ("gravity", g), ("ground", ground)],
             [("xcdot", (lay.nx,)), ("fn", (len(lay.wheels),))],
             lambda L: list(ctl.control_dynamics(lay, xc, tau, mp, fb, g, ground, let=L)), full_model=False)
        make("wheel_loads", "control model: wheel normal loads f_n(xc) (the load-margin constraint)",
             [("xc", xc), ("ground", ground)], [("fn", (len(lay.wheels),))],
             lambda L: [ctl.wheel_loads(lay, xc, ground, let=L)], full_model=False)

    # derivatives: reverse-mode differentiation of the programs above (derive/emit/derivatives.py)
    if wanted("forward_dynamics_derivatives"):
        fns.append(dv.forward_dynamics_derivatives(made["forward_dynamics"], cse=cse))
    # the simulator's right-hand side: ∂xdot/∂x, ∂xdot/∂tau (EKF/MHE, implicit integrators).
    # A tangent sweep: a contact point's tangential-state directions stay in its own law
    # (fewer operations than the adjoint sweep), then CSE over the whole program (a third fewer
    # again: the built-in model's counts are in generated/README.md).  Beyond
    # STATE_JACOBIAN_POINTS contact points it is left out (the paper's 137-point polygon: the
    # implicit step uses the per-point functions instead)
    if state_jacobian and npts <= STATE_JACOBIAN_POINTS and wanted("state_derivative_jacobian"):
        fns.append(dv.sparse_jacobian(
            made["state_derivative"], "state_derivative_jacobian", "xdot", ["x", "tau"],
            "Jacobian of the simulator's right-hand side (state_derivative: xdot) with respect to x = [q, v, u] "
            "(plain coordinates, the quaternion's four components) and tau, structural non-zeros in CSC order",
            forward=True, cse=cse))
    for name, output, wrt, what in (("control_dynamics", "xcdot", ["xc", "tau"], "the control model's dynamics"),
                                    ("wheel_loads", "fn", ["xc"], "the control model's wheel loads"),
                                    # the simulator's implicit step (ssmm/sim/integrator.c, method 3)
                                    ("contact_force", "f", ["p", "pdot", "u"], "the contact law's force")):
        if made.get(name) is None or not wanted(f"{name}_jacobian"):
            continue
        fns.append(dv.sparse_jacobian(made[name], f"{name}_jacobian", output, wrt,
                                      f"Jacobian of {what} ({name}: {output}) with respect to "
                                      f"{' and '.join(wrt)}, structural non-zeros in CSC order",
                                      cse=cse))
    if npts and wanted("contact_linearization"):
        fns.append(dv.sparse_jacobian(
            contact_geometry, "contact_linearization", ["pdot", "vt"], ["v"],
            "the contact points' positions, velocities, depths and tangential velocities (as contact_kinematics "
            "and contact_gaps) and the Jacobians of the velocities with respect to v (pdot = J v, vt = J_t v), "
            "structural non-zeros in CSC order: the simulator's implicit step", primal=("p", "pdot", "depth", "vt"),
            forward=True, cse=cse and npts <= 32))   # CSE of a many-point program: long, little gain
    return fns
