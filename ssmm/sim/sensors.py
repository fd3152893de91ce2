"""The sensors of a logged machine: their noise, applied to a simulated log.

One home for the sensor model: the simulator's log writer (``ssmm simulate
--sensor-noise``), the synthetic test logs (ssmm/data/synth.py) and the
identification's noise floor (ssmm/data/floor.py) all use ``Noise`` and
``add_noise``.  Every stream gets independent white Gaussian noise with the
standard deviation below (SI units); the torque noise is relative plus absolute.
"""
from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from .log import BASE_COLUMNS


@dataclass(frozen=True)
class Noise:
    """Realistic sensor noise of a working machine (the default of every synthetic log):
    RTK-GNSS/odometry position, an automotive-grade IMU and gyro, joint encoders and
    hydraulic-pressure or motor-current torque estimates."""
    pos: float = 0.02           # m, F1 origin in the world
    att: float = 0.002          # rad, small rotation of the attitude quaternion (body frame)
    omega: float = 0.005        # rad/s, gyro
    vel: float = 0.02           # m/s, base velocity in F1
    joint: float = 1e-3         # rad, joint encoders
    joint_rate: float = 0.01    # rad/s
    tau_rel: float = 0.01       # relative torque noise [-]
    tau_abs: float = 5.0        # N m
    acc: float = 0.05           # m/s^2, IMU specific force

    @classmethod
    def none(cls) -> "Noise":
        return cls(**{f.name: 0.0 for f in fields(cls)})


def add_noise(t, q, v, tau, imu, noise: Noise, rng):
    """(q, v, tau, imu) with the sensors' noise added (inputs are not changed);
    imu may be None.  q: (N, 7 + joints) base pose and joint angles, v: (N, 6 + joints)."""
    n = len(t)
    q = np.array(q, dtype=float)
    v = np.array(v, dtype=float)
    q[:, :3] += rng.normal(scale=noise.pos, size=(n, 3))
    if noise.att:
        dth = rng.normal(scale=noise.att / 2, size=(n, 3))
        w, x, y, z = q[:, 3], q[:, 4], q[:, 5], q[:, 6]
        a, b, c = dth.T
        # q * [1, a, b, c] (small body-frame rotation)
        q[:, 3:7] = np.column_stack([w - x * a - y * b - z * c, w * a + x + y * c - z * b,
                                     w * b - x * c + y + z * a, w * c + x * b - y * a + z])
        q[:, 3:7] /= np.linalg.norm(q[:, 3:7], axis=1, keepdims=True)
    q[:, 7:] += rng.normal(scale=noise.joint, size=(n, q.shape[1] - 7))
    v[:, :3] += rng.normal(scale=noise.omega, size=(n, 3))
    v[:, 3:6] += rng.normal(scale=noise.vel, size=(n, 3))
    v[:, 6:] += rng.normal(scale=noise.joint_rate, size=(n, v.shape[1] - 6))
    tau = np.asarray(tau, dtype=float)
    tau = tau + rng.normal(size=tau.shape) * (noise.tau_abs + noise.tau_rel * np.abs(tau))
    if imu is not None:
        imu = np.asarray(imu, dtype=float) + rng.normal(scale=noise.acc, size=np.shape(imu))
    return q, v, tau, imu


def noisy_log_table(cols: list[str], table: np.ndarray, noise: Noise, seed: int = 0) -> np.ndarray:
    """A log table (columns ``cols``, the schema of ssmm/sim/log.py) with the sensors' noise on
    the measured streams, found by name; simulation-only columns (fn_*) stay exact."""
    rng = np.random.default_rng(seed)
    out = np.array(table, dtype=float)
    ix = {c: i for i, c in enumerate(cols)}
    joints = [c[2:] for c in cols if c.startswith("q_")]
    iq = [ix[c] for c in BASE_COLUMNS[1:8]] + [ix[f"q_{j}"] for j in joints]
    iv = [ix[c] for c in BASE_COLUMNS[8:14]] + [ix[f"dq_{j}"] for j in joints]
    it = [ix[f"tau_{j}"] for j in joints]
    ia = [ix[c] for c in ("acc_x", "acc_y", "acc_z")]
    q, v, tau, acc = add_noise(out[:, 0], out[:, iq], out[:, iv], out[:, it], out[:, ia], noise, rng)
    out[:, iq], out[:, iv], out[:, it], out[:, ia] = q, v, tau, acc
    return out
