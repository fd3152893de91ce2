"""The statistics that judge a residual: its autocorrelation, its effective sample size
(autocorrelated samples count for fewer independent ones), the Ljung–Box test of whiteness
and the share of it an autoregressive predictor explains.  Pure functions of a series: the
residual report (residual.py) and the identification's decision (identify/) both call them,
neither owns them."""
from __future__ import annotations

import numpy as np
import scipy.fft as sfft
from scipy.stats import chi2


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


def ar_structure(r, decimate: int, p: int = 10) -> float:
    """Share of the variance of the decimated series that an AR(p) one-step predictor
    explains (least squares); white noise gives about p / n."""
    y = np.asarray(r, float)[::max(decimate, 1)]
    if len(y) == 0:
        return 0.0
    y = y - y.mean()
    n = len(y)
    p = int(min(p, n // 10))
    if p < 1 or n < 3 * p or not np.any(y):
        return 0.0
    X = np.column_stack([y[p - k - 1:n - k - 1] for k in range(p)])
    t = y[p:]
    coef = np.linalg.lstsq(X, t, rcond=None)[0]
    return float(max(0.0, 1.0 - np.sum((t - X @ coef) ** 2) / np.sum(t ** 2)))

