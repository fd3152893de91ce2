"""The builders of the generated functions: the derivation run on SymEngine symbols with a tape.

What each function is (inputs, outputs and shapes, the program a derivative is taken of, CSE,
guard, who calls it) is declared once in derive/emit/registry.py; the signatures are listed in
generated/README.md.  Here: one builder per primal program (``BUILDERS``), the context they read
(the model's tree, contact law, input symbols, sizes), and ``derive_functions``, which builds,
finishes and differentiates them in the registry's order (derive/emit/build.py does the same
with a store of finished products, in parallel).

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

from .. import control_model as ctl, dynamics as dyn, forces
from ..contact import contact_kinematics, contact_law, gaps_of
from ..ground import NGROUND
from ..model import RUNTIME_CONTACT, Model, build_tree, runtime_symbols
from ..simulation import configuration_rate, state_derivative
from . import derivatives as dv, registry as reg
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


# the builders of the primal programs, one per declaration of derive/emit/registry.py without
# ``of`` (a derivative is built from its declaration): each takes the derivation's context and
# the tape, and returns the outputs in the declared order
# the model's active effects are its tree's force elements: derive/forces.py adds them
def _forward_dynamics(c, L):
    return [forces.forward_dynamics(c.tree, c.q, c.v, c.tau, c.fext, c.g, let=L)]


def _mass_matrix(c, L):
    return [dyn.crba(c.tree, c.q, let=L)]


def _bias_forces(c, L):
    return [forces.bias_forces(c.tree, c.q, c.v, c.fext, c.g, let=L)]


def _inverse_dynamics(c, L):
    return [forces.inverse_dynamics(c.tree, c.q, c.v, c.vdot, c.fext, c.g, let=L)]


def _forward_dynamics_split(c, L):
    nb, nv, zero = c.nb, c.nv, _zeros
    vc = forces.forward_dynamics(c.tree, c.q, c.v, c.tau, zero(6 * nb), c.g, let=L)
    parts = []
    for b in range(nb):
        fb = zero(6 * nb)
        fb[6 * b:6 * b + 6] = c.fext[6 * b:6 * b + 6]
        parts.append(dyn.aba(c.tree, c.q, zero(nv), zero(nv - 6), fb, zero(3), let=L))
    return [vc, np.array(parts, dtype=object)]


# one program for contact_kinematics, contact_gaps and contact_geometry (the base of
# contact_linearization): contact_gaps is gaps_of(contact_kinematics), so each is the
# same tape finished on its own outputs (dead-code elimination drops the rest)
def _geometry(c, L):
    if not c.geo:
        p, pd = contact_kinematics(c.tree, c.q, c.v, c.ground, let=L)
        c.geo.extend([p, pd, *gaps_of(p, pd, c.ground, let=L)])
    return c.geo


def _contact_force(c, L):
    con = c.con
    return list(contact_law(c.P, c.Pd, c.U, con.stiffness, con.damping, con.friction, c.ground, L))


def _configuration_rate(c, L):
    return [configuration_rate(c.q, c.v)]


def _state_derivative(c, L):
    return list(state_derivative(c.tree, c.con, c.x, c.tau, c.fext, c.g, c.ground, let=L, model=c.model))


def _control_dynamics(c, L):
    return list(ctl.control_dynamics(c.lay, c.xc, c.tau, c.payload, c.fb, c.g, c.ground, let=L))


def _wheel_loads(c, L):
    return [ctl.wheel_loads(c.lay, c.xc, c.ground, let=L)]


BUILDERS = {"forward_dynamics": _forward_dynamics, "mass_matrix": _mass_matrix, "bias_forces": _bias_forces,
            "inverse_dynamics": _inverse_dynamics, "forward_dynamics_split": _forward_dynamics_split,
            "contact_kinematics": lambda c, L: _geometry(c, L)[:2],
            "contact_gaps": lambda c, L: _geometry(c, L)[2:], "contact_geometry": _geometry,
            "contact_force": _contact_force, "configuration_rate": _configuration_rate,
            "state_derivative": _state_derivative, "control_dynamics": _control_dynamics,
            "wheel_loads": _wheel_loads}
SHARED_TAPE = {"contact_kinematics": "geometry", "contact_gaps": "geometry", "contact_geometry": "geometry"}
if set(BUILDERS) != {d.builder for d in reg.FUNCTIONS if d.of is None}:     # one registry: no drift
    raise ImportError(f"builders {sorted(BUILDERS)} do not match the primal declarations of derive/emit/registry.py")


def _zeros(n):
    return np.full(n, se.Integer(0), dtype=object)


class _Context:
    """What the builders read: the model's tree, contact law, input symbols and sizes."""

    def __init__(self, model: Model):
        # [parameters] runtime: those values stay symbols, read from a trailing `params` input of
        # every function of the full model (the control model's functions are built at the
        # baked-in values); without it, nothing changes
        rt = runtime_symbols(model)
        self.model, self.tree = model, engine_tree(build_tree(model, runtime=rt))
        rt = {k: se.sympify(s) for k, s in rt.items()}
        self.params = np.array(list(rt.values()), dtype=object) if rt else None
        con = model.contact
        if rt:
            con = dataclasses.replace(con, **{k: s for k, s in rt.items() if k in RUNTIME_CONTACT})
        self.con = con
        nq, nv, nb = model.nq, model.nv, len(model.bodies)
        self.nq, self.nv, self.nb = nq, nv, nb
        self.q, self.v, self.vdot = symbols("q", nq), symbols("v", nv), symbols("vdot", nv)
        self.tau, self.fext, self.g = symbols("tau", nv - 6), symbols("fext", 6 * nb), symbols("gravity", 3)
        self.ground = symbols("ground", NGROUND)
        self.npts = ncontact(self.tree)
        self.P, self.Pd, self.U = symbols("p", 3), symbols("pdot", 3), symbols("u", 2)
        self.x = symbols("x", nq + nv + 2 * self.npts + forces.n_states(self.tree))   # [q, v, u, effect states]
        self.geo = []
        self.wheels = ctl.applies_to(model)     # the control-oriented model: NMPC; none without wheels
        if self.wheels:
            self.lay = ctl.layout(model)
            self.xc, self.payload, self.fb = symbols("xc", self.lay.nx), symbols("payload", 1), symbols("fext", 6)
        self.inputs = {"q": self.q, "v": self.v, "vdot": self.vdot, "tau": self.tau, "gravity": self.g,
                       "ground": self.ground, "p": self.P, "pdot": self.Pd, "u": self.U, "x": self.x}
        if self.wheels:
            self.inputs.update(xc=self.xc, payload=self.payload)

    def sizes(self) -> dict:
        """The model's sizes the registry's shapes name."""
        out = {"nq": self.nq, "nv": self.nv, "ntau": self.nv - 6, "nfext": 6 * self.nb, "nb": self.nb,
               "npts": self.npts, "nx": len(self.x), "nground": NGROUND,
               "nparams": 0 if self.params is None else len(self.params)}
        if self.wheels:
            out.update(nxc=self.lay.nx, nwheels=len(self.lay.wheels))
        return out

    def input(self, d: reg.Declaration, name: str):
        if name == "fext":           # the full model's per-body wrenches; the control model's one
            return self.fext if d.full_model else self.fb
        return self.inputs[name]

    def has(self, d: reg.Declaration, state_jacobian: bool) -> bool:
        """Whether this model has the declared function (its ``when``)."""
        return {reg.ALWAYS: True, reg.CONTACT: self.npts > 0, reg.WHEELS: self.wheels,
                reg.FEW_POINTS: state_jacobian and self.npts <= reg.STATE_JACOBIAN_POINTS}[d.when]


def _shape(shape, sizes) -> tuple:
    return tuple(s if isinstance(s, int) else sizes[s] for s in shape)


def derive_functions(model: Model, cse: bool = True, state_jacobian: bool = True,
                     only=None) -> list[Function]:
    """The emitted functions, in the registry's order; only: the names to derive (None: all)."""
    wanted = (lambda name: True) if only is None else set(only).__contains__
    needed = (lambda name: True) if only is None else reg.needed(only).__contains__
    c = _Context(model)
    sizes = c.sizes()
    par = [("params", c.params)] if c.params is not None else []
    fns, made, tapes = [], {}, {}
    for d in reg.FUNCTIONS:
        if not needed(d.name) or not c.has(d, state_jacobian):
            continue
        policy = cse and (d.cse is True or (d.cse is not False and c.npts <= d.cse))
        if d.of is None:
            inputs = [(n, c.input(d, n)) for n, _ in d.inputs] + (par if d.full_model else [])
            tape = tapes.setdefault(SHARED_TAPE[d.name], Tape()) if d.name in SHARED_TAPE else Tape()
            results = BUILDERS[d.builder](c, tape)
            outs = [(n, _shape(shape, sizes), r) for (n, shape), r in zip(d.outputs, results)]
            fn = made[d.name] = finish(d.name, d.doc, inputs, outs, tape, cse=policy)
        elif made.get(d.of) is None:
            continue
        elif d.name == "forward_dynamics_derivatives":     # dense blocks, q in the tangent space
            fn = dv.forward_dynamics_derivatives(made[d.of], cse=policy)
        else:
            fn = dv.sparse_jacobian(made[d.of], d.name, list(d.differentiate), list(d.wrt), d.doc,
                                    primal=d.primal, forward=d.sweep == "forward", cse=policy)
        if d.emitted and wanted(d.name):
            fns.append(fn)
    return fns
