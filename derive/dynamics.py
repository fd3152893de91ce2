"""Rigid-body dynamics of the floating-base tree (Featherstone, RBDA ch. 5-7, 9).

One derivation for every scalar type (float, SymPy, CasADi), as free functions
on a ``Tree`` (the model) and the state.  Conventions:

* q = [x, y, z, qw, qx, qy, qz, joint angles...]: F1 origin in the world frame,
  unit quaternion rotating F1 coordinates into world coordinates;
* v = [ω; v_O] of the base in F1 coordinates, then joint rates;
* vdot = dv/dt: its base part is the spatial acceleration of the base in F1
  (Featherstone's convention, and the paper's: a_1 contains -ω×v);
* fext: one spatial force [moment; force] per body, in the body's own frame
  about its origin; gravity: a vector in the world frame.

``let`` is an optional hook applied to intermediate results: the code generator
uses it to name subexpressions (keeping symbolic expressions small); numerically
it is the identity.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from . import spatial as sv
from .joints import add_along, along, joint_transform, project, times_S
if TYPE_CHECKING:          # the tree is data (derive/model.py); the algorithms only read it
    from .tree import Tree


def _identity(x):
    return x


def base_gravity(q, gravity):
    """Gravity in F1 coordinates: R^T g."""
    R = sv.quat_to_rot(q[3], q[4], q[5], q[6])
    return R.T @ sv.array(gravity)


def link_transforms(tree: Tree, q, let=_identity):
    """^iX_λ(i) for every body but the root (None at index 0)."""
    Xup = [None]
    for i in range(1, tree.nb):
        Xup.append(let(joint_transform(tree.joints[i], q[6 + i]) @ tree.Xtree[i]))
    return Xup


def _fext(fext, i):
    return None if fext is None else sv.array(fext[6 * i:6 * i + 6])


def _vec(x):
    return x if isinstance(x, np.ndarray) else sv.array(list(x))


def rnea(tree: Tree, q, v, vdot, fext=None, gravity=None, let=_identity):
    """Inverse dynamics (RNEA, Table 5.1) of the floating-base tree.

    Returns the generalized force [f_base (6); τ_joints]: the spatial force the
    free joint would have to supply (zero in reality) and the joint torques."""
    q, v, vdot = _vec(q), _vec(v), _vec(vdot)
    g1 = base_gravity(q, tree.gravity if gravity is None else gravity)
    ag = np.concatenate([sv.array([0, 0, 0]), g1])
    Xup = link_transforms(tree, q, let)
    vel = [v[:6]]
    acc = [vdot[:6] - ag]              # gravity as a fictitious base acceleration
    f = []
    for i in range(tree.nb):
        if i > 0:
            vJ = along(tree.joints[i], v[5 + i], v.dtype)
            aJ = along(tree.joints[i], vdot[5 + i], v.dtype)
            vi = let(Xup[i] @ vel[tree.parent[i]] + vJ)
            ai = let(Xup[i] @ acc[tree.parent[i]] + aJ + sv.crm(vi) @ vJ)
            vel.append(vi)
            acc.append(ai)
        Ii = tree.I[i]
        fi = Ii @ acc[i] + sv.crf(vel[i]) @ (Ii @ vel[i])
        fe = _fext(fext, i)
        if fe is not None:
            fi = fi - fe
        f.append(let(fi))
    tau = [None] * tree.nb
    for i in range(tree.nb - 1, 0, -1):
        tau[i] = project(tree.joints[i], f[i])
        p = tree.parent[i]
        f[p] = let(f[p] + Xup[i].T @ f[i])
    return np.concatenate([f[0], sv.array(tau[1:])]) if tree.nb > 1 else f[0]


def crba(tree: Tree, q, let=_identity):
    """Joint-space mass matrix H(q) (CRBA, Table 6.2), floating base."""
    q = _vec(q)
    Xup = link_transforms(tree, q, let)
    IC = [np.array(I) for I in tree.I]
    for i in range(tree.nb - 1, 0, -1):
        p = tree.parent[i]
        IC[p] = let(IC[p] + Xup[i].T @ IC[i] @ Xup[i])
    n = 5 + tree.nb
    H = np.full((n, n), 0, dtype=object)
    H[:6, :6] = IC[0]
    for i in range(1, tree.nb):
        F = times_S(tree.joints[i], IC[i])    # IC_i S_i
        H[5 + i, 5 + i] = project(tree.joints[i], F)
        j = i
        while tree.parent[j] > 0:
            F = Xup[j].T @ F
            j = tree.parent[j]
            H[5 + i, 5 + j] = H[5 + j, 5 + i] = project(tree.joints[j], F)
        F = Xup[j].T @ F                      # into the base frame
        H[5 + i, :6] = F
        H[:6, 5 + i] = F
    return sv.array(H.tolist())


def bias_forces(tree: Tree, q, v, fext=None, gravity=None, let=_identity):
    """C(q, v): velocity-product, gravity and external-force terms, H vdot + C = [0; τ]."""
    v = _vec(v)
    return rnea(tree, q, v, np.zeros(len(v), dtype=v.dtype), fext, gravity, let)


def ldl_solve(A, b, let=_identity):
    """Solve A x = b for symmetric positive-definite A by an LDLᵀ factorisation,
    written out so that it works on symbolic entries."""
    n = len(b)
    L = [[0] * n for _ in range(n)]
    D = [0] * n
    for j in range(n):
        d = A[j][j] - sum(L[j][k] * L[j][k] * D[k] for k in range(j))
        D[j] = let(d)
        for i in range(j + 1, n):
            L[i][j] = let((A[i][j] - sum(L[i][k] * L[j][k] * D[k] for k in range(j))) / D[j])
    y = [0] * n
    for i in range(n):
        y[i] = let(b[i] - sum(L[i][k] * y[k] for k in range(i)))
    x = [0] * n
    for i in range(n - 1, -1, -1):
        x[i] = let(y[i] / D[i] - sum(L[k][i] * x[k] for k in range(i + 1, n)))
    return sv.array(x)


def invariant_leaves(tree: Tree) -> set:
    """Leaf bodies whose spatial inertia is invariant under their own joint's
    motion: crf(S) I - I crm(S) = 0 exactly (a wheel: axisymmetric about its axle,
    centre of mass on it).  Seen from the parent such a body's (articulated)
    inertia does not depend on its joint angle, so the algorithms may use the
    constant ^iX_λ(i) at q_i = 0 for it — exact, and it removes the angle from
    those terms of the generated code."""
    parents = set(tree.parent)
    out = set()
    for i in range(1, tree.nb):
        I = tree.I[i]
        if i in parents or np.asarray(I).dtype == object:
            continue
        S = tree.joints[i].motion_subspace()[:, 0]
        if np.array_equal(sv.crf(S) @ I, I @ sv.crm(S)):
            out.add(i)
    return out


def aba(tree: Tree, q, v, tau, fext=None, gravity=None, let=_identity):
    """Forward dynamics (articulated-body algorithm, Table 7.1, floating base as in
    section 9.3): returns vdot.  The base's 6x6 articulated inertia is solved by
    LDLᵀ, never inverted symbolically.

    An invariant leaf (see ``invariant_leaves``: a wheel) is handled in its
    non-rotating joint frame, where its inertia is the same and the transform
    from the parent is the constant X_tree; only its external force is rotated
    (X_J(q)ᵀ f).  Exact, and it keeps the wheel angles out of the recursion."""
    q, v, tau = _vec(q), _vec(v), _vec(tau)
    g1 = base_gravity(q, tree.gravity if gravity is None else gravity)
    ag = np.concatenate([sv.array([0, 0, 0]), g1])
    invariant = invariant_leaves(tree)
    Xup = [None] + [tree.Xtree[i] if i in invariant else
                    let(joint_transform(tree.joints[i], q[6 + i]) @ tree.Xtree[i]) for i in range(1, tree.nb)]
    nb = tree.nb
    vel, c, IA, pA = [v[:6]], [None], [], []
    for i in range(nb):
        if i > 0:
            vJ = along(tree.joints[i], v[5 + i], v.dtype)
            vi = let(Xup[i] @ vel[tree.parent[i]] + vJ)
            vel.append(vi)
            c.append(let(sv.crm(vi) @ vJ))
        Ii = tree.I[i]
        IA.append(np.array(Ii))
        p = sv.crf(vel[i]) @ (Ii @ vel[i])
        fe = _fext(fext, i)
        if fe is not None:
            if i in invariant:
                fe = joint_transform(tree.joints[i], q[6 + i]).T @ fe
            p = p - fe
        pA.append(let(p))
    U, d, u = [None] * nb, [None] * nb, [None] * nb
    for i in range(nb - 1, 0, -1):
        U[i] = times_S(tree.joints[i], IA[i])
        d[i] = let(project(tree.joints[i], U[i]))
        u[i] = let(tau[i - 1] - project(tree.joints[i], pA[i]))
        Ia = let(IA[i] - sv.scale(1 / d[i], np.outer(U[i], U[i])))
        pa = Ia @ c[i] + sv.scale(u[i] / d[i], U[i]) + pA[i]
        p = tree.parent[i]
        IA[p] = let(IA[p] + Xup[i].T @ Ia @ Xup[i])
        pA[p] = let(pA[p] + Xup[i].T @ pa)
    a0 = ldl_solve(IA[0].tolist(), (-pA[0]).tolist(), let)      # a1 - a_g
    acc = [a0]
    qdd = []
    for i in range(1, nb):
        ai = Xup[i] @ acc[tree.parent[i]] + c[i]
        qddi = let((u[i] - U[i] @ ai) / d[i])
        ai = add_along(tree.joints[i], ai, qddi)
        acc.append(let(ai))
        qdd.append(qddi)
    return np.concatenate([a0 + ag, sv.array(qdd)]) if qdd else a0 + ag
