"""The axles of a machine's wheels and the yaw balance the ``lateral`` channel checks with
them (channels.py): which axle grips decides which moment balance holds a check."""
from __future__ import annotations

import numpy as np


def axles_of(contact):
    """The axles — the wheels' distinct x in F1 (to the µm), front to back — and each wheel's."""
    x = np.round(contact[:, 0], 6)
    axle_x = np.unique(x)[::-1]
    return axle_x, np.array([int(np.flatnonzero(axle_x == xi)[0]) for xi in x])


def yaw_balance(axle_x, sliding):
    """The yaw balance's check per sample (the ``lateral`` channel), from which axles slide
    (sliding (N, A)): channel = c_M (Mz + Σ y fx) + c_F Fy − Σ_a w_a F_a with F_a the sliding
    axles' friction forces.  All sliding: the total lateral force (c_M = 0, c_F = 1, w = 1).
    One axle s gripping: the moment about it, Σ_a (x_a − x_s) F_a = Mz − x_s Fy + Σ y fx, over
    L = ±Σ_a |x_a − x_s| (the sign of Σ_a (x_a − x_s); two axles: the sliding axle's force).
    Two or more gripping: no check (checked False, coefficients 0).
    Returns (c_M, c_F, w (N, A), checked (N,))."""
    n, A = sliding.shape
    cM, cF, w = np.zeros(n), np.zeros(n), np.zeros((n, A))
    gripping = ~sliding
    n_grip = gripping.sum(axis=1)
    all_slide = n_grip == 0
    cF[all_slide], w[all_slide] = 1.0, 1.0
    checked = all_slide.copy()
    if A < 2:
        return cM, cF, w, checked
    for s in range(A):
        one = gripping[:, s] & (n_grip == 1)
        lever = axle_x - axle_x[s]
        L = (np.sign(lever.sum()) or 1.0) * np.abs(lever).sum()
        cM[one], cF[one] = 1.0 / L, -axle_x[s] / L
        w[one] = lever / L
        checked |= one
    return cM, cF, w, checked
