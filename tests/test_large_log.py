"""A long log's memory (issue 30): what identification holds is the log's signals and each
channel's own regressors, once — and the pieces that make it so leave every number as it was.

- ``kernels.by_rows`` (a row-wise computation in chunks) gives the whole computation's numbers
  exactly, for the manipulator kinematics and for the whole Signals of a log (the inverse
  dynamics, rotation and wheel-depth kernels evaluated in chunks too), filling one result
  (tracemalloc: fails if the chunks and their concatenation are held together again);
- a Fourier time shift (``Signals.shift``) is the whole array's transform bit for bit, computed a
  column at a time (tracemalloc: fails if the whole array's product and inverse return);
- a fit's lags (``Signals.lag_change``) keep their cache's numbers when only the last few are held:
  a T within the key's rounding of an earlier one gets that one's values, even after many others;
- the design stores a channel's own columns only (``Regressors``) and their block XᵀX, the dense
  view has zeros in the others, and after the design no column or channel keeps its series and the
  signals hold no lag or spectrum; the nonlinear candidates are fitted while no column is held,
  with the numbers of a fit inside its own ``add``;
- the reader parses a piece of the file at a time into one table (``logs.PIECE``): the numbers are
  those of the whole text, a bad line or byte is named as before, and reading a long log holds
  about its numbers, never its text (tracemalloc: fails if the text or a copy per column returns);
- the design makes the noisy log's signals (the noise floor) and the log's own one after the
  other, never both at once.
The figures (peak memory and time of a 2881-s log, before and after): bench/bench_large_log.py.
"""
from __future__ import annotations

import importlib
import tracemalloc
import weakref

import numpy as np
import pytest

from derive.model import load_model
from ssmm.data import evidence, geometry, kernels, kinematics, logs, signals, synth
from ssmm.data.identify import Settings, design
from ssmm.data.logs import LogError, parse_log, read_log, write_log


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
    assert np.array_equal(whole.id, chunked.id)           # (R: a property of q, computed when read)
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
    assert all(ch.values is None for ch in D.chans.values())          # (held weighted in Y alone)
    with pytest.raises(IndexError):
        D.X[D.names[0]][:10, [0]]


def test_the_stored_columns_give_the_dense_designs_statistics(model, log, monkeypatch):
    """The block statistics from each channel's own columns are those of the dense (N, P) design,
    bit for bit (and the layouts X[m][:, J] and X[:, J] had are kept: a BLAS sum may depend on them)."""
    from ssmm.data.identify import blocks, fit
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
        for k, lo, hi in blocks.blocks(D.block_id[m]):
            assert np.array_equal(D.XtX[ci][k], Xm[lo:hi].T @ Xm[lo:hi]), (c, k)
        assert D.XtX[ci].shape == (D.nblocks, len(J), len(J))          # (its own columns' blocks alone)
        theta = np.linspace(0.5, 1.5, len(J))
        assert np.array_equal(D.X[c][:, J] @ theta, X[:, J] @ theta), c
        for eid, (oX, _, _) in D.off_stats.items():
            if c in D.off[eid]:
                ref = np.zeros((D.nblocks, P))
                blocks.block_sum(ref, D.block_id[m], X[m] * D.off[eid][c][m][:, None])
                assert np.array_equal(oX[:, ci], ref), (eid, c)


def _long_log(path, n, seed=1):
    """A valid (not physical) log of n rows at 100 Hz: smooth columns plus noise, the IMU's too."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01
    a = 0.1 * np.sin(0.3 * t)
    q = np.column_stack([np.sin(0.01 * t), np.cos(0.01 * t), np.full(n, 0.65), np.cos(a / 2), np.zeros(n),
                         np.zeros(n), np.sin(a / 2)] + [np.sin(0.2 * t + k) for k in range(5)])
    v = np.column_stack([np.cos(0.1 * t + k) for k in range(11)]) + 1e-3 * rng.normal(size=(n, 11))
    tau = np.column_stack([100 * np.sin(0.5 * t + k) for k in range(5)]) + 0.1 * rng.normal(size=(n, 5))
    acc = np.column_stack([np.sin(t), np.cos(t), 9.81 + 0.01 * np.sin(t)]) + 1e-3 * rng.normal(size=(n, 3))
    q[:, :3] += 1e-4 * rng.normal(size=(n, 3))
    return write_log(path, t, q, v, tau, acc)


def _same_log(a, b):
    for k in ("t", "q", "v", "tau", "acc"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    assert a.breaks == b.breaks and a.notices == b.notices and a.extra.keys() == b.extra.keys()


def test_the_reader_reads_a_piece_at_a_time_the_numbers_of_the_whole_text(tmp_path, monkeypatch):
    path = _long_log(tmp_path / "long.csv", 3000)
    text = path.read_text()
    whole = parse_log(path, text, logs.MIN_SAMPLES, {})            # the whole text at once
    monkeypatch.setattr(logs, "PIECE", 4096)                        # ~70 pieces of the file
    _same_log(read_log(path), whole)
    # CR LF and CR line ends, cut into pieces anywhere: the lines Path.read_text gives
    for end in ("\r\n", "\r"):
        other = tmp_path / f"ends{len(end)}.csv"
        other.write_bytes(text.replace("\n", end).encode())
        for piece in (4096, 4097, 333):
            monkeypatch.setattr(logs, "PIECE", piece)
            _same_log(read_log(other), whole)
    # a bad line, a bad byte, a ragged line late in the file: named as in the whole text
    lines = text.splitlines()
    for k, bad in ((2500, lines[2500].replace(",", ",x", 1)), (2600, lines[2600] + ",1"),
                   (2999, lines[2999].rsplit(",", 1)[0])):
        broken = tmp_path / f"bad{k}.csv"
        broken.write_text("\n".join(lines[:k] + [bad] + lines[k + 1:]) + "\n")
        with pytest.raises(LogError) as whole_err:
            parse_log(broken, broken.read_text(), logs.MIN_SAMPLES, {})
        with pytest.raises(LogError) as piece_err:
            read_log(broken)
        assert str(piece_err.value) == str(whole_err.value) and f"line {k + 1}" in str(piece_err.value)
    raw = text.encode()
    at = raw.index(b"\n", len(raw) - 5000) + 3
    (tmp_path / "latin.csv").write_bytes(raw[:at] + b"\xe9" + raw[at + 1:])
    with pytest.raises(LogError, match=f"not UTF-8 text \\(byte {at}\\)"):
        read_log(tmp_path / "latin.csv")


def test_reading_a_long_log_holds_its_numbers_not_its_text(tmp_path, monkeypatch):
    """tracemalloc's peak while reading a 40000-row log: about the table of its numbers plus the
    log's arrays (each ~ rows x columns x 8 bytes), not the text (more bytes than the numbers)
    nor a copy of every column on top."""
    path = _long_log(tmp_path / "long.csv", 40000)
    n, ncol = 40000, len(path.open().readline().split(","))
    numbers = n * ncol * 8
    assert path.stat().st_size > 1.3 * numbers             # (the text alone: more than the numbers)
    monkeypatch.setattr(logs, "PIECE", 1 << 16)
    read_log(path)                                           # (imports and caches warmed)
    tracemalloc.start()
    try:
        log = read_log(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert log.n == n
    assert peak < 2.4 * numbers, f"reading held {peak / numbers:.2f} x the log's numbers"


def test_the_design_holds_one_signals_at_a_time(model, log, monkeypatch):
    """The noise floor's noisy signals are gone before the log's own are made (candidates.design):
    at every window's Signals made (signals.py ``window``: a short log is one window) no other
    Signals is alive."""
    made, seen = [], []                 # weak references to every Signals made; the alive at each call
    window = signals.window

    def counted(*a, **k):
        seen.append(sum(r() is not None for r in made))
        sig = window(*a, **k)
        made.append(weakref.ref(sig))
        return sig
    monkeypatch.setattr(signals, "window", counted)
    st = Settings()
    D, sig = design(log, model, st, st.residual, ("payload", "imu_bias"), evidence.sensor_checks(log, model))
    assert len(seen) == 2 and seen == [0, 0], seen          # the noisy log's, then the log's own
    assert any(D.floor.values()) and made[1]() is sig and made[0]() is None


def _traced_peak(f):
    """(f(), tracemalloc's peak above what was held when f started)."""
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        out = f()
        return out, tracemalloc.get_traced_memory()[1] - base
    finally:
        tracemalloc.stop()


def test_row_chunks_hold_one_result_not_the_chunks_and_their_concatenation():
    """by_rows fills one (N, ...) result: its peak is that result and one chunk's temporaries,
    not the chunks and their concatenation (twice the result)."""
    x = np.random.default_rng(4).normal(size=(200_000, 6))
    kernels.by_rows(lambda a: np.sin(a) + a, x)                      # (warmed)
    out, peak = _traced_peak(lambda: kernels.by_rows(lambda a: np.sin(a) + a, x))
    assert np.array_equal(out, np.sin(x) + x)
    assert peak < out.nbytes + 4 * kernels.ROWS * x.shape[1] * 8, peak / out.nbytes


def test_a_shift_is_the_whole_arrays_transform_with_a_columns_temporaries(model, log):
    """Signals.shift transforms a column at a time: the numbers of the whole (N, k) array's
    transform, bit for bit, and a peak of the spectrum it keeps and the result plus a column's few
    temporaries (the whole array's product and inverse transform on top: twice the columns)."""
    import scipy.fft as sfft
    sig = signals.prepare(log, model)
    x = np.tile(sig.tau_logged, (20, 2))                            # ~20 x the nominal log, 10 columns
    sig.t, sig.bounds = np.arange(len(x)) * sig.dt, ()
    n, d = len(x), 0.0137
    pad = int(abs(d) / sig.dt) + 64
    m = 1 << int(np.ceil(np.log2(n + 2 * pad)))
    F = sfft.rfft(np.pad(x, ((pad, pad), (0, 0)), mode="edge"), m, axis=0)
    whole = sfft.irfft(F * np.exp(-2j * np.pi * np.fft.rfftfreq(m, sig.dt) * d)[:, None], m, axis=0)[pad:pad + n]
    sig.forget()
    y, peak = _traced_peak(lambda: sig.shift(x, d))
    assert np.array_equal(y, whole)
    column = m * 8                                                   # one padded column's reals
    assert peak < F.nbytes + y.nbytes + 4 * column, (peak - F.nbytes - y.nbytes) / column
    assert np.array_equal(sig.shift(x, -d), sig.shift(x.copy(), -d))     # (a spectrum found again: the same)
    sig.forget()
    with sig.without_spectra():                                      # (a fitted delay's few shifts)
        once, peak = _traced_peak(lambda: sig.shift(x, d))
    assert np.array_equal(once, whole) and not sig._fft_cache
    assert peak < y.nbytes + 6 * column, (peak - y.nbytes) / column      # (no spectrum of all 10 columns)


@pytest.mark.parametrize("spectra", [1, 2, 3])
def test_a_shift_keeps_at_most_its_spectra(model, log, monkeypatch, spectra):
    """A fit's shifts keep the last ``FFT_SPECTRA`` spectra (signals of different arrays each
    theirs), the newest among them, and give the numbers of a shift that keeps none."""
    monkeypatch.setattr(signals, "FFT_SPECTRA", spectra)
    sig = signals.prepare(log, model)
    xs = [sig.tau_logged[:, :2].copy() for _ in range(5)]
    for k, x in enumerate(xs):
        y = sig.shift(x, 0.02)
        assert len(sig._fft_cache) == min(k + 1, spectra) and sig._fft_cache[-1][0][0] is x
        with sig.without_spectra():
            assert np.array_equal(y, sig.shift(x.copy(), 0.02))


def test_the_nonlinear_fits_come_before_any_candidates_columns(model, log, monkeypatch):
    """A nonlinear candidate's fit (its lags, spectra and residual vectors: the design's largest
    temporaries) runs while no candidate's columns are held, and the design is the one of fitting
    each candidate where its columns are made (the fit reads the signals and channels alone)."""
    from ssmm.data.identify import fit
    # (the nonlinear candidates whose fit reads the signals the design keeps after the fits: not
    # the torque offset's start, which reads the inverse dynamics let go after them)
    ids = ("rolling_resistance", "drive_lag", "payload", "time_offset")
    st = Settings()
    checks = evidence.sensor_checks(log, model)
    fitted, held = fit.Design.fit_nonlinear, []

    def counted(self, eff, const):
        held.append(len(self.columns))
        return fitted(self, eff, const)
    monkeypatch.setattr(fit.Design, "fit_nonlinear", counted)
    D, _ = design(log, model, st, st.residual, ids, checks)
    assert len(held) == 2 and held == [0, 0], held
    add = fit.Design.add
    monkeypatch.setattr(fit.Design, "add", lambda self, eff, const, key=None, fitted=None: add(self, eff, const, key))
    inline, _ = design(log, model, st, st.residual, ids, checks)          # each fitted again in its own add
    assert len(held) == 6 and min(held[4:]) > 0                        # (there: other columns held)
    for e in D.cands:
        assert np.array_equal(D.cands[e].theta_lin, inline.cands[e].theta_lin) if D.cands[e].theta_lin is not None \
            else inline.cands[e].theta_lin is None
    for ci, c in enumerate(D.names):
        assert np.array_equal(D.XtX[ci], inline.XtX[ci]) and np.array_equal(D.Xty, inline.Xty), c
