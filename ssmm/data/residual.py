"""The residual of a model against a measured log: per channel (channels.py, built on the
smoothed log of signals.py), its size, bias, whiteness and the signals it correlates with
(``ssmm residual``).  Why these channels and what each one checks: channels.py."""
from __future__ import annotations

import numpy as np

from derive.model import Model

from .channel_names import describe
from .channels import Channel, signals_and_channels, unusable
from .logs import Log
from .signals import Options, Signals
from .smoothing import sg_window
from .statistics import acf, ljung_box, n_effective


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


def stats(ch: Channel, sig: Signals) -> dict:
    r = ch.r
    if len(r) < 10:
        return {"n": int(len(r)), "rms": None, "bias": None, "std": None, "whiteness_p": None}
    dec = sg_window(sig.dt, sig.opts)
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


def residual_report(log: Log, model: Model, opts: Options | None = None) -> dict:
    """Per channel: the statistics of the residual over the whole log."""
    # (the states, what the correlations read, and the channels: one pass over a long log's windows)
    sig, chans = signals_and_channels(log, model, opts, float(log.meta.get("payload", 0.0) or 0.0))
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
