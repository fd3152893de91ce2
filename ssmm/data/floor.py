"""The sensors' noise floor of each residual channel.

A residual at round-off level (a noise-free log of the very model, 1e-12 m/s²) is
no evidence of anything, however structured it looks: statistics on it would
"find" effects of 1e-11.  The floor of a channel is what the default sensors
(ssmm/sim/sensors.py) would put into it: the log with that noise added, pushed
through the same residual computation, minus the residual of the log as given —
the noise propagated through the smoothing, the inverse dynamics and the channel
balances, with no analytic shortcut.  Identification treats a channel's residual
as never smaller than its floor (ssmm/data/identify/decision.py): an effect must explain
more than the sensors could resolve, and structure below the floor is not
reported as unexplained.  On a log whose own noise is at least the sensors', the
floor changes nothing.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from ..sim.sensors import Noise, add_noise
from .logs import Log
from .channels import channels_by_window


def noisy_channels(log: Log, model, opts, declared_payload: float, noise: Noise | None = None,
                   seed: int = 12345) -> dict[str, tuple]:
    """channel -> (values, mask) of the log with the sensors' noise added: what ``floor_of``
    compares with the clean channels.  Only these are kept (not the noisy signals nor the
    channels' references into them), so that a caller can compute the clean signals after
    this, never holding both; a long log's noisy signals are made a window at a time
    (``channels_by_window``: never whole; issue 30)."""
    noise = noise or Noise()
    rng = np.random.default_rng(seed)
    q, v, tau, acc = add_noise(log.t, log.q, log.v, log.tau, log.acc, noise, rng)
    noisy = channels_by_window(dataclasses.replace(log, q=q, v=v, tau=tau, acc=acc), model, opts, declared_payload,
                               fields=("values", "mask"))
    # (a channel's values as its own array: not a view keeping a noisy signal of several columns)
    return {c: (ch.values if ch.values.base is None else ch.values.copy(), ch.mask) for c, ch in noisy.items()}


def floor_of(clean: dict, noisy: dict) -> dict[str, float]:
    """channel -> RMS of noisy minus clean values where both channels have samples
    (``noisy``: ``noisy_channels``)."""
    out = {}
    for c, ch in clean.items():
        if c not in noisy:
            continue
        values, mask = noisy[c]
        m = ch.mask & mask
        d = values[m] - ch.values[m]
        d = d[np.isfinite(d)]
        out[c] = float(np.sqrt(np.mean(d * d))) if len(d) else 0.0
    return out
