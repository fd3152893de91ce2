"""A long log's signals a window at a time (ssmm/data/windows.py, issue 30): the kept rows of every
window are the whole computation's numbers bit for bit — the signals (with a gap, an active drive
lag, an IMU), the channels, and the regressors of every effect that says it is local — and what
an effect says it reads of the signals (``Identified.reads``) is all it reads."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from derive.model import DEFAULT_MODEL, load_model
from ssmm.data import effects as identified
from ssmm.data import synth, windows
from ssmm.data.channels import channels, channels_by_window, signals_and_channels
from ssmm.data.geometry import geometry
from ssmm.data.identify import candidates
from ssmm.data.logs import read_log
from ssmm.data.signals import KEPT_AFTER_DESIGN, Grid, Options, by_window, prepare


@pytest.fixture(scope="module")
def model():
    return load_model()


@pytest.fixture(scope="module")
def lag_model(tmp_path_factory):
    """The built-in machine with an active drive lag (computed on the whole grid first) and
    rolling resistance (a local term of the prediction)."""
    path = tmp_path_factory.mktemp("m") / "cat_lag.toml"
    path.write_text(DEFAULT_MODEL.read_text() + "\n[effects.drive_lag]\nT = 0.08\n\n"
                    "[effects.rolling_resistance]\nf_rr = 0.03\n")
    return load_model(path)


@pytest.fixture(scope="module")
def log(model):
    return read_log(synth.make_log(synth.Scenario(duration=31.0)), model=model)


@pytest.fixture(scope="module")
def gap_log(model, log, tmp_path_factory):
    """The log with a 1-s gap at 12 s (two stretches, each smoothed on its own)."""
    keep = (log.t < 12.0) | (log.t >= 13.0)
    out = tmp_path_factory.mktemp("g") / "gap.csv"
    lines = log.path.read_text().splitlines()
    out.write_text("\n".join([lines[0]] + [ln for ln, k in zip(lines[1:], keep) if k]) + "\n")
    return read_log(out, model=model)


def _equal(a, b) -> bool:
    a, b = (a if isinstance(a, tuple) else (a,)), (b if isinstance(b, tuple) else (b,))
    return len(a) == len(b) and all(np.array_equal(x, y, equal_nan=True) for x, y in zip(a, b))


def test_spans_tile_the_rows_and_stop_at_the_stretches_edges():
    rng = np.random.default_rng(5)
    for _ in range(300):
        margin, rows = int(rng.integers(5, 40)), int(rng.integers(20, 700))
        lengths = rng.integers(3 * margin, 3 * margin + 900, size=rng.integers(1, 6))     # (stretches: >= 3 windows)
        edges = np.concatenate([[0], np.cumsum(lengths)])
        bounds = list(zip(edges[:-1].tolist(), edges[1:].tolist()))
        n = int(edges[-1])
        sp = windows.spans(bounds, n, margin, rows)
        assert np.array_equal(np.concatenate([np.arange(a, b) for _, _, a, b in sp]), np.arange(n))
        for lo, hi, a, b in sp:
            assert lo <= a < b <= hi and a - lo <= margin and hi - b <= margin
            first = next(st for st in bounds if st[0] <= a < st[1])
            last = next(st for st in bounds if st[0] <= b - 1 < st[1])
            assert lo >= first[0] and hi <= last[1]          # never into another stretch
            for s, e in windows.clipped(bounds, lo, hi):     # each piece: a whole stretch, or >= margin rows
                assert (s + lo, e + lo) in bounds or e - s >= margin, (bounds, lo, hi)


@pytest.mark.parametrize("which", ["nominal", "gap", "lag"])
def test_windowed_signals_are_the_whole_computation(model, lag_model, log, gap_log, which):
    m, lg = {"nominal": (model, log), "gap": (model, gap_log), "lag": (lag_model, gap_log)}[which]
    whole = prepare(lg, m)
    assert whole.acc is not None and (which != "gap" or len(whole.bounds) == 2)
    assert (which == "lag") == (whole.tau is not whole.tau_logged)
    for rows in (400, 1111):
        part = prepare(lg, m, rows=rows)
        for f in ("t", "q", "v", "vdot", "tau", "tau_logged", "tau_raw", "id", "acc", "valid"):
            assert np.array_equal(getattr(part, f), getattr(whole, f)), (rows, f)
        assert part.bounds == whole.bounds and set(part.extras) == set(whole.extras)
        for k in whole.extras:
            assert _equal(part.extras[k], whole.extras[k]), (rows, k)
    some = prepare(lg, m, rows=400, extras=("slip", "N_hat"))
    assert set(some.extras) == {"slip", "N_hat"} and np.array_equal(some.v, whole.v)


@pytest.mark.parametrize("payload", [0.0, 150.0])
def test_channels_by_window_are_the_channels(model, lag_model, gap_log, payload):
    for m in (model, lag_model):
        whole = channels(prepare(gap_log, m), m, payload)
        for rows in (400, 1500, 10 ** 6):
            part = channels_by_window(gap_log, m, None, payload, rows=rows)
            assert list(part) == list(whole)
            for c in whole:
                assert part[c].unit == whole[c].unit
                for f in ("values", "mask", "reference"):
                    assert np.array_equal(getattr(part[c], f), getattr(whole[c], f), equal_nan=True), (rows, c, f)
    sig, both = signals_and_channels(gap_log, m, None, payload, extras=("N_hat",), rows=400)     # (one pass)
    alone = prepare(gap_log, m)
    assert set(sig.extras) == {"N_hat"} and np.array_equal(sig.extras["N_hat"], alone.extras["N_hat"])
    assert all(np.array_equal(getattr(sig, f), getattr(alone, f)) for f in ("v", "vdot", "tau", "id", "acc"))
    assert all(np.array_equal(both[c].values, whole[c].values, equal_nan=True) for c in whole)
    part = channels_by_window(gap_log, m, None, payload, rows=400, fields=("values", "mask"))     # (m: the last model)
    assert all(ch.reference is None and np.array_equal(ch.mask, whole[c].mask) for c, ch in part.items())


def test_local_effects_regressors_by_window(model, gap_log):
    """Every effect that says it is local: its regressors from each window's signals, kept rows
    assembled, are the whole signals' (the others — a whole-log statistic, a lag, a shift — are
    computed on the whole signals)."""
    whole = prepare(gap_log, model)
    geom = geometry(model)
    local = [(k, e, c) for k, e, c in candidates(model, geom.joints, tuple(identified.EFFECTS)) if e.local]
    assert {e.id for _, e, _ in local} >= {"payload", "rolling_resistance", "imu_bias"}
    for key, eff, const in local:
        want = eff.regressors(whole, const)
        out = windows.Assembled(len(whole.t))
        for s, a, b, skip in by_window(Grid.of(gap_log, model, Options(), geom), model, geom, 500):
            for c, (X, x0) in eff.regressors(s, const).items():
                out.put(c, X, a, b, skip)
                if x0 is not None:
                    out.put((c, "x0"), x0, a, b, skip)
        for c, (X, x0) in want.items():
            assert np.array_equal(out.arrays[c], X, equal_nan=True), (key, c)
            assert x0 is None or np.array_equal(out.arrays[c, "x0"], x0, equal_nan=True), (key, c)


def test_effects_read_what_they_declare(model, log):
    """With only its declared derived quantities (``reads``) left in the signals, every effect's
    regressors (or a nonlinear one's contribution) give the same numbers; one fewer fails loudly
    where it is read (KeyError), never silently."""
    whole = prepare(log, model)
    geom = geometry(model)
    for key, eff, const in candidates(model, geom.joints, tuple(identified.EFFECTS)):
        # (its own caches of lags and spectra: nothing computed for one reused by the other)
        sig = dataclasses.replace(whole, extras=dict(whole.extras), _lag_cache={}, _lag_arrays={}, _fft_cache=[])
        sig.release(eff.reads)

        def values(s):
            if eff.linear:
                return {c: X for c, (X, _) in eff.regressors(s, const).items()}
            return eff.contribution(s, np.array(eff.theta0 or [0.0] * len(eff.params), float) + 0.01, const)
        got, want = values(sig), values(whole)
        assert set(got) == set(want) and all(np.array_equal(got[c], want[c], equal_nan=True) for c in want), key
        for gone in eff.reads:
            fewer = dataclasses.replace(whole, extras={k: x for k, x in whole.extras.items() if k in eff.reads and k != gone})
            with pytest.raises(KeyError):
                values(fewer)
        assert set(eff.reads) <= set(whole.extras), key
    assert set(KEPT_AFTER_DESIGN) <= set(whole.extras)


def test_the_design_lets_go_what_no_candidate_left_reads(model, log, monkeypatch):
    """While the candidates' columns are made, the signals hold only what the decision and the
    candidates still to come read (``Identified.reads``); after the nonlinear fits, no inverse
    dynamics (the channels and one fit's start read it)."""
    from ssmm.data import evidence
    from ssmm.data.identify import Settings, design, fit
    held = []
    add = fit.Design.add

    def counted(self, eff, const, key=None, fitted=None):
        held.append((key or eff.id, set(self.sig.extras), self.sig.id is None))
        return add(self, eff, const, key, fitted)
    monkeypatch.setattr(fit.Design, "add", counted)
    ids = ("payload", "rolling_resistance", "time_offset", "imu_bias")
    st = Settings()
    D, sig = design(log, model, st, st.residual, ids, evidence.sensor_checks(log, model))
    order = [k for k, _, _ in held]
    assert order == list(ids) and all(gone for _, _, gone in held)
    names = set(prepare(log, model).extras)
    for i, (key, extras, _) in enumerate(held):
        later = set(KEPT_AFTER_DESIGN).union(*(identified.EFFECTS[k].reads for k in ids[i:]))
        assert extras == later & names, key
    assert "tip_load" in held[0][1] and "tip_load" not in held[1][1] and "acc_pred" not in held[3][1]
    assert set(sig.extras) == set(KEPT_AFTER_DESIGN)


def test_a_windows_kernel_results_are_not_remembered(model, log):
    """The kernels' results of a window (the assembled signals hold them) do not enter the
    kernels' cache of recent evaluations; the whole log's do (one evaluation shared)."""
    from ssmm.data import kernels
    kernels._RESULTS.clear()
    prepare(log, model, rows=400)
    assert not kernels._RESULTS
    sig = prepare(log, model)
    assert any(x is sig.id for x in kernels._RESULTS.values())


def test_identify_by_windows_is_identify_whole(model, monkeypatch):
    """End to end: identification of a log with an effect (the floor of the fitted model, the
    offsets' and the bias checks' designs all run) computed a window at a time (windows of 700
    rows) gives the whole computation's answer, every number."""
    from ssmm.data.identify import identify, public
    log = read_log(synth.make_log(synth.Scenario(duration=31.0, effects={"arm_viscous_friction": {"b": 1500.0}})),
                   model=model)
    whole = public(identify(log, model))
    assert whole["outcome"] == "effect_found" and [e["id"] for e in whole["effects"]] == ["arm_viscous_friction"]
    monkeypatch.setattr(windows, "ROWS", 700)
    assert len(windows.spans(((0, len(log.t)),), len(log.t), 160)) > 3
    assert public(identify(log, model)) == whole
