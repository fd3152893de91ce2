"""Effect.fit_channels (ssmm/data/identify/fit.py, Design): the parameters of an effect are fixed by
the channels it names; the others carry its prediction at those values without pulling the
estimate (a channel whose first-order regressor is biased, as wheel_radius's lateral one)."""
from types import SimpleNamespace

import numpy as np
import pytest

from derive.effects.base import Effect, Param
from ssmm.data.identify import Design, Settings
from ssmm.data.channels import Channel

N = 4000


class Gain(Effect):
    """y_c = θ x_c in two channels; the regressor handed over for channel "a" is 1.5 x_a
    (biased), the one for "b" exact."""
    id = "gain"
    params = (Param("k", "-", -10.0, 10.0, "gain"),)
    channels = ("a", "b")

    def __init__(self, fit=None):
        self.fit_channels = fit

    def regressors(self, sig, const):
        return {"a": (1.5 * sig.xa[:, None], None), "b": (sig.xb[:, None], None)}


def _design(effect, names=("a", "b"), truth=2.0):
    rng = np.random.default_rng(4)
    sig = SimpleNamespace(t=np.arange(N) * 0.01, dt=0.01, xa=rng.normal(size=N), xb=rng.normal(size=N))
    ys = {"a": truth * sig.xa + 0.01 * rng.normal(size=N), "b": truth * sig.xb + 0.01 * rng.normal(size=N)}
    chans = {c: Channel(c, "-", ys[c], np.ones(N, bool), ys[c]) for c in names}
    train = np.ones(N, bool)
    D = Design(sig, chans, train, ~train, Settings(noise_floor=False))
    D.add(effect, {})
    D.finalize()
    return D


@pytest.mark.parametrize("fit, expected", [(None, "between"), (("b",), 2.0)])
def test_only_the_fit_channels_fix_the_parameter(fit, expected):
    D = _design(Gain(fit))
    tot = D.stats_for(np.ones(D.nblocks))
    theta, sse = D.solve(["gain"], tot)
    se = D.standard_errors(["gain"], tot, np.ones(len(D.names)))
    if expected == "between":        # both channels pull: between 2/1.5 and 2
        assert 2.0 / 1.5 + 0.1 < theta[0] < 2.0 - 0.1
    else:
        assert abs(theta[0] - 2.0) < 1e-3
        # the predict-only channel's residual is taken at that value: y_a - 1.5 * 2 x_a = -x_a
        a = D.names.index("a")
        assert sse[a] == pytest.approx(np.sum((D.Y["a"] - 2.0 * 1.5 * D.sig.xa / D.scale["a"]) ** 2), rel=1e-3)
    assert 0 < se[0] < 0.05          # (the sandwich, with the pooled residual scale of both channels)
    # the batched solve (bootstrap replicates) agrees with the single one
    (th_many, sse_many) = D.solve_many(["gain"], D.stats_many(np.ones((2, D.nblocks)))[0].batch)
    assert np.allclose(th_many[:, 0], theta[0]) and np.allclose(sse_many[0], sse)


def test_an_effect_without_its_fit_channels_is_not_excited():
    D = _design(Gain(("b",)), names=("a",))
    assert D.cands["gain"].excited is False
    assert D.cands["gain"].note == "not excited by this log"
