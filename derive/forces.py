"""The force elements of the tree and the one place each algorithm adds them.

A model's active effects with a force or a state (derive/effects: friction, drag, rolling
resistance, drive lag, ...) are attached to its tree when the tree is built (derive/tree.py
``build_tree``, ``Tree.elements``): one ``ForceElement`` per effect, in library order, as
Drake puts a ForceElement on its MultibodyTree.  An element is plain data: its id, the
generalized forces it adds on the joints, the spatial forces it adds on the bodies, and its
extra states with their rates (each a function of the state, scalar-generic: float, SymPy,
SymEngine, CasADi).  derive/dynamics.py stays the book's algorithms on the bare tree; the
functions below are those algorithms with the elements added, each through ``applied``
(the forces) and ``state_rates`` (the extra states), the only places they enter:

    H vdot + C = [0; tau + Q] + J^T (fext + F)                       (RBDA eq. 1.1, 9.1)

Q = Σ element.joint_force (nv - 6), F = Σ element.body_force (6 per body, [moment; force]
in the body frame about its origin, like fext).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

import numpy as np

from .dynamics import _identity, aba, rnea

if TYPE_CHECKING:
    from .tree import Tree


def _none(*args):
    return None


@dataclass(frozen=True)
class ForceElement:
    """One active effect on the tree: what it adds to the equations of motion."""
    id: str
    joint_force: Callable = _none    # (q, v, let) -> nv - 6 generalized forces Q on the joints, or None
    # (q, v, fn_body, let) -> 6 nb spatial forces F on the bodies, or None; fn_body: the total
    # normal contact force per body (the simulator's right-hand side), None elsewhere
    body_force: Callable = _none
    nstates: int = 0                 # extra states, appended to the simulator's state after u
    state_rate: Callable | None = None   # (q, v, z, tau, let) -> (tau applied, dz/dt) of its nstates states


def applied(tree: Tree, q, v, tau, fext, fn_body=None, let=_identity):
    """(tau + Q, fext + F): the joint torques and body wrenches with the tree's force elements
    added — the one place their forces enter every algorithm.  ``fn_body`` (the total normal
    contact force per body) is given inside the simulator's right-hand side and None in the
    contact-free functions, where an element that needs it (rolling resistance) adds nothing.
    The inputs themselves come back when no element has a term, so that the code of a model
    without effects is unchanged."""
    tq = _sum(e.joint_force(q, v, let) for e in tree.elements)
    fb = _sum(e.body_force(q, v, fn_body, let) for e in tree.elements)
    if tq is not None:
        tau = _add(tau, tq)
    if fb is not None:
        fext = _add(fext, fb)
    return tau, fext


def forward_dynamics(tree: Tree, q, v, tau, fext, gravity, let=_identity):
    """vdot: ABA (RBDA Table 7.1) with the force elements' Q and F."""
    return aba(tree, q, v, *applied(tree, q, v, tau, fext, None, let), gravity, let)


def inverse_dynamics(tree: Tree, q, v, vdot, fext, gravity, let=_identity):
    """[base wrench; joint torques] tau such that H vdot + C = [0; tau + Q] + J^T (fext + F):
    RNEA (RBDA Table 5.1) with the elements' F among the external forces, minus their Q."""
    q_joint, fext = applied(tree, q, v, np.zeros(len(v) - 6, dtype=int), fext, None, let)
    out = rnea(tree, q, v, vdot, fext, gravity, let)
    if not any(_nonzero(e) for e in q_joint):
        return out
    return np.concatenate([out[:6], _add(out[6:], [-e for e in q_joint])])


def bias_forces(tree: Tree, q, v, fext, gravity, let=_identity):
    """C(q, v) with the force elements (H vdot + C = [0; tau]): inverse dynamics at vdot = 0."""
    v = np.asarray(v)
    return inverse_dynamics(tree, q, v, np.zeros(len(v), dtype=v.dtype), fext, gravity, let)


def n_states(tree: Tree) -> int:
    """The number of extra states the tree's elements carry."""
    return sum(e.nstates for e in tree.elements)


def state_rates(tree: Tree, q, v, z, tau, let=_identity):
    """(tau applied, dz/dt) for the extra states z (``n_states`` entries, the elements' in their
    order) — the one place the elements' states enter the simulator's right-hand side."""
    zdot, k = [], 0
    for e in tree.elements:
        if not e.nstates:
            continue
        tau, zd = e.state_rate(q, v, list(z[k:k + e.nstates]), tau, let)
        zdot.extend(zd)
        k += e.nstates
    return tau, zdot


def _sum(parts):
    parts = [p for p in parts if p is not None]
    if not parts:
        return None
    out = list(parts[0])
    for p in parts[1:]:
        out = [a + b for a, b in zip(out, p)]
    return out


def _add(a, b):
    """a + b elementwise, as an object array when either holds symbols, else as floats."""
    return np.array([x + y for x, y in zip(a, b)], dtype=object if _symbolic(a, b) else float)


def _nonzero(e) -> bool:
    return not (isinstance(e, (int, float, np.integer, np.floating)) and e == 0)


def _symbolic(*xs) -> bool:
    for x in xs:
        if isinstance(x, np.ndarray) and x.dtype != object:      # numbers only (the simulator's hook)
            continue
        for e in np.asarray(x, dtype=object).ravel():
            t = type(e)
            if t is float or t is int or t is np.float64:
                continue
            if not isinstance(e, (int, float)) and not np.isscalar(e) or t.__module__.startswith(("sympy", "casadi")):
                return True
    return False
