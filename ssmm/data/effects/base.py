"""What identification knows of an effect: the residual channels it shows in, its regressors
written against the signals of ssmm/data/signals.py, which channels fix its parameters, what
a log resolves of it, the manoeuvre that excites it.  Under the id of its model term
(derive/effects/<id>.py: parameters, bounds, the force or state it adds to the dynamics),
which ``term`` holds; a sensor effect (imu_bias, time_offset, torque_time_offset) changes the
measurements, not the machine, and has no term: it lives here only, its parameters with it.

Regressors: ``regressors(sig, const)`` -> {channel: (X (N, k), x0 (N,) or None)} such that
the channel residual (measured minus predicted by the nominal model) is approximately
X @ theta + x0, theta the effect's identified parameters in the order of ``params``.
Nonlinear effects set ``linear = False`` and provide ``contribution(sig, theta, const)`` ->
{channel: (N,)} instead; the engine fits them with scipy.optimize.least_squares.

``sig`` is the Signals object of ssmm/data/signals.py (documented there): the smoothed log on
a uniform grid plus derived quantities (inverse dynamics, normal-force estimates, slip
velocities, tip kinematics, ...).
"""
from __future__ import annotations

import copy
import math

import numpy as np

from derive.effects.base import Param  # noqa: F401  (a sensor effect's parameters)

# in an effect's ``channels``: the channel of each manipulator joint (named after the joint)
JOINTS = "joints"


class Identified:
    """The identification half of one effect (one instance per effect, ``EFFECT`` of its module)."""
    term = None                  # the model effect (derive/effects/<id>.py); None: a sensor or Machine effect
    channels: tuple = ()         # residual channels the effect shows in (JOINTS: the manipulator joints', channels_on)
    # the channels whose data determine the parameters (None: all of ``channels``); the others
    # carry the effect's prediction at those values but do not pull the estimate (a channel
    # whose first-order regressor is biased)
    fit_channels: tuple | None = None
    linear: bool = True
    measurement: bool = False    # a sensor effect: reported apart, never written into the model
    in_inverse_dynamics: bool = False   # its term is part of the derived inverse dynamics (the residual's kernel)
    in_model: bool = True        # False: identified and reported, not written into the model file (Machine)
    excite: str = ""             # the manoeuvre that shows this effect most clearly
    theta0: tuple = ()           # nonlinear effects: starting point
    # its regressors at a sample read the signals within a few smoothing windows of it (no
    # statistic of the whole log, no recursion, no shift): computed a window at a time, the
    # same numbers (ssmm/data/windows.py; tests/test_windows.py holds each that says so)
    local: bool = False
    # the signals' derived quantities (signals.py extras) its regressors and contribution read,
    # directly or through a Signals method (lateral: yaw_coefficients; friction_lateral_of:
    # slip, lateral_weight): the design lets the others go (tests/test_windows.py holds them)
    reads: tuple = ()

    # --- what the model term says (a sensor effect, without one, sets these itself) -------
    @property
    def id(self) -> str:
        return self.term.id

    @property
    def title(self) -> str:
        return self.term.title

    @property
    def kind(self) -> str:
        return "measurement" if self.term is None else self.term.kind

    @property
    def params(self) -> tuple:
        return () if self.term is None else self.term.params

    @property
    def constants(self) -> tuple:
        return () if self.term is None else self.term.constants

    @property
    def options(self) -> tuple:
        return () if self.term is None else self.term.options

    def applies(self, model) -> bool:
        """Whether the effect can describe this machine (its term's answer; a sensor: any)."""
        return True if self.term is None else self.term.applies(model)

    def for_wheels(self, wheels: tuple) -> "Identified":
        """This effect on a machine with the wheels `wheels` (model.drive order): itself, unless
        its term's parameters are per wheel (derive Effect.for_wheels)."""
        if self.term is None:
            return self
        term = self.term.for_wheels(tuple(wheels))
        if term is self.term:
            return self
        key = (id(self), tuple(wheels))
        if key not in _BOUND:
            out = copy.copy(self)
            out.term = term
            _BOUND[key] = out
        return _BOUND[key]

    def for_model(self, model) -> "Identified":
        """``for_wheels`` with the model's declared wheels (model.drive)."""
        return self.for_wheels(tuple(getattr(getattr(model, "drive", None), "wheels", ())))

    def unit_of(self, name: str) -> str:
        """The unit of the parameter `name` ("" if it has none of that name)."""
        return next((p.unit for p in self.params + self.constants if p.name == name), "")

    # --- identification --------------------------------------------------------------------
    def channels_on(self, joints, const=None) -> tuple:
        """The residual channels on a machine with the manipulator joints `joints`: ``channels``
        with JOINTS standing for every manipulator joint's channel (each named after its joint)."""
        out = []
        for c in self.channels:
            out += list(joints) if c == JOINTS else [c]
        return tuple(out)

    def fits_on(self, channel: str) -> bool:
        """Whether the data of this channel take part in fixing the parameters (fit_channels)."""
        return self.fit_channels is None or channel in self.fit_channels

    def regressors(self, sig, const) -> dict:
        raise NotImplementedError

    def contribution(self, sig, theta, const) -> dict:
        """Channel contributions for parameters theta (linear effects: X theta + x0)."""
        out = {}
        for ch, (X, x0) in self.regressors(sig, const).items():
            y = X @ np.asarray(theta, dtype=float)
            out[ch] = y if x0 is None else y + x0
        return out

    def resolution(self, sig) -> dict:
        """{parameter: the smallest magnitude a log sampled like sig resolves at all} (default
        none): an estimate below it is negligible, whatever its statistics."""
        return {}

    def negligible(self, values: dict, sig) -> bool:
        res = self.resolution(sig)
        return any(abs(values[k]) < r for k, r in res.items())

    def model_values(self, theta, model) -> dict:
        """Identified theta -> the parameter values written into the model file."""
        return {p.name: float(x) for p, x in zip(self.params, theta)}

    def describe(self) -> dict:
        return {"id": self.id, "title": self.title, "kind": self.kind,
                "parameters": {p.name: {"unit": p.unit, "bounds": [p.lo, p.hi], "doc": p.doc}
                               for p in self.params},
                "constants": {p.name: {"unit": p.unit, "default": p.default, "doc": p.doc}
                              for p in self.constants},
                "channels": list(self.channels), "measurement": self.measurement}


# the per-wheel instances (wheel_radius on a machine's wheels), by effect and wheels
_BOUND: dict = {}


class Sensor(Identified):
    """A sensor effect: its own id, title and parameters (no model term)."""
    id = title = ""
    measurement = True


class Machine(Identified):
    """A property of the machine that the derived model cannot carry (no symbolic term: the
    tree's joints are rigid): its own id, title and parameters, identified and reported as
    an effect of the machine (``effect_found``), never written into the model file
    (derive.effects.RUNTIME names it so that a model file naming one is told why)."""
    id = title = ""
    kind = "machine"
    in_model = False


class JointIdentified(Identified):
    """An effect in one manipulator joint (derive/effects/base.py JointEffect): its only
    channel is that joint's (the option ``joint``, default the first manipulator joint)."""

    def channels_on(self, joints, const=None) -> tuple:
        j = (const or {}).get("joint") or (joints[0] if joints else None)
        return (j,) if j in joints else ()

    def joint_channel(self, sig, const) -> str:
        """The channel (= joint name) of this effect on the log's machine."""
        return (const or {}).get("joint") or sig.geom.joints[0]


def cross_correlation(a, b, maxlag: int):
    """(lags, c): c[k] = Σ_t a(t) b(t - lags[k]) / (|a| |b|) for lags -maxlag … maxlag
    (FFT, zero-padded; a peak at lag L means a follows b by L samples)."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    size = 1 << int(np.ceil(np.log2(2 * len(a))))
    xc = np.fft.irfft(np.fft.rfft(a, size) * np.conj(np.fft.rfft(b, size)), size)
    lags = np.arange(-maxlag, maxlag + 1)
    norm = math.sqrt(float(np.dot(a, a)) * float(np.dot(b, b))) or 1.0
    return lags, xc[lags % size] / norm
