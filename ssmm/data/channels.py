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

import math
from dataclasses import dataclass

import numpy as np

from derive import effects as fx
from derive.contact import static_sink
from derive.model import Model

from . import effects as identified
from .channel_names import CONTACT_CHANNELS, joint_unit
from .geometry import Geometry, geometry
from .logs import Log
from .signals import Grid, Options, Signals, by_window, kept, prepare
from .windows import Assembled, assembled, put_window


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
    for eff, theta, const in predicted_terms(model, declared_payload):
        for ch, y in eff.contribution(sig, theta, const).items():
            if ch in out:
                out[ch].values = out[ch].values - y
    for c in unusable(model, sig.geom):
        out.pop(c, None)
    return out


def predicted_terms(model: Model, declared_payload: float = 0.0) -> list:
    """[(effect, θ, constants)]: what the nominal prediction holds besides the inverse dynamics —
    a declared payload and the active effects whose terms need the contact (rolling resistance)."""
    terms = []
    if declared_payload:
        terms.append((identified.EFFECTS["payload"], [declared_payload], {}))
    for term, p in fx.active(model):
        eff = identified.EFFECTS[term.id].for_model(model)
        if not eff.in_inverse_dynamics and eff.kind != "state":
            terms.append((eff, [p[x.name] for x in eff.params], {c.name: p[c.name] for c in eff.constants}))
    return terms


def channels_by_window(log: Log, model: Model, opts: Options | None = None, declared_payload: float = 0.0,
                       rows: int | None = None, fields=("values", "mask", "reference")) -> dict[str, Channel]:
    """``channels(prepare(log, model, opts), model, declared_payload)`` with the signals never
    whole: a window at a time (signals.py ``by_window``), each channel's `fields` assembled (the
    others None) — the same numbers.  A prediction term that is not local (``Identified.local``:
    an active arm compliance's whole-log noise test) has the whole signals computed."""
    return _by_window(log, model, opts, declared_payload, rows, fields, None)[1]


def signals_and_channels(log: Log, model: Model, opts: Options | None = None, declared_payload: float = 0.0,
                         extras=(), rows: int | None = None) -> tuple[Signals, dict[str, Channel]]:
    """(``prepare(log, model, opts, extras=extras)``, ``channels_by_window``) in one pass over the
    windows: the signals with only the derived quantities `extras` whole, the channels."""
    return _by_window(log, model, opts, declared_payload, rows, ("values", "mask", "reference"), extras)


def _by_window(log, model, opts, declared_payload, rows, fields, extras):
    """(signals with `extras` or None when `extras` is None, channels): ``channels_by_window``."""
    if not all(eff.local for eff, _, _ in predicted_terms(model, declared_payload)):
        sig = prepare(log, model, opts)
        chans = channels(sig, model, declared_payload)
        return (None if extras is None else kept(sig, extras)), chans
    geom = geometry(model)
    grid = Grid.of(log, model, opts or Options(), geom)
    if grid.one_window(rows):               # (the whole log at once)
        sig = grid.whole(model, geom)
        chans = channels(sig, model, declared_payload)
        return (None if extras is None else kept(sig, extras)), chans
    out, states, units = Assembled(grid.n), Assembled(grid.n), {}
    for s, a, b, skip in by_window(grid, model, geom, rows):
        for c, ch in channels(s, model, declared_payload).items():
            units[c] = ch.unit
            for part in fields:
                out.put((c, part), getattr(ch, part), a, b, skip)
        if extras is not None:
            put_window(states, grid, s, a, b, skip, extras)
        s = ch = None        # (a window's signals gone before the next one's are made)
    A = out.arrays
    chans = {c: Channel(c, u, *(A.get((c, f)) for f in ("values", "mask", "reference"))) for c, u in units.items()}
    return (None if extras is None else assembled(states, grid, model, geom)), chans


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
