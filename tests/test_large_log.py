"""A long log's memory (issue 30): what identification holds is the log's signals and each
channel's own regressors, once — and the pieces that make it so leave every number as it was.

- ``kernels.by_rows`` (a row-wise computation in chunks) gives the whole computation's numbers
  exactly, for the manipulator kinematics and for the whole Signals of a log (the inverse
  dynamics, rotation and wheel-depth kernels evaluated in chunks too);
- a fit's lags (``Signals.lag_change``) keep their cache's numbers when only the last few are held:
  a T within the key's rounding of an earlier one gets that one's values, even after many others;
- the design stores a channel's own columns only (``Regressors``), the dense view has zeros in the
  others, and after the design no column keeps its series and the signals hold no lag or spectrum.
The figures (peak memory and time of a 2881-s log, before and after): bench/bench_large_log.py.
"""
from __future__ import annotations

import numpy as np
import pytest

from derive.model import load_model
from ssmm.data import evidence, geometry, kernels, kinematics, signals, synth
from ssmm.data.identify import Settings, design
from ssmm.data.logs import read_log


@pytest.fixture(scope="module")
def model():
    return load_model()


@pytest.fixture(scope="module")
def log():
    return read_log(synth.make_log(synth.Scenario(duration=31.0)))       # (test_data_identify's nominal log)


def test_row_chunks_give_the_whole_computation(model):
    g = geometry.geometry(model)
    rng = np.random.default_rng(3)
    n = 101
    q = rng.normal(size=(n, model.nq))
    q[:, 3:7] /= np.linalg.norm(q[:, 3:7], axis=1, keepdims=True)
    v, vd = rng.normal(size=(n, model.nv)), rng.normal(size=(n, model.nv))
    whole = kinematics.manipulator_kinematics(g, q, v, vd)
    for rows in (1, 7, 100):
        parts = kernels.by_rows(lambda *a: kinematics.manipulator_kinematics(g, *a), q, v, vd, rows=rows)
        assert set(parts) == set(whole)
        for k in whole:
            assert np.array_equal(parts[k], whole[k]), (rows, k)
    # an array result as well as a dict; fewer rows than a chunk: f itself
    assert np.array_equal(kernels.by_rows(lambda x: 2 * x, q, rows=10), 2 * q)


def test_signals_in_row_chunks_equal_the_whole(model, log, monkeypatch):
    whole = signals.prepare(log, model)
    monkeypatch.setattr(kernels, "ROWS", 257)          # a 31-s log in a dozen chunks
    monkeypatch.setattr(kernels, "_RESULTS", {})       # the kernels evaluated again, in chunks
    chunked = signals.prepare(log, model)
    assert kernels._RESULTS                            # (the kernels' results, remembered again)
    assert np.array_equal(whole.id, chunked.id) and np.array_equal(whole.R, chunked.R)
    for k, x in whole.extras.items():
        y = chunked.extras[k]
        if isinstance(x, tuple):
            assert all(np.array_equal(a, b) for a, b in zip(x, y)), k
        else:
            assert np.array_equal(x, y), k


def test_a_fits_lags_keep_their_numbers_when_few_are_held(model, log):
    sig = signals.prepare(log, model)
    first = [a.copy() for a in sig.lag_change(0.05)]
    for T in np.linspace(0.06, 0.3, 3 * signals.LAG_ARRAYS):          # more than are held
        sig.lag_change(float(T))
    assert len(sig._lag_arrays) <= signals.LAG_ARRAYS
    near = sig.lag_change(0.05 + 3e-10)                 # the same key (1e-9 s): the first T's values
    assert all(np.array_equal(a, b) for a, b in zip(first, near))
    own = signals.prepare(log, model).lag_change(0.05 + 3e-10)         # a fresh key: its own T
    assert not all(np.array_equal(a, b) for a, b in zip(first, own))


def test_the_design_holds_each_channels_own_columns_once(model, log):
    st = Settings()
    D, sig = design(log, model, st, st.residual, ("rolling_resistance", "drive_lag", "imu_bias", "payload"),
                    evidence.sensor_checks(log, model))
    P = len(D.columns)
    assert P >= 5
    for c in D.names:
        X = D.X[c]
        own = [j for j, col in enumerate(D.columns) if c in col.x]
        assert list(X.J) == own and X.data.shape == (len(sig.t), len(own))
        dense = X[:, list(range(P))]
        assert dense.shape == (len(sig.t), P)
        assert not np.any(dense[:, [j for j in range(P) if j not in own]])
        assert np.array_equal(dense[:, own], X.data)
    assert any(D.X[c].data.shape[1] < P for c in D.names)     # some channel lacks some column
    assert all(x is None for col in D.columns for x in col.x.values())
    assert all(x is None for cand in D.cands.values() for x in cand.offset.values())
    assert D.off and not sig._lag_arrays and not sig._fft_cache
    with pytest.raises(IndexError):
        D.X[D.names[0]][:10, [0]]


def test_the_stored_columns_give_the_dense_designs_statistics(model, log, monkeypatch):
    """The block statistics from each channel's own columns are those of the dense (N, P) design,
    bit for bit (and the layouts X[m][:, J] and X[:, J] had are kept: a BLAS sum may depend on them)."""
    from ssmm.data.identify import fit
    finalize, seen = fit.Design.finalize, {}

    def keep(self):
        seen["x"] = [dict(col.x) for col in self.columns]
        finalize(self)
    monkeypatch.setattr(fit.Design, "finalize", keep)
    st = Settings()
    D, sig = design(log, model, st, st.residual, ("rolling_resistance", "drive_lag", "imu_bias", "time_offset"),
                    evidence.sensor_checks(log, model))
    P, n = len(seen["x"]), len(sig.t)
    for ci, c in enumerate(D.names):
        X = np.zeros((n, P))
        for j, x in enumerate(seen["x"]):
            if c in x:
                X[:, j] = x[c] / D.scale[c]
        J = [j for j, x in enumerate(seen["x"]) if c in x]
        m = D.M[c] & D.train
        Xm = X[m][:, J]
        for k, lo, hi in fit._blocks(D.block_id[m]):
            assert np.array_equal(D.XtX[k, ci][np.ix_(J, J)], Xm[lo:hi].T @ Xm[lo:hi]), (c, k)
        theta = np.linspace(0.5, 1.5, len(J))
        assert np.array_equal(D.X[c][:, J] @ theta, X[:, J] @ theta), c
        for eid, (oX, _, _) in D.off_stats.items():
            if c in D.off[eid]:
                ref = np.zeros((D.nblocks, P))
                fit._block_sum(ref, D.block_id[m], X[m] * D.off[eid][c][m][:, None])
                assert np.array_equal(oX[:, ci], ref), (eid, c)
