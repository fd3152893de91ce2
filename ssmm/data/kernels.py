"""The residual's emitted kernels: the model's inverse dynamics and its wheels' depth below
the ground, derived with derive/ and printed as batched NumPy (cached by content), and the
chunked evaluation that keeps a long log's temporaries small (``by_rows``) with the last few
results remembered (``remembered``)."""
from __future__ import annotations

import dataclasses
import functools
import hashlib
from pathlib import Path

import numpy as np
import sympy as sp

from derive import effects as fx
from derive import forces
from derive.contact import contact_gaps
from derive.emit.functions import symbols
from derive.emit.graph import Tape, finish
from derive.emit.targets.python.printer import NumPyPrinter
from derive.emit.render import sources_hash
from derive.ground import NGROUND
from derive.model import Model, build_tree
from derive.scalar import maximum

from ..cache import cache_dir, entry

_KERNELS: dict = {}
_THIS_SOURCE = Path(__file__).read_bytes()   # the kernels' generators and their content keys


def kernel(model: Model):
    """id(q, v, vdot) -> (N, nv): inverse dynamics with the model's active effects and
    gravity, no external force; the same derivation as the generated code
    (derive.forces.inverse_dynamics), emitted through the NumPy printer and cached.  The parameters of
    the generalized-force effects and the payload mass are inputs of the emitted function
    (``_theta``), not constants in it: identification evaluates the model at every estimate
    of them, and one kernel serves them all (a kernel costs ~1 s of SymPy to derive)."""
    shape, _ = _parametrised(model)
    fn = _emitted_kernel("id", shape, (sorted((k, sorted(v.items())) for k, v in shape.effects.items()),
                                       str(shape.payload), model.contact.wheel_contact, model.gravity),
                         _id_content, _kernel_source)
    values = dict(model.parameters)              # a payload mass may name a [parameters] entry
    theta = np.array([float(sp.sympify(v).xreplace(values)) for _, v in _theta(model)])

    def inverse_dynamics(q, v, vdot):
        return fn(q, v, vdot, theta)
    # states evaluated once (a window of a long log, an effect's stepped states): not remembered,
    # the same numbers
    inverse_dynamics.fresh = lambda q, v, vdot: fn.fresh(q, v, vdot, theta)
    return inverse_dynamics


def _theta(model: Model) -> list:
    """[(name, value)] of the kernel's parameter inputs: the parameters (not the constants) of
    the active generalized-force effects in library order, then the payload mass."""
    out = [(f"{eff.id}.{p.name}", vals[p.name]) for eff, vals in fx.active(model)
           if eff.kind == "generalized_force" for p in eff.params]
    return out + ([("payload.mass", model.payload[1])] if model.payload is not None else [])


def _parametrised(model: Model):
    """(the model with the values of ``_theta`` replaced by the symbols theta0, theta1, ...,
    those symbols): what the kernel is derived from (and keyed on)."""
    theta = symbols("theta", len(_theta(model)))
    it = iter(theta)
    effects = {eff.id: {**vals, **{p.name: next(it) for p in eff.params if eff.kind == "generalized_force"}}
               for eff, vals in fx.active(model)}
    payload = model.payload and (model.payload[0], next(it), model.payload[2])
    if "payload" in effects and payload:         # its mass is in the model's payload (modify_model)
        effects["payload"] = {"mass": payload[1]}
    return dataclasses.replace(model, effects=effects, payload=payload), theta


def wheel_depth_kernel(model: Model):
    """depth(q, ground) -> (N, wheels): how far each wheel's contact point lies below the
    ground, vertically, h(x, y) - z: derive.contact's contact point (the rim point deepest
    below the ground's tangent plane) and derive.ground's height, as the generated
    ``contact_gaps`` computes them, emitted through the NumPy printer and cached."""
    # (the wheels' geometry in the key: a model with a wheel-radius estimate applied in memory
    # has the file of the model it came from)
    wheels = tuple((b.name, repr(b.rim_radius), repr(b.contact_points)) for b in model.bodies)
    return _emitted_kernel("wheel_depth", model, wheels, _depth_content, _wheel_depth_source)


def _emitted_kernel(kind: str, model: Model, extra, content, source):
    """The batched NumPy function `source(model)` defines, from the verified cache
    (ssmm/cache.py: deriving it costs 0.5-2 s).  In a process it is found by the model
    file and `extra` (cheap); in the cache by `content(model)`: what the derivation reads,
    so that models that differ only where the kernel does not look (another file, an effect
    without a term in it) share one."""
    code = kind.encode() + _THIS_SOURCE        # the generator's own code (here, not in derive/)
    # in a process the derivation's code is the one imported, whatever derive/ holds on disk now:
    # the model file's bytes and `extra` find its kernel (hashing derive/ costs more than a small fit)
    key = hashlib.sha256(repr((kind, hashlib.sha256(model.path.read_bytes()).hexdigest(), *extra)).encode()
                         + code).hexdigest()
    if key in _KERNELS:
        return _KERNELS[key]
    digest = hashlib.sha256(repr((kind, sources_hash(), content(model))).encode() + code).hexdigest()
    path = entry(cache_dir() / "kernels" / f"{kind}_{digest[:24]}.py",
                 lambda tmp: tmp.write_text(source(model), encoding="utf-8"), f"kernel {kind}_{digest[:12]}")
    env = {"np": np}
    text = path.read_text(encoding="utf-8")
    exec(compile(text, f"<ssmm {kind} kernel {digest[:12]}>", "exec"), env)
    fn = env[f"{kind}_kernel"]
    _KERNELS[key] = remembered(fn, hashlib.sha256(text.encode()).hexdigest(), rows=ROW_ARGS[kind])
    return _KERNELS[key]


ROW_ARGS = {"id": 3, "wheel_depth": 1}     # a kernel's leading arguments with one row per sample
_RESULTS: dict = {}       # (kernel source, inputs' content) -> result: the last few evaluations
RESULTS_BYTES = 32 << 20  # ... of at most this many bytes together (a long log's: fewer of them; one
                          # beyond the signals' own results, which share theirs with the cache)


def remembered(fn, source_key: str, keep: int = 8, rows: int = 1):
    """fn(*arrays) remembering its last `keep` results by the kernel's source and the inputs'
    bytes: identification evaluates one kernel on the same states several times (the smoothing
    window halved and doubled leaves the positions as they are; the model with an effect that
    does not enter the inverse dynamics has the same kernel; the noise floor's noisy log is
    drawn with one seed).  Hashing the inputs costs a few per cent of an evaluation.  The first
    `rows` arguments hold one row per sample, which fn computes from that row alone: evaluated
    in chunks of rows (``by_rows``: its temporaries those of a chunk).  The result is returned
    read-only and shared with the cache (not a copy: a long log's inverse dynamics is held
    once, by the signals and the cache together)."""
    def fresh(*args):
        return by_rows(lambda *r: fn(*r, *args[rows:]), *args[:rows])

    def call(*args):
        h = hashlib.sha1(source_key.encode())         # (a cache key, not security: the fastest here)
        for a in args:
            a = np.ascontiguousarray(a, dtype=float)
            h.update(repr(a.shape).encode())
            h.update(a.data)
        k = h.hexdigest()
        if k not in _RESULTS:
            out = fresh(*args)
            out.setflags(write=False)
            while _RESULTS and (len(_RESULTS) >= keep or
                                sum(x.nbytes for x in _RESULTS.values()) + out.nbytes > RESULTS_BYTES):
                _RESULTS.pop(next(iter(_RESULTS)))
            _RESULTS[k] = out
        return _RESULTS[k]
    # the same evaluation, not remembered: a window of a long log's signals (signals.py
    # ``window``), whose result the assembled signals hold and none asks again
    call.fresh = fresh
    return call


def _id_content(shape: Model):
    """What ``_kernel_source`` reads of the parametrised model: the tree's joints, transforms
    and inertias, gravity, and the terms the active effects add to the inverse dynamics
    (derive.forces.applied without the contact's normal forces), with the effects that add
    them.  Effects without a term there (contact forces, the ground, sensors, a friction or
    radius change) leave it as the model without them."""
    tree = build_tree(shape)
    q, v = symbols("q", shape.nq), symbols("v", shape.nv)
    plain = lambda x: x                        # noqa: E731  (no tape: the terms as expressions)
    terms = [(e.id, str(e.joint_force(q, v, plain)), str(e.body_force(q, v, None, plain))) for e in tree.elements]
    return (_tree_content(tree, inertia=True), tuple(shape.gravity), len(_theta(shape)),
            [t for t in terms if t[1:] != ("None", "None")])


def _depth_content(model: Model):
    """What ``_wheel_depth_source`` reads of the model: the tree's kinematics and contact
    geometry and which bodies are wheels (no inertia, no effect)."""
    return _tree_content(build_tree(model), inertia=False), model.nq, model.nv, fx.base.wheels(model)


def _tree_content(tree, inertia: bool) -> tuple:
    def text(a):
        return repr(np.asarray(a).tolist())
    return (tree.parent, tuple((j.kind, j.axis) for j in tree.joints), [text(X) for X in tree.Xtree],
            [text(I) for I in tree.I] if inertia else None, [[text(p) for p in b] for b in tree.contact_points],
            [None if r is None else repr(r) for r in tree.rims])


def _batched_source(name: str, inputs, out_name: str, exprs, tape) -> str:
    """Python source of a function name(*inputs) -> (..., len(exprs)) evaluating the
    tape's expressions on a leading batch axis (derive's emitter and NumPy printer)."""
    fn = finish(name, "", inputs, [(out_name, (len(exprs),), exprs)], tape)
    pr = NumPyPrinter({s: f"{n}[..., {i}]" for n, syms in fn.inputs for i, s in enumerate(syms)})
    lines = [f"def {name}({', '.join(n for n, _ in inputs)}):",
             "    out = np.empty(np.broadcast_shapes(%s) + (%d,))"
             % ("".join(f"{n}.shape[:-1], " for n, _ in inputs), len(exprs))]
    lines += [f"    {s.name} = {pr._print(e)}" for s, e in fn.body]
    for k, e in enumerate(fn.outputs[0][2]):
        lines.append(f"    out[..., {k}] = {pr._print(e)}")
    lines.append("    return out")
    return "\n".join(lines) + "\n"


def _kernel_source(shape: Model) -> str:
    """Python source of id_kernel(q, v, vdot, theta) for the parametrised model
    (``_parametrised``; derive.forces.inverse_dynamics, NumPy printer)."""
    theta = symbols("theta", len(_theta(shape)))
    tree = build_tree(shape)
    nq, nv, nb = shape.nq, shape.nv, len(shape.bodies)
    q, v, vd = symbols("q", nq), symbols("v", nv), symbols("vdot", nv)
    zero = np.full(6 * nb, sp.Integer(0), dtype=object)
    tape = Tape()
    out = forces.inverse_dynamics(tree, q, v, vd, zero, np.array(shape.gravity, dtype=float), let=tape)
    return _batched_source("id_kernel", [("q", q), ("v", v), ("vdot", vd), ("theta", theta)], "tau_full",
                           out, tape)


def _wheel_depth_source(model: Model) -> str:
    """Python source of wheel_depth_kernel(q, ground): derive.contact.contact_gaps' depth
    of every wheel (fx.base.wheels order): at its rim point (round tyres), or the deepest of
    its points (the paper's polygon wheels)."""
    tree = build_tree(model)
    q, ground = symbols("q", model.nq), symbols("ground", NGROUND)
    tape = Tape()
    depth, _ = contact_gaps(tree, q, np.full(model.nv, sp.Integer(0), dtype=object), ground, let=tape)
    counts = [len(tree.contact_points[i]) + (tree.rims[i] is not None) for i in range(tree.nb)]
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    wheel = []
    for i, _ in fx.base.wheels(model):
        if tree.rims[i] is not None:                 # a body's rim point is its last
            wheel.append(depth[starts[i] + counts[i] - 1])
        else:
            wheel.append(functools.reduce(maximum, depth[starts[i]:starts[i] + counts[i]]))
    return _batched_source("wheel_depth_kernel", [("q", q), ("ground", ground)], "depth", wheel, tape)


ROWS = 1 << 12      # rows of a chunk of a row-wise computation (``by_rows``)


def by_rows(f, *arrays, rows: int | None = None):
    """f(*arrays) for an f that computes each row from that row alone (no filter, no difference
    across rows), `rows` rows at a time: the same numbers, with temporaries of one chunk instead
    of the whole log.  f returns an array or a dict of arrays (N, ...)."""
    n, rows = len(arrays[0]), rows or ROWS
    if n <= rows:
        return f(*arrays)
    out = None                   # (filled a chunk at a time: never the chunks and their concatenation at once)
    for i in range(0, n, rows):
        part = f(*(a[i:i + rows] for a in arrays))
        one = not isinstance(part, dict)
        part = {None: part} if one else part
        if out is None:
            out = {k: np.empty((n,) + np.shape(x)[1:], np.result_type(x)) for k, x in part.items()}
        for k, x in part.items():
            out[k][i:i + rows] = x
    return out[None] if one else out
