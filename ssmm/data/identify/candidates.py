"""The candidates: the library's effects that apply to the model (one per manipulator joint for
a joint's effect), less the model's own, and the design of them on a log — its channels with
the sensor checks applied, the held-out window set aside, the sensors' noise floor
(fit.py holds the design itself)."""
from __future__ import annotations

from derive.model import Model

from .. import effects as fx
from .. import evidence, heap
from ..channels import channels
from ..floor import floor_of, noisy_channels
from ..logs import Log
from ..signals import KEPT_AFTER_DESIGN, Options, prepare
from .fit import Cand, Design
from .settings import Settings


def candidates(model: Model, joints, ids):
    """[(key, effect, constants)] of the library effects `ids` that apply to the model: an effect in
    one joint (derive/effects/base.py JointEffect) once per manipulator joint, keyed by its id in
    the first (the CAT's arm) and ``<id>@<joint>`` in the others (``joint`` among its constants).
    A key of `ids` may itself name a joint (``<id>@<joint>``: the selected effects' refits)."""
    out = []
    for k in ids:
        eid, _, only = k.partition("@")
        eff = fx.EFFECTS[eid].for_model(model)
        if not eff.applies(model):
            continue
        const = {c.name: c.default for c in eff.constants}
        if "joint" not in eff.options:
            out.append((eid, eff, const))
            continue
        for i, j in enumerate(joints):
            key = eid if i == 0 else f"{eid}@{j}"
            if not only or only == j:
                out.append((key, eff, const if i == 0 else {**const, "joint": j}))
    return out


def effect_id(key: str) -> str:
    """The library id of a candidate's key (``<id>`` or ``<id>@<joint>``)."""
    return key.partition("@")[0]


def options_of(cand: Cand, key: str) -> dict:
    """A result entry's ``effect`` (library id) and ``options`` (the joint) when its key names a
    joint other than the default one (``candidates``)."""
    opts = {o: cand.const[o] for o in cand.effect.options if o in cand.const}
    return {"effect": cand.effect.id, "options": opts} if key != cand.effect.id else {}


def train_test(sig, st: Settings):
    """(train, test, holdout): the held-out window is the last `holdout` seconds recorded (gaps
    closed, Signals.t_recorded); filter edges (not valid) are in neither."""
    t = sig.t_recorded
    hold = st.holdout_for(t[-1] - t[0])
    test = t > t[-1] - hold
    return ~test & sig.valid, test & sig.valid, hold


def design(log: Log, model: Model, st: Settings, opts: Options, ids, checks=None) -> tuple[Design, object]:
    """The weighted design of the candidate effects `ids` (less the model's own) on the log;
    ``checks`` (evidence.sensor_checks): the channels and samples they leave out."""
    declared = float(log.meta.get("payload", 0.0) or 0.0)
    # the noisy log's channels first: its signals are gone before the log's own are made
    noisy = noisy_channels(log, model, opts, declared) if st.noise_floor else None
    heap.trim()
    sig = prepare(log, model, opts)
    chans = evidence.apply_checks(checks, log, sig, channels(sig, model, declared))
    train, test, _ = train_test(sig, st)
    floor = floor_of(chans, noisy) if noisy is not None else {}
    del noisy
    D = Design(sig, chans, train, test, st, floor, model)
    todo = [(key, eff, const) for key, eff, const in candidates(model, sig.geom.joints, ids)
            if eff.id not in model.effects and any(c in chans for c in eff.channels_on(sig.geom.joints, const))]
    # the nonlinear fits first, before any candidate's columns are held (a fit's lags, spectra and
    # residual vectors are the design's largest temporaries); then every candidate's columns in
    # order, each derived quantity of the signals let go once no candidate left reads it
    sig.release(_read_after(todo))
    fitted = {}
    for key, eff, const in todo:
        if not eff.linear:
            fitted[key] = D.fit_nonlinear(eff, const)
            sig.forget()         # its fit's remembered lags and spectra (computed again, the same, if asked)
            heap.trim()
    sig.id = None                # (read by the channels and one fit's start, ``initial``: no regressor reads it)
    for i, (key, eff, const) in enumerate(todo):
        D.add(eff, const, key, fitted.get(key))
        sig.forget()             # its remembered lags and spectra: not needed by the next
        sig.release(_read_after(todo[i + 1:]))
        heap.trim()
    D.finalize()
    heap.trim()
    return D, sig


def _read_after(todo) -> set:
    """The signals' derived quantities still read: by the candidates `todo` (``Identified.reads``)
    and by the decision, its report and apply (signals.py ``KEPT_AFTER_DESIGN``)."""
    return set(KEPT_AFTER_DESIGN).union(*(eff.reads for _, eff, _ in todo))
