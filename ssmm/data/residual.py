"""The residual of a model against a measured log, on channels that need neither
the individual contact forces nor long horizons.

Why these channels.  The wheel-ground contact is so stiff (penetrations of
~0.1 mm) that its forces cannot be recomputed from measured positions, and
driving is chaotic in this model (tiny differences grow to centimetres within
seconds), so the log is never replayed open-loop.  Instead every channel is an
exact consequence of the equations of motion H(q) v̇ + C(q, v) = [0; τ] + Jᵀ f
evaluated on the measured q, v, v̇ (v̇ by Savitzky–Golay differentiation; the
torques pass through the same smoothing filter, so the balances stay consistent).
A log with gaps (or isolated spikes left out, ssmm/data/logs.py) is a set of
stretches: each is resampled, smoothed, differentiated, lagged and time-shifted on
its own and loses its own filter edges, and the rows are concatenated — nothing
reaches across a gap:

* one channel per manipulator joint (model.drive.manipulator), named after the joint (the
  CAT's ``arm``; a joint may not take the name of another channel): τ_j − ID_j.  No contact
  force enters a manipulator joint's row except at the tip (the payload point, ``fx.payload.tip``:
  the [payload] position, a frame on the last manipulator body or its contact point); samples
  with the tip near the ground are excluded.  The tip's position, velocity and acceleration
  follow the manipulator's chain (``manipulator_kinematics``: any joint axis, prismatic joints).
* ``traction``: Σ_w (τ_w − ID_w)/r − F_x, over the wheels of model.drive (any number).  Each wheel's row gives its
  longitudinal contact force (τ_w − ID_w)/r (contact below the axle); the base
  rows give the total contact force F = ID_base (all contact forces, no matter
  how they are distributed).  Along the forward axis x1 the two must agree: the
  individual forces cancel.  Samples with a base corner or the tip near the
  ground are excluded.
* ``lateral``: the yaw balance.  The base rows give the wheels' total lateral force Fy and
  their yaw moment (the wheels' longitudinal forces, from their rows, taken out), two
  equations for one lateral force per axle (the wheels of one x in F1).  While both wheels of
  an axle slide, its contact forces are −μ N_w ŝ_w (ŝ the slip direction, from the measured
  velocities and wheel rates; N_w estimated from the base rows — Fz, Mx, My — whose sums do
  not depend on the indeterminate warp), so its lateral force is −μ Σ N_w ŝ_y,w.  With at most
  one axle gripping (unknown force) the balances keep a check: the moment about the gripping
  axle, over the sliding axles' summed levers (two axles: the sliding axle's own force); with
  every axle sliding, the total lateral force.  Samples with two or more gripping axles are
  excluded.  With other than four wheels the loads are the rigid base's on equal springs
  (``Signals.loads_of``).  (A skid-steer machine turns about its more heavily loaded axle:
  that axle sticks, the others slide.)
* ``rolling``: the rolling condition of the wheels that grip: a wheel whose
  contact slips by less than ``slide_speed`` sideways (so it is not part of a
  skidding axle), carries at least ``grip_load`` of its static load (a lightly
  loaded wheel may lift), slips less than 1.5 ``slide_speed`` along x1 (not
  spinning free), pulls with less than ``grip_share`` of μN
  while the base drives straight (yaw rate below ``straight_yaw_rate``: a
  skid-steer turn slides every wheel a little) rolls without longitudinal slip, v_x − θ̇ r = 0
  at its contact point (the tangential contact deflects, it does not slide).  The
  channel sums that slip velocity over the gripping wheels; an error of a tyre's
  effective radius shows here first (θ̇ r δ per wheel).
* ``contact_height``: mean height of the wheels' contact points above the
  model's ground, plus their static Hertz sinkage (N/K)^(2/3) (~0.1 mm); the contact
  point (the rim point deepest below the ground's tangent plane) and the ground are
  the contact law's own (derive/contact.py, derive/ground.py: ``wheel_depth_kernel``).
* ``imu_x``, ``imu_y``, ``imu_z``: the IMU specific force against v̇ + ω×v − Rᵀg
  from the state stream (a check of the sensors, not of the physics).

A residual is measured minus predicted.  The yaw balance is the only other
redundancy of the base rows: with unknown lateral forces the yaw moment is no
check while the wheels stick.  Short-horizon prediction (multiple shooting) is not
used: it would need the tangential contact deformations, which are not measured.
"""
from __future__ import annotations

import dataclasses
import functools
import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.fft as sfft
import sympy as sp
from scipy.signal import lfilter, savgol_filter
from scipy.stats import chi2

from derive import effects as fx
from derive import spatial as sv
from derive.contact import contact_gaps, static_sink
from derive.emit.functions import symbols
from derive.emit.graph import Tape, finish
from derive.emit.targets.python.printer import NumPyPrinter
from derive.emit.render import input_hash, sources_hash
from derive.ground import FLAT, NGROUND
from derive.joints import basis as joint_basis
from derive.model import Model, build_tree
from derive.scalar import maximum

from ..cache import cache_dir, entry
from .errors import LogError
from .logs import SMOOTH_ORDER, SMOOTH_WINDOW, Log, layout, smoothing_samples

CHANNELS = {
    "traction": ("N", "Σ wheel traction (τ − ID)/r minus the base rows' contact force along x1"),
    "lateral": ("N", "lateral force of the sliding axles (yaw balance) minus μ Σ N ŝ_y"),
    "rolling": ("m/s", "longitudinal slip velocity of the gripping wheels (rolling without slip)"),
    "contact_height": ("m", "wheel-bottom height above the model's ground"),
    "imu_x": ("m/s^2", "IMU specific force minus v̇ + ω×v − g (x1)"),
    "imu_y": ("m/s^2", "IMU specific force minus v̇ + ω×v − g (y1)"),
    "imu_z": ("m/s^2", "IMU specific force minus v̇ + ω×v − g (z1)"),
}


def describe(channel: str) -> str:
    """What a channel is: CHANNELS' entry, or a manipulator joint's channel (named after it)."""
    if channel in CHANNELS:
        return CHANNELS[channel][1]
    return f"joint {channel}: applied torque (force, prismatic) minus inverse dynamics"


def unit_of(channel: str, geom: "Geometry | None" = None) -> str:
    """The channel's unit (a prismatic joint's channel is in N)."""
    if geom is not None and channel in geom.joints:
        return joint_unit(geom, geom.joints.index(channel))
    return CHANNELS[channel][0] if channel in CHANNELS else "N m"


def joint_unit(g: "Geometry", k: int) -> str:
    return "N" if g.prismatic[k] else "N m"


@dataclass
class Options:
    window: float = SMOOTH_WINDOW   # Savitzky–Golay window [s] (0.41)
    polyorder: int = SMOOTH_ORDER
    tip_clearance: float = 0.05     # tip at least this far above the ground [m]
    corner_clearance: float = 0.01  # base corners at least this far above the ground [m] (at most half the machine's own)
    slide_speed: float = 0.1        # slip speed above which a wheel slides [m/s]
    min_load: float = 0.2           # every wheel's estimated load above this share of its static load
    grip_share: float = 0.5         # a gripping wheel's longitudinal force below this share of mu N
    grip_load: float = 0.5          # ... and its estimated load above this share of its static load
    straight_yaw_rate: float = 0.1  # rad/s: below it the base drives straight (its wheels roll, none skids)


# --- the inverse-dynamics kernel: the model's own derivation, as vectorised NumPy -----------
_KERNELS: dict = {}
_THIS_SOURCE = Path(__file__).read_bytes()   # the kernels' generators and their content keys


def kernel(model: Model):
    """id(q, v, vdot) -> (N, nv): inverse dynamics with the model's active effects and
    gravity, no external force; the same derivation as the generated code
    (derive.effects.rnea), emitted through the NumPy printer and cached.  The parameters of
    the generalized-force effects and the payload mass are inputs of the emitted function
    (``_theta``), not constants in it: identification evaluates the model at every estimate
    of them, and one kernel serves them all (a kernel costs ~1 s of SymPy to derive)."""
    shape, _ = _parametrised(model)
    fn = _emitted_kernel("id", shape, (sorted((k, sorted(v.items())) for k, v in shape.effects.items()),
                                       str(shape.payload), model.contact.wheel_contact, model.gravity),
                         _id_content, _kernel_source)
    values = dict(model.parameters)              # a payload mass may name a [parameters] entry
    theta = np.array([float(sp.sympify(v).xreplace(values)) for _, v in _theta(model)])
    return lambda q, v, vdot: fn(q, v, vdot, theta)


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
    return _emitted_kernel("wheel_depth", model, (), _depth_content, _wheel_depth_source)


def _emitted_kernel(kind: str, model: Model, extra, content, source):
    """The batched NumPy function `source(model)` defines, from the verified cache
    (ssmm/cache.py: deriving it costs 0.5-2 s).  In a process it is found by the model
    file and `extra` (cheap); in the cache by `content(model)`: what the derivation reads,
    so that models that differ only where the kernel does not look (another file, an effect
    without a term in it) share one."""
    code = kind.encode() + _THIS_SOURCE        # the generator's own code (here, not in derive/)
    sources = sources_hash()                   # (read once for both keys)
    key = hashlib.sha256(repr((kind, input_hash(model, sources), *extra)).encode() + code).hexdigest()
    if key in _KERNELS:
        return _KERNELS[key]
    digest = hashlib.sha256(repr((kind, sources, content(model))).encode() + code).hexdigest()
    path = entry(cache_dir() / "kernels" / f"{kind}_{digest[:24]}.py",
                 lambda tmp: tmp.write_text(source(model), encoding="utf-8"), f"kernel {kind}_{digest[:12]}")
    env = {"np": np}
    text = path.read_text(encoding="utf-8")
    exec(compile(text, f"<ssmm {kind} kernel {digest[:12]}>", "exec"), env)
    fn = env[f"{kind}_kernel"]
    _KERNELS[key] = _remembered(fn, hashlib.sha256(text.encode()).hexdigest(), rows=ROW_ARGS[kind])
    return _KERNELS[key]


ROW_ARGS = {"id": 3, "wheel_depth": 1}     # a kernel's leading arguments with one row per sample
_RESULTS: dict = {}       # (kernel source, inputs' content) -> result: the last few evaluations
RESULTS_BYTES = 64 << 20  # ... of at most this many bytes together (a long log's: fewer of them)


def _remembered(fn, source_key: str, keep: int = 8, rows: int = 1):
    """fn(*arrays) remembering its last `keep` results by the kernel's source and the inputs'
    bytes: identification evaluates one kernel on the same states several times (the smoothing
    window halved and doubled leaves the positions as they are; the model with an effect that
    does not enter the inverse dynamics has the same kernel; the noise floor's noisy log is
    drawn with one seed).  Hashing the inputs costs a few per cent of an evaluation.  The first
    `rows` arguments hold one row per sample, which fn computes from that row alone: evaluated
    in chunks of rows (``by_rows``: its temporaries those of a chunk)."""
    def call(*args):
        h = hashlib.sha1(source_key.encode())         # (a cache key, not security: the fastest here)
        for a in args:
            a = np.ascontiguousarray(a, dtype=float)
            h.update(repr(a.shape).encode())
            h.update(a.data)
        k = h.hexdigest()
        if k not in _RESULTS:
            out = by_rows(lambda *r: fn(*r, *args[rows:]), *args[:rows])
            while _RESULTS and (len(_RESULTS) >= keep or
                                sum(x.nbytes for x in _RESULTS.values()) + out.nbytes > RESULTS_BYTES):
                _RESULTS.pop(next(iter(_RESULTS)))
            _RESULTS[k] = out
        return _RESULTS[k].copy()
    call.__wrapped__ = fn
    return call


def _id_content(shape: Model):
    """What ``_kernel_source`` reads of the parametrised model: the tree's joints, transforms
    and inertias, gravity, and the terms the active effects add to the inverse dynamics
    (derive.effects.applied without the contact's normal forces), with the effects that add
    them.  Effects without a term there (contact forces, the ground, sensors, a friction or
    radius change) leave it as the model without them."""
    tree = build_tree(shape)
    q, v = symbols("q", shape.nq), symbols("v", shape.nv)
    plain = lambda x: x                        # noqa: E731  (no tape: the terms as expressions)
    terms = [(eff.id, str(eff.joint_force(p, shape, tree, q, v, plain)),
              str(eff.body_force(p, shape, tree, q, v, None, plain))) for eff, p in fx.active(shape)]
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
    (``_parametrised``; derive.effects.rnea, NumPy printer)."""
    theta = symbols("theta", len(_theta(shape)))
    tree = build_tree(shape)
    nq, nv, nb = shape.nq, shape.nv, len(shape.bodies)
    q, v, vd = symbols("q", nq), symbols("v", nv), symbols("vdot", nv)
    zero = np.full(6 * nb, sp.Integer(0), dtype=object)
    tape = Tape()
    out = fx.rnea(shape, tree, q, v, vd, zero, np.array(shape.gravity, dtype=float), let=tape)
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


# --- geometry of the machine from the model -------------------------------------------------
def _rot(axis: int, t):
    """Featherstone's coordinate rotation about an axis (sv.rx/ry/rz), batched: (N, 3, 3);
    the transpose of the rotation by the quaternion [cos t/2, sin t/2 e_axis] (derive's
    quat_to_rot: one home for the rotation formulae)."""
    t = np.asarray(t, dtype=float)
    q = np.zeros(t.shape + (4,))
    q[..., 0], q[..., 1 + axis] = np.cos(t / 2), np.sin(t / 2)
    return np.swapaxes(sv.rotations(q), -1, -2)


@dataclass
class Geometry:
    """The machine's geometry in F1 at zero joint angles, from the model: the wheels in model
    order (model.drive.wheels), the manipulator joints (model.drive.manipulator, model order)
    as a chain of transforms for the tip kinematics, and where they sit in tau, q and v."""
    wheel_body: np.ndarray        # body indices of the wheels
    wheel_centre: np.ndarray      # (W, 3) in F1
    wheel_radius: np.ndarray      # (W,)
    wheel_axis: np.ndarray        # (W, 3) in F1
    contact: np.ndarray           # (W, 3) wheel contact points (below the axles) in F1
    corners: np.ndarray           # (k, 3) base contact points in F1
    total_mass: float
    wheel_tau: np.ndarray         # (W,) entries in tau
    wheel_v: np.ndarray           # (W,) entries in v
    left: np.ndarray              # (W,) the wheels on the left side (model.drive.left)
    joints: tuple = ()            # the manipulator joints' names: one residual channel each
    joint_tau: np.ndarray = None  # (M,) entries in tau
    joint_q: np.ndarray = None    # (M,) entries in q
    joint_v: np.ndarray = None    # (M,) entries in v
    joint_parent: tuple = ()      # (M,) the parent's position in ``joints``, -1 for the base
    joint_E: np.ndarray = None    # (M, 3, 3) fixed rotation of each joint frame (parent -> joint coordinates)
    joint_r: np.ndarray = None    # (M, 3) joint frame origin in the parent's frame
    joint_dir: np.ndarray = None  # (M, 3) unit axis in the joint frame (derive.joints.Joint.direction)
    prismatic: np.ndarray = None  # (M,) a prismatic joint
    tip_joint: int = 0            # position in ``joints`` of the body carrying the tip
    tip: np.ndarray = None        # (3,) tip point in that body's frame
    tip_chain: np.ndarray = None  # (M,) the joints that move the tip
    front: np.ndarray = None      # (W,) wheels ahead of the wheels' mean x (set by geometry)
    axle_x: np.ndarray = None     # (A,) the axles' x in F1, front to back (set by geometry)
    axle: np.ndarray = None       # (W,) each wheel's axle, an index into axle_x

    # the first manipulator joint: the CAT's arm (the single-joint names the effects' docs use)
    @property
    def arm_tau(self) -> int:
        return int(self.joint_tau[0])

    @property
    def arm_q(self) -> int:
        return int(self.joint_q[0])

    @property
    def arm_v(self) -> int:
        return int(self.joint_v[0])


def geometry(model: Model) -> Geometry:
    """Geometry of the model's machine (wheels from model.drive, axes from Joint.direction)."""
    tree = build_tree(model)
    names = [b.name for b in model.bodies]
    radius_of = dict(fx.base.wheels(model))
    wheels = list(model.drive.wheels)
    idx = np.array([names.index(n) for n in wheels])
    if not len(idx) or any(i not in radius_of for i in idx):
        raise ValueError(f"{model.path}: drive: the residual channels need wheels with a rim contact, "
                         f"found {', '.join(wheels) or 'none'}")
    radius = np.array([radius_of[i] for i in idx])
    X = [np.asarray(tree.Xtree[i], float) for i in range(len(names))]
    centre = np.array([sv.origin_axes(X[i])[0] for i in idx])
    axis = np.array([X[i][:3, :3].T @ np.asarray(model.bodies[i].joint.direction, float) for i in idx])
    contact = centre - radius[:, None] * np.array([0.0, 0.0, 1.0])
    corners = np.array(tree.contact_points[0], dtype=float).reshape(-1, 3) if tree.contact_points[0] else np.zeros((0, 3))
    mass = sum(float(np.asarray(I)[5, 5]) for I in tree.I)
    g = Geometry(idx, centre, radius, axis, contact, corners, mass,
                 wheel_tau=np.array([model.joint_index(n) for n in wheels]),
                 wheel_v=np.array([model.v_index(n) for n in wheels]),
                 left=np.array([model.drive.side(n) > 0 for n in wheels]))
    g.front = contact[:, 0] > contact[:, 0].mean()
    g.axle_x, g.axle = axles_of(contact)
    if [i for i, _ in fx.base.wheels(model)] != list(idx):
        raise ValueError(f"{model.path}: drive: every body with a rim contact must be a declared wheel")
    return _with_manipulator(g, model, tree, names, X)


def _with_manipulator(g: Geometry, model: Model, tree, names, X) -> Geometry:
    """The manipulator's chain (model.drive.manipulator) and its tip (fx.payload.tip)."""
    joints = tuple(model.drive.manipulator)
    if not joints:
        raise ValueError(f"{model.path}: drive.manipulator: the residual channels need at least one "
                         "manipulator joint, the model has none")
    clash = [j for j in joints if j in CHANNELS]
    if clash:
        raise ValueError(f"{model.path}: body {clash[0]!r}: a manipulator joint may not be named like the residual "
                         f"channel {clash[0]!r} (its own channel carries its name)")
    body = [names.index(j) for j in joints]
    parent = []
    for j, i in zip(joints, body):
        p = model.bodies[i].parent
        if p != 0 and p not in body:
            raise ValueError(f"{model.path}: body {j!r}: a manipulator joint must hang from the base or "
                             f"another manipulator joint, not from {names[p]!r}")
        parent.append(-1 if p == 0 else body.index(p))
    tip_body, tip_pos = fx.payload.tip(model)
    if tip_body not in body:
        raise ValueError(f"{model.path}: payload.body: the tip must be on a manipulator body, "
                         f"not on {names[tip_body]!r}")
    k = body.index(tip_body)
    chain = np.zeros(len(joints), bool)
    while k >= 0:
        chain[k] = True
        k = parent[k]
    vals = model.parameters
    g.joints = joints
    g.joint_tau = np.array([model.joint_index(j) for j in joints])
    g.joint_q = np.array([model.q_index(j) for j in joints])
    g.joint_v = np.array([model.v_index(j) for j in joints])
    g.joint_parent = tuple(parent)
    g.joint_E = np.array([X[i][:3, :3] for i in body])
    g.joint_r = np.array([sv.origin_axes(X[i])[0] for i in body])
    g.joint_dir = np.array([np.asarray(model.bodies[i].joint.direction, float) for i in body])
    g.prismatic = np.array([model.bodies[i].joint.kind == "prismatic" for i in body])
    g.tip_joint = body.index(tip_body)
    g.tip = np.array([float(sp.sympify(x).xreplace(vals)) for x in tip_pos])
    g.tip_chain = chain
    return g


def _joint_E(direction, t):
    """E (parent -> child coordinates) of a rotation by t about the unit vector `direction`,
    batched (N, 3, 3): derive.joints.axis_rotation (Rodrigues' formula transposed), through
    ``_rot`` for the coordinate axes."""
    b = joint_basis(tuple(float(x) for x in direction))
    if b is not None:
        return _rot(b[0], t if b[1] > 0 else -np.asarray(t, float))
    A = sv.skew([float(x) for x in direction])
    s, c = np.sin(t)[:, None, None], np.cos(t)[:, None, None]
    return np.eye(3) - s * A + (1 - c) * (A @ A)


def manipulator_kinematics(g: Geometry, q, v, vd) -> dict:
    """Each manipulator joint's axis and origin in F1 and the tip's position, velocity and
    acceleration relative to F1 (the base held still): forward kinematics with the
    velocity and acceleration recursion along the chain (Featherstone, RBDA section 2.9,
    for points and free vectors).  Revolute joint i with axis a_i:
    ω_i = ω_p + q̇_i a_i, α_i = α_p + q̈_i a_i + q̇_i ω_p × a_i; prismatic: the origin moves
    by q̇_i a_i, accelerates by q̈_i a_i + 2 q̇_i ω_p × a_i.
    Returns axis (N, M, 3), origin (N, M, 3), tip, tip_d, tip_dd (N, 3) and each joint body's
    frame, R (N, M, 3, 3) body -> F1 and p (N, M, 3) its origin."""
    n, M = len(q), len(g.joints)
    R = np.empty((n, M, 3, 3))                     # body -> F1
    p, w, al = np.empty((n, M, 3)), np.empty((n, M, 3)), np.empty((n, M, 3))
    pv, pa = np.empty((n, M, 3)), np.empty((n, M, 3))
    axis, origin = np.empty((n, M, 3)), np.empty((n, M, 3))
    zero, eye = np.zeros((n, 3)), np.broadcast_to(np.eye(3), (n, 3, 3))
    for k in range(M):
        par = g.joint_parent[k]
        Rp, pp, wp, ap, vp, acp = ((eye, zero, zero, zero, zero, zero) if par < 0 else
                                   (R[:, par], p[:, par], w[:, par], al[:, par], pv[:, par], pa[:, par]))
        th, thd, thdd = q[:, g.joint_q[k]], v[:, g.joint_v[k]], vd[:, g.joint_v[k]]
        R0 = Rp @ g.joint_E[k].T                  # the joint frame at zero, in F1
        a = R0 @ g.joint_dir[k]
        o = pp + Rp @ g.joint_r[k]
        d = o - pp
        ov = vp + np.cross(wp, d)
        oa = acp + np.cross(ap, d) + np.cross(wp, np.cross(wp, d))
        axis[:, k], origin[:, k] = a, o
        if g.prismatic[k]:
            R[:, k] = R0
            p[:, k] = o + th[:, None] * a
            w[:, k], al[:, k] = wp, ap
            pv[:, k] = ov + np.cross(wp, th[:, None] * a) + thd[:, None] * a
            e = th[:, None] * a
            pa[:, k] = (oa + np.cross(ap, e) + np.cross(wp, np.cross(wp, e)) + thdd[:, None] * a
                        + 2 * thd[:, None] * np.cross(wp, a))
        else:
            R[:, k] = R0 @ np.swapaxes(_joint_E(g.joint_dir[k], th), -1, -2)
            p[:, k], pv[:, k], pa[:, k] = o, ov, oa
            w[:, k] = wp + thd[:, None] * a
            al[:, k] = ap + thdd[:, None] * a + thd[:, None] * np.cross(wp, a)
    k = g.tip_joint
    rho = R[:, k] @ g.tip
    tip = p[:, k] + rho
    tip_d = pv[:, k] + np.cross(w[:, k], rho)
    tip_dd = pa[:, k] + np.cross(al[:, k], rho) + np.cross(w[:, k], np.cross(w[:, k], rho))
    return {"axis": axis, "origin": origin, "tip": tip, "tip_d": tip_d, "tip_dd": tip_dd, "R": R, "p": p}


ROWS = 1 << 15      # rows of a chunk of a row-wise computation (``by_rows``)


def by_rows(f, *arrays, rows: int | None = None):
    """f(*arrays) for an f that computes each row from that row alone (no filter, no difference
    across rows), `rows` rows at a time: the same numbers, with temporaries of one chunk instead
    of the whole log.  f returns an array or a dict of arrays (N, ...)."""
    n, rows = len(arrays[0]), rows or ROWS
    if n <= rows:
        return f(*arrays)
    parts = [f(*(a[i:i + rows] for a in arrays)) for i in range(0, n, rows)]
    if isinstance(parts[0], dict):
        return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    return np.concatenate(parts)


def first_order_lag(u, T, dt):
    """y with T y' + y = u along axis 0, exact for u linear between samples; y(0) = u(0).
    Continuous in T: T -> 0 gives y = u."""
    if T <= 1e-12:
        return u.copy()
    a = math.exp(-dt / T)
    g = T / dt * (1 - a)
    b = [1 - g, g - a]
    zi = (1 - b[0]) * u[0]                   # steady state at u[0]: y = u[0]
    y, _ = lfilter(b, [1, -a], u, axis=0, zi=np.broadcast_to(zi, (1,) + u.shape[1:]).copy())
    return y


def axles_of(contact):
    """The axles — the wheels' distinct x in F1 (to the µm), front to back — and each wheel's."""
    x = np.round(contact[:, 0], 6)
    axle_x = np.unique(x)[::-1]
    return axle_x, np.array([int(np.flatnonzero(axle_x == xi)[0]) for xi in x])


def yaw_balance(axle_x, sliding):
    """The yaw balance's check per sample (the ``lateral`` channel), from which axles slide
    (sliding (N, A)): channel = c_M (Mz + Σ y fx) + c_F Fy − Σ_a w_a F_a with F_a the sliding
    axles' friction forces.  All sliding: the total lateral force (c_M = 0, c_F = 1, w = 1).
    One axle s gripping: the moment about it, Σ_a (x_a − x_s) F_a = Mz − x_s Fy + Σ y fx, over
    L = ±Σ_a |x_a − x_s| (the sign of Σ_a (x_a − x_s); two axles: the sliding axle's force).
    Two or more gripping: no check (checked False, coefficients 0).
    Returns (c_M, c_F, w (N, A), checked (N,))."""
    n, A = sliding.shape
    cM, cF, w = np.zeros(n), np.zeros(n), np.zeros((n, A))
    gripping = ~sliding
    n_grip = gripping.sum(axis=1)
    all_slide = n_grip == 0
    cF[all_slide], w[all_slide] = 1.0, 1.0
    checked = all_slide.copy()
    if A < 2:
        return cM, cF, w, checked
    for s in range(A):
        one = gripping[:, s] & (n_grip == 1)
        lever = axle_x - axle_x[s]
        L = (np.sign(lever.sum()) or 1.0) * np.abs(lever).sum()
        cM[one], cF[one] = 1.0 / L, -axle_x[s] / L
        w[one] = lever / L
        checked |= one
    return cM, cF, w, checked


# --- the smoothed log and everything derived from it -----------------------------------------
# the lagged torques (each (N, 2) or (N, wheels)) a fit of a lag holds: the last few (a scan or
# a finite-difference step rarely returns to an older T; one that does computes it again)
LAG_ARRAYS = 8


@dataclass
class Signals:
    """The log on a uniform grid, smoothed, with the quantities the channels and the
    effects' regressors use (all in F1 unless noted; N samples):

    t, dt; q (N, nq); v, vdot (N, nv) (Savitzky–Golay); tau (N, J) smoothed applied
    torques (after an active drive lag); tau_logged (N, J) smoothed logged torques;
    id (N, nv) inverse dynamics of the model; v_lin (N, 3); wheel_rate (N, W);
    arm_rate (N,) the first manipulator joint's, joint_rate(name); wheel_radius (W,); R (N, 3, 3)
    F1 -> world; g1 (N, 3) gravity in F1; N_hat (N, W) estimated wheel loads; wheel_force (N, W)
    each wheel's longitudinal force from its row, (τ − ID)/r; wheel_axle_sliding (N, W) its axle
    skids; gripping (N, W) it rolls without slip (the rolling channel); slip (N, W, 2) slip
    velocities at the wheel contacts; sliding (N,) the yaw balance has a check (``yaw_balance``);
    lateral_weight (N, W) each wheel's weight in it; friction_moment (N,) the
    sliding-friction yaw moment per unit mu; mu; tip_F1 (N, 3); tip_load (N, 3)
    tip acceleration minus gravity; joint_axis, joint_origin (N, M, 3) the manipulator joints'
    axes and origins in F1; centroid_world (N, 2)
    of the wheel contacts; acc (N, 3) smoothed IMU or None; acc_pred (N, 3) the
    specific force from the states; valid (N,) interior samples (filter edges cut);
    bounds [(lo, hi)] the stretches without a gap (filters, lags and shifts run on each alone).
    """
    t: np.ndarray
    dt: float
    q: np.ndarray
    v: np.ndarray
    vdot: np.ndarray
    tau: np.ndarray
    tau_logged: np.ndarray
    tau_raw: np.ndarray
    id: np.ndarray
    geom: Geometry
    R: np.ndarray
    g1: np.ndarray
    ground: tuple
    mu: float
    opts: Options
    valid: np.ndarray
    acc: np.ndarray | None = None
    extras: dict = field(default_factory=dict)
    bounds: tuple = ()
    _lag_cache: dict = field(default_factory=dict, repr=False)     # key -> the first T asking for it
    _lag_arrays: dict = field(default_factory=dict, repr=False)    # key -> its lag, the last LAG_ARRAYS
    _fft_cache: list = field(default_factory=list, repr=False)
    _wheel_sums: tuple | None = field(default=None, repr=False)    # lag_change's torque sums, raw and smoothed

    def forget(self):
        """Drop the lags and spectra held for a fit (computed again, the same, if asked again)."""
        self._lag_arrays.clear()
        self._fft_cache.clear()

    def each(self, f, x):
        """f applied to every stretch of x (axis 0) on its own, concatenated."""
        return _each(self.bounds or ((0, len(self.t)),), f, x)

    @property
    def t_recorded(self):
        """Time with every gap closed to one sample interval: the clock of the recorded data
        (the held-out window is the last seconds recorded)."""
        t = np.array(self.t, dtype=float)
        for lo, _ in self.bounds[1:]:
            t[lo:] -= t[lo] - t[lo - 1] - self.dt
        return t

    # simple views
    @property
    def v_lin(self):
        return self.v[:, 3:6]

    @property
    def wheel_rate(self):
        return self.v[:, self.geom.wheel_v]

    @property
    def arm_rate(self):
        """The first manipulator joint's rate (the CAT's arm)."""
        return self.v[:, self.geom.arm_v]

    def joint_rate(self, joint: str):
        """The rate of a manipulator joint (its channel's name)."""
        g = self.geom
        return self.v[:, g.joint_v[g.joints.index(joint)]]

    @property
    def wheel_radius(self):
        return self.geom.wheel_radius

    def smooth(self, x, deriv=0):
        """Savitzky–Golay smoothing (derivative `deriv`), stretch by stretch."""
        return self.each(lambda y: _sg(y, self.dt, self.opts, deriv), x)

    def _lagged(self, key, T: float, compute):
        """A fit's lag, remembered by T rounded to 1e-9 s: a key's value is the one at the first
        T that asked for it (64 keys, then all forgotten at once).  Only the last LAG_ARRAYS
        values are held; an older key's is computed again at its first T (the same numbers)."""
        if key not in self._lag_cache:
            if len(self._lag_cache) > 64:
                self._lag_cache.clear()
                self._lag_arrays.clear()
            self._lag_cache[key] = T
        if key not in self._lag_arrays:
            if len(self._lag_arrays) >= LAG_ARRAYS:
                del self._lag_arrays[next(iter(self._lag_arrays))]
            self._lag_arrays[key] = compute(self._lag_cache[key])
        return self._lag_arrays[key]

    def lagged_wheel_torque(self, T: float):
        return self._lagged(round(float(T), 9), T, lambda T: self.smooth(
            self.each(lambda u: first_order_lag(u, T, self.dt), self.tau_raw[:, self.geom.wheel_tau])))

    def lag_change(self, T: float):
        """(Σ_w Δτ_w / r_w, Σ_w y_w Δτ_w / r_w) for Δτ = logged minus lagged wheel torques
        (first-order lag T, smoothed like sig.tau): the change of the wheels' total longitudinal
        force and of its yaw moment about x1.  Both are linear in the torques, so the lag and the
        smoothing run on the two combinations instead of the four wheels."""
        if self._wheel_sums is None:           # (the same for every T: once)
            g = self.geom
            W = np.column_stack([1.0 / g.wheel_radius, g.contact[:, 1] / g.wheel_radius])     # (wheels, 2)
            u = self.tau_raw[:, g.wheel_tau] @ W
            self._wheel_sums = (u, self.smooth(u))
        u, smooth_u = self._wheel_sums

        def compute(T):
            lagged = self.smooth(self.each(lambda x: first_order_lag(x, T, self.dt), u))
            d = smooth_u - lagged
            return d[:, 0], d[:, 1]
        return self._lagged(("change", round(float(T), 9)), T, compute)

    def loads_of(self, W):
        """Wheel loads (N, wheels) carried by a base-row wrench W (N, 6) = [moment; force] in F1:
        sum N = Fz, sum y N = Mx + zc Fy, sum x N = zc Fx - My; four wheels: warp = 0; any other
        number: the loads of a rigid base on equal springs (linear in the wheel's x and y: the
        least-norm solution of the three balances; on a symmetric four-wheel rectangle the same)."""
        P = self.geom.contact
        zc = float(P[:, 2].mean())
        b = np.column_stack([W[:, 5], W[:, 0] + zc * W[:, 4], zc * W[:, 3] - W[:, 1]])
        if len(P) == 4:
            A = np.array([np.ones(4), P[:, 1], P[:, 0], np.sign(P[:, 0]) * np.sign(P[:, 1])])
            return np.linalg.solve(A, np.column_stack([b, np.zeros(len(W))]).T).T
        return b @ np.linalg.pinv(np.array([np.ones(len(P)), P[:, 1], P[:, 0]])).T

    def friction_lateral_of(self, N):
        """Sliding-friction lateral force per unit mu, as the lateral channel weighs it
        (``lateral_weight``), for wheel loads N (N, wheels)."""
        return (-N * self.slide_dir[..., 1] * self.lateral_weight).sum(axis=1)

    def lateral(self, dMz, dFy, dfx):
        """Change of the lateral channel for a change of the base rows' yaw moment and
        lateral force (dMz, dFy, (N,)) and of the wheels' longitudinal forces (dfx, (N, wheels)):
        c_M (Mz + Σ y_w fx_w) + c_F Fy with the per-sample coefficients of ``yaw_balance``."""
        n = len(self.t)
        P = self.geom.contact
        dMz = np.broadcast_to(np.asarray(dMz, float), (n,))
        dFy = np.broadcast_to(np.asarray(dFy, float), (n,))
        dfx = np.broadcast_to(np.asarray(dfx, float), (n, len(P)))
        cM, cF = self.extras["yaw_coefficients"]
        return cM * (dMz + dfx @ P[:, 1]) + cF * dFy

    def shift(self, x, d: float):
        """x(t - d): a band-limited (Fourier phase) shift, which keeps the noise's
        variance; linear interpolation would average neighbouring samples and so
        'explain' noise by a fractional delay.  Each stretch on its own, its ends padded
        with edge values."""
        return self.each(lambda y: self._shift(y, d), x)

    def _shift(self, x, d: float):
        n = len(x)
        pad = min(n, int(abs(d) / self.dt) + 64)
        m = 1 << int(np.ceil(np.log2(n + 2 * pad)))
        # the padded signal's spectrum is the same for every shift of one size (a fit tries many)
        hit = [F for (xx, key), F in self._fft_cache if xx is x and key == (pad, m)]
        if hit:
            F = hit[0]
        else:
            F = sfft.rfft(np.pad(x, ((pad, pad), (0, 0)), mode="edge"), m, axis=0)
            self._fft_cache[:] = self._fft_cache[-7:] + [((x, (pad, m)), F)]
        f = np.fft.rfftfreq(m, self.dt)
        y = sfft.irfft(F * np.exp(-2j * np.pi * f * d)[:, None], m, axis=0)
        return y[pad:pad + n]


_rotations = _remembered(sv.rotations, "derive.spatial.rotations")


def _sg_window(dt, opts):
    return smoothing_samples(dt, opts.window, opts.polyorder)


def _each(bounds, f, x):
    """f applied to every stretch [lo, hi) of x (axis 0) on its own, concatenated: no filter,
    lag or shift reaches across a gap."""
    if len(bounds) == 1:
        return f(x)
    return np.concatenate([f(x[lo:hi]) for lo, hi in bounds], axis=0)


def _sg(x, dt, opts, deriv=0):
    w = _sg_window(dt, opts)
    return savgol_filter(x, w, opts.polyorder, deriv=deriv, delta=dt, axis=0, mode="interp")


def uniform(log: Log, med: float | None = None):
    """(t, q, v, tau, acc, dt) of one stretch on a uniform grid of interval `med` (default its
    median interval; linear interpolation when its samples are not within 1 % of it)."""
    t = log.t
    dt = np.diff(t)
    med = float(np.median(dt)) if med is None else med
    if np.max(np.abs(dt - med)) <= 0.01 * med:
        return t, log.q, log.v, log.tau, log.acc, med
    tu = np.arange(t[0], t[-1] + 0.5 * med, med)
    tu = tu[tu <= t[-1]]

    def rs(a):
        return None if a is None else np.column_stack([np.interp(tu, t, a[:, k]) for k in range(a.shape[1])])
    q = rs(log.q)
    q[:, 3:7] /= np.linalg.norm(q[:, 3:7], axis=1, keepdims=True)
    return tu, q, rs(log.v), rs(log.tau), rs(log.acc), med


def prepare(log: Log, model: Model, opts: Options | None = None, geom: Geometry | None = None) -> Signals:
    opts = opts or Options()
    check_layout(log, model)
    t, q, v_raw, tau_raw, acc_raw, dt, bounds = stretches(log, opts)
    n = len(t)
    geom = geom or geometry(model)
    w = _sg_window(dt, opts)
    valid = np.zeros(n, bool)
    for lo, hi in bounds:
        valid[lo + w // 2: hi - w // 2] = True

    def sg(x, deriv=0):
        return _each(bounds, lambda y: _sg(y, dt, opts, deriv), x)
    v = sg(v_raw)
    vdot = sg(v_raw, deriv=1)
    tau_logged = sg(tau_raw)
    tau = tau_logged.copy()
    for eff, p in fx.active(model):
        if eff.kind == "state":          # drive lag: the applied torques lag the logged commands
            # (restarted at each stretch's first sample: its state across a gap is unknown)
            tau[:, geom.wheel_tau] = sg(_each(bounds, lambda u: first_order_lag(u, p["T"], dt),
                                              tau_raw[:, geom.wheel_tau]))
    ID = kernel(model)(q, v, vdot)
    R = _rotations(q[:, 3:7])
    g1 = np.einsum("nji,j->ni", R, np.asarray(model.gravity, dtype=float))
    ground = tuple(log.meta.get("ground", FLAT))
    ground = tuple(float(x) for x in fx.ground(model, list(ground)))
    sig = Signals(t=t, dt=dt, q=q, v=v, vdot=vdot, tau=tau, tau_logged=tau_logged, tau_raw=tau_raw, id=ID,
                  geom=geom, R=R, g1=g1, ground=ground, mu=float(model.contact.friction), opts=opts,
                  valid=valid, acc=None if acc_raw is None else sg(acc_raw), bounds=tuple(bounds))
    _derived(sig, model)
    return sig


def check_layout(log: Log, model: Model) -> None:
    """The log carries the model's joints (ssmm/data/log_format.py ``layout``), else LogError
    naming both: a log read for another machine, or read without its model."""
    want = layout(model).joints
    if tuple(log.layout.joints) != want or log.q.shape[1] != model.nq or log.tau.shape[1] != len(want):
        raise LogError(f"{log.path}: the log has the joints {', '.join(log.layout.joints)}; the model {model.name} "
                       f"({model.path}) has {', '.join(want)} (read the log for this model: "
                       "ssmm/data/logs.py read_log(path, model=...))")


def stretches(log: Log, opts: Options):
    """(t, q, v, tau, acc, dt, bounds): the log's stretches without a gap, each on a uniform grid
    of the log's median interval (``uniform``), concatenated; bounds [(lo, hi)] locate them.
    A stretch shorter than three smoothing windows is left out (the reader already left out
    those too short for the default window; a longer --window needs more); none long enough:
    LogError."""
    dt = log.dt
    w = _sg_window(dt, opts)
    parts = [uniform(log.slice(slice(lo, hi)), dt) for lo, hi in log.stretches]
    long = [p for p in parts if len(p[0]) >= 3 * w]
    if not long:
        n = max(len(p[0]) for p in parts)
        where = " in the longest stretch between gaps" if len(parts) > 1 else ""
        raise LogError(f"{log.path}: too few samples for the smoothing window: {n} rows{where}, at least {3 * w} "
                       f"needed (window {opts.window:g} s = {w} samples; see --window)")
    if len(long) == 1:
        t, q, v, tau, acc, _ = long[0]
        return t, q, v, tau, acc, dt, [(0, len(t))]
    ends = np.cumsum([len(p[0]) for p in long])
    cat = [None if long[0][k] is None else np.concatenate([p[k] for p in long]) for k in range(5)]
    return (*cat, dt, list(zip([0, *ends[:-1]], ends)))


def _derived(sig: Signals, model: Model):
    g, o = sig.geom, sig.opts
    q, v, vd = sig.q, sig.v, sig.vdot
    w, vl = v[:, :3], v[:, 3:6]
    pos = q[:, :3]
    nw = len(g.wheel_radius)
    # tip kinematics along the manipulator's chain, relative to F1; then the base's motion added
    kin = by_rows(lambda *a: {k: x for k, x in manipulator_kinematics(g, *a).items() if k not in ("R", "p")},
                  q, v, vd)
    tip, rho_d, rho_dd = kin["tip"], kin["tip_d"], kin["tip_dd"]
    sig.extras["joint_axis"], sig.extras["joint_origin"] = kin["axis"], kin["origin"]
    a_o = vd[:, 3:6] + np.cross(w, vl)
    alpha = vd[:, :3]
    a_tip = a_o + np.cross(alpha, tip) + np.cross(w, np.cross(w, tip)) + 2 * np.cross(w, rho_d) + rho_dd
    sig.extras["tip_F1"] = tip
    sig.extras["tip_load"] = a_tip - sig.g1
    # clearances above the local ground: the plane of the wheel contacts (z1 = zc in F1), so
    # that they hold whatever the (possibly undeclared) ground slope
    zc = float(g.contact[:, 2].mean())
    sig.extras["tip_clearance"] = tip[:, 2] - zc
    sig.extras["corner_clearance"] = (np.full(len(q), np.inf) if not len(g.corners)
                                      else np.full(len(q), float(g.corners[:, 2].min()) - zc))
    cx, cy = [], []
    for k in range(nw):
        cw = pos + sig.R @ g.wheel_centre[k]
        cx.append(cw[:, 0])
        cy.append(cw[:, 1])
    # each wheel's contact point above the ground: the contact law's own point and ground
    # (derive/contact.py, derive/ground.py), as the simulator sees it
    sig.extras["wheel_height"] = -wheel_depth_kernel(model)(q, np.asarray(sig.ground, dtype=float))
    sig.extras["centroid_world"] = np.column_stack([np.mean(cx, axis=0), np.mean(cy, axis=0)])
    # wheel loads from the base rows: sum N = Fz, sum y N = Mx + zc Fy, sum x N = zc Fx - My, warp = 0
    ID = sig.id
    Mx, My, Fx, Fy, Fz = ID[:, 0], ID[:, 1], ID[:, 3], ID[:, 4], ID[:, 5]
    P = g.contact
    N_hat = sig.loads_of(ID[:, :6])
    sig.extras["N_hat"] = N_hat
    weight = g.total_mass * float(np.linalg.norm(model.gravity))
    loaded = (N_hat > o.min_load * weight / nw).all(axis=1)
    # a wheel lifting and landing is smeared over the smoothing window: drop the whole window
    ns = _sg_window(sig.dt, o)
    loaded = ~(sig.each(lambda x: np.convolve(x, np.ones(2 * ns + 1), mode="same"), (~loaded).astype(float)) > 0)
    sig.extras["loaded"] = loaded
    # slip at the wheel contacts
    slip = np.empty((len(q), nw, 2))
    for k in range(nw):
        vc = vl + np.cross(w, P[k]) + v[:, 6 + k][:, None] * np.cross(g.wheel_axis[k], P[k] - g.wheel_centre[k])
        slip[:, k] = vc[:, :2]
    speed = np.linalg.norm(slip, axis=2)
    sdir = slip / np.maximum(speed, 1e-9)[..., None]
    sig.extras["slip"] = slip
    sl = speed > o.slide_speed
    axles = np.column_stack([sl[:, g.axle == a].all(axis=1) for a in range(len(g.axle_x))])
    sig.extras["axle_sliding"] = axles
    cM, cF, weight_axle, checked = yaw_balance(g.axle_x, axles)
    sig.extras["yaw_coefficients"] = (cM, cF)
    sig.extras["lateral_weight"] = weight_axle[:, g.axle]
    sig.extras["sliding"] = checked
    sig.extras["slide_dir"] = sdir
    sig.extras["friction_lateral"] = sig.friction_lateral_of(N_hat)
    # gripping wheels: no sideways slip, loaded, their axle not skidding, and a longitudinal force
    # (from the wheel's own row) well inside the friction cone (else the tyre spins or skids)
    fx_w = (sig.tau[:, g.wheel_tau] - ID[:, g.wheel_v]) / g.wheel_radius     # each wheel's row: its longitudinal force
    sig.extras["wheel_force"] = fx_w
    sig.extras["wheel_axle_sliding"] = axles[:, g.axle]
    grip = (np.abs(slip[..., 1]) < o.slide_speed) & (N_hat > o.grip_load * weight / nw)
    grip &= np.abs(slip[..., 0]) < 1.5 * o.slide_speed          # not spinning freely (a lifted wheel)
    grip &= np.abs(fx_w) < o.grip_share * sig.mu * np.maximum(N_hat, 0.0)
    grip &= (np.abs(w[:, 2]) < o.straight_yaw_rate)[:, None]     # driving straight: no skid steering
    grip &= ~sig.wheel_axle_sliding
    sig.extras["gripping"] = grip
    # IMU prediction from the state stream
    sig.extras["acc_pred"] = vd[:, 3:6] + np.cross(w, vl) - sig.g1


def _extra(name):
    return property(lambda self: self.extras[name])


for _n in ("tip_F1", "tip_load", "N_hat", "slip", "slide_dir", "sliding", "axle_sliding", "lateral_weight",
           "friction_lateral", "centroid_world",
           "gripping", "wheel_force", "wheel_axle_sliding", "joint_axis", "joint_origin",
           "acc_pred", "tip_clearance", "corner_clearance", "wheel_height", "loaded"):
    setattr(Signals, _n, _extra(_n))


# --- the channels -------------------------------------------------------------------------------
@dataclass
class Channel:
    name: str
    unit: str
    values: np.ndarray      # residual, full length (N,)
    mask: np.ndarray        # samples that belong to the channel
    reference: np.ndarray   # the measured quantity it is a residual of (for normalising)

    @property
    def r(self):
        return self.values[self.mask]


def channels(sig: Signals, model: Model, declared_payload: float = 0.0) -> dict[str, Channel]:
    g, o = sig.geom, sig.opts
    ID, tau = sig.id, sig.tau
    clear = sig.valid & (sig.tip_clearance > o.tip_clearance)
    # (a machine built lower than twice the margin, the Husky's contact box 9 mm above its wheels'
    # contact plane, is held to half its own static clearance)
    corner = min(o.corner_clearance, 0.5 * float(np.max(sig.corner_clearance, initial=0.0)))
    base_clear = clear & (sig.corner_clearance > corner) & sig.loaded
    out = {}
    # a wheel lifting and landing (loaded = False) is a violent event that the smoothing
    # cannot follow consistently: dropped from every physics channel
    for k, j in enumerate(g.joints):             # one channel per manipulator joint, named after it
        jt, jv = g.joint_tau[k], g.joint_v[k]
        out[j] = Channel(j, joint_unit(g, k), tau[:, jt] - ID[:, jv], clear & sig.loaded, tau[:, jt])
    trac_w = sig.wheel_force
    out["traction"] = Channel("traction", "N", trac_w.sum(axis=1) - ID[:, 3], base_clear, trac_w.sum(axis=1))
    lat = sig.lateral(ID[:, 2], ID[:, 4], trac_w)
    out["lateral"] = Channel("lateral", "N", lat - sig.mu * sig.friction_lateral, base_clear & sig.sliding, lat)
    grip = sig.gripping
    out["rolling"] = Channel("rolling", "m/s", (sig.slip[..., 0] * grip).sum(axis=1), base_clear & grip.any(axis=1),
                             (np.abs(sig.wheel_rate) * g.wheel_radius * grip).sum(axis=1))
    # predicted: each wheel sunk by its static Hertz deflection (N / K)^(2/3) (~0.1 mm)
    sink = static_sink(np.maximum(sig.N_hat, 0.0), model.contact.stiffness)
    out["contact_height"] = Channel("contact_height", "m", (sig.wheel_height + sink).mean(axis=1), base_clear,
                                    sig.q[:, 2])
    if sig.acc is not None:
        for k, ax in enumerate("xyz"):
            out[f"imu_{ax}"] = Channel(f"imu_{ax}", "m/s^2", sig.acc[:, k] - sig.acc_pred[:, k],
                                       sig.valid & sig.loaded, sig.acc[:, k])
    # what the nominal prediction holds besides the inverse dynamics: a declared payload and the
    # active effects whose terms need the contact (rolling resistance)
    terms = []
    if declared_payload:
        terms.append((fx.EFFECTS["payload"], [declared_payload], {}))
    for eff, p in fx.active(model):
        if not eff.in_inverse_dynamics and eff.kind != "state":
            terms.append((eff, [p[x.name] for x in eff.params], {c.name: p[c.name] for c in eff.constants}))
    for eff, theta, const in terms:
        for ch, y in eff.contribution(sig, theta, const).items():
            if ch in out:
                out[ch].values = out[ch].values - y
    for c in unusable(model, sig.geom):
        out.pop(c, None)
    return out


CONTACT_CHANNELS = ("traction", "lateral", "rolling", "contact_height")


def unusable(model: Model, geom: Geometry | None = None) -> dict[str, str]:
    """Channels this model's own wheel geometry makes unusable, with the reason.

    The channels above assume a round wheel in continuous contact below its axle.  A
    polygon rim of n points (the paper's 32-gon, ``wheel_contact = "points"``) drops by
    r (1 - cos(π/n)) between two vertices; where that exceeds the static sink
    (N/K)^(2/3), the wheels leave the ground at every vertex while rolling (the model
    hops: its own behaviour, not a missing effect), the contact force is a train of
    impacts no 100 Hz log resolves, and every channel built on the wheel contact —
    and the IMU check, whose smoothed states and specific force then disagree by the
    impacts — is left out rather than read as evidence."""
    return _polygon_rims(model, geom or geometry(model))


def _polygon_rims(model: Model, geom: Geometry) -> dict[str, str]:
    """``unusable``'s polygon-rim rule."""
    if model.contact.wheel_contact != "points":
        return {}
    n = model.contact.wheel_points
    drop = float(np.max(geom.wheel_radius)) * (1 - math.cos(math.pi / n))
    load = geom.total_mass * float(np.linalg.norm(model.gravity)) / len(geom.wheel_radius)
    sink = static_sink(load, model.contact.stiffness)
    if drop <= sink:
        return {}
    why = (f"{n}-point polygon rims: {drop * 1e3:.2f} mm drop between rim points against a "
           f"{sink * 1e3:.2f} mm static sink, the wheels hop while rolling (the model's own behaviour)")
    return {c: why for c in CONTACT_CHANNELS + ("imu_x", "imu_y", "imu_z")}


# --- statistics ----------------------------------------------------------------------------------
def acf(x, nlags):
    x = np.asarray(x, float) - np.mean(x)
    n = len(x)
    if n < 3:
        return np.zeros(nlags + 1)
    f = sfft.rfft(x, 1 << int(np.ceil(np.log2(2 * n))))      # zero-padded to a power of two (fast)
    c = sfft.irfft(f * np.conj(f))[:nlags + 1] / n
    return c / c[0] if c[0] > 0 else np.zeros(nlags + 1)


def n_effective(x) -> float:
    """Effective sample size of an autocorrelated series (Geyer's initial positive
    sequence of autocorrelation pairs)."""
    n = len(x)
    if n < 4:
        return float(n)
    rho = acf(x, min(n - 1, 2000))
    s = 0.0
    for k in range(1, len(rho) - 1, 2):
        pair = rho[k] + rho[k + 1]
        if pair <= 0:
            break
        s += pair
    return float(np.clip(n / (1 + 2 * s), 1.0, n))


def ljung_box(x, decimate: int, lags: int = 20):
    """(Q, p-value, lags) of the Ljung–Box test on the series decimated by the filter
    length (consecutive smoothed samples are correlated by construction)."""
    y = np.asarray(x)[::max(decimate, 1)]
    n = len(y)
    h = int(min(lags, max(1, n // 5)))
    if n < 10:
        return 0.0, 1.0, h
    rho = acf(y, h)[1:]
    Q = n * (n + 2) * np.sum(rho ** 2 / (n - np.arange(1, h + 1)))
    return float(Q), float(chi2.sf(Q, h)), h


def stats(ch: Channel, sig: Signals) -> dict:
    r = ch.r
    if len(r) < 10:
        return {"n": int(len(r)), "rms": None, "bias": None, "std": None, "whiteness_p": None}
    dec = _sg_window(sig.dt, sig.opts)
    Q, p, h = ljung_box(r, dec)
    rho = acf(r, 5 * dec)
    ref = ch.reference[ch.mask]
    out = {"n": int(len(r)), "rms": float(np.sqrt(np.mean(r ** 2))), "bias": float(np.mean(r)),
           "std": float(np.std(r)), "normalised_rms": float(np.sqrt(np.mean(r ** 2)) / max(np.sqrt(np.mean(ref ** 2)), 1e-300)),
           "n_eff": n_effective(r), "ljung_box_Q": Q, "whiteness_p": p, "ljung_box_lags": h,
           "acf": {f"{k * sig.dt:.3g}s": float(rho[k]) for k in (1, dec // 2, dec, 2 * dec, 5 * dec) if k < len(rho)}}
    corr = {}
    for name, x in correlates(sig).items():
        xs = x[ch.mask]
        if np.std(xs) > 0 and np.std(r) > 0:
            corr[name] = float(np.corrcoef(r, xs)[0, 1])
    out["correlation"] = dict(sorted(corr.items(), key=lambda kv: -abs(kv[1]))[:6])
    return out


def correlates(sig: Signals) -> dict:
    """The signals a residual is compared with (the manipulator's per joint, named after it)."""
    v, g = sig.v, sig.geom
    wheels = sig.tau[:, g.wheel_tau]
    out = {f"tau_{j}": sig.tau[:, g.joint_tau[k]] for k, j in enumerate(g.joints)}
    out.update({"tau_wheels": wheels.sum(axis=1),
                "dtau_wheels/dt": sig.smooth(sig.tau_raw[:, g.wheel_tau].sum(axis=1), deriv=1),
                "tau_left-right": wheels[:, g.left].sum(axis=1) - wheels[:, ~g.left].sum(axis=1)})
    for k, j in enumerate(g.joints):
        rate = v[:, g.joint_v[k]]
        out.update({f"q_{j}": sig.q[:, g.joint_q[k]], f"dq_{j}": rate, f"sign(dq_{j})": np.sign(rate),
                    f"ddq_{j}": sig.vdot[:, g.joint_v[k]]})
    out.update({"vx": v[:, 3], "|v|v_x": np.linalg.norm(v[:, 3:6], axis=1) * v[:, 3], "wz": v[:, 2],
                "ax": sig.vdot[:, 3], "sign(wheel rate)": np.sign(sig.wheel_rate).sum(axis=1),
                "x": sig.q[:, 0], "y": sig.q[:, 1], "t": sig.t})
    return out


def residual_report(log: Log, model: Model, opts: Options | None = None) -> dict:
    """Per channel: the statistics of the residual over the whole log."""
    sig = prepare(log, model, opts)
    chans = channels(sig, model, float(log.meta.get("payload", 0.0) or 0.0))
    tr = sig.t_recorded
    out = {"log": str(log.path), "model": str(model.path), "samples": int(len(sig.t)),
           "duration": float(tr[-1] - tr[0]), "stretches": [[float(sig.t[lo]), float(sig.t[hi - 1])]
                                                          for lo, hi in sig.bounds],
           "left_out": unusable(model, sig.geom),
           "channels": {name: {"unit": ch.unit, "what": describe(name), **stats(ch, sig)}
                        for name, ch in chans.items()}}
    if log.left_out:         # gaps, isolated spikes (ssmm/data/logs.py): one line each
        out["notices"] = list(log.left_out)
    return out
