"""Default control gains from the model, for the joints whose scenario control omits them.

Each joint is treated as a second-order loop around the inertia it reflects:

* a manipulator joint: ``J = H_jj(q0)``, the diagonal of the joint-space mass matrix
  (CRBA, derive/dynamics.py) at the scenario's initial joint positions (rad: kg m²,
  prismatic: kg); PD ``kp = J w²``, ``kd = 2 zeta J w`` with ``w = MANIPULATOR_BANDWIDTH``;
  gravity compensation from the model's gravity torque (the controller's own term);
* a wheel: ``J = H_jj + (M / n) r²``, its own inertia plus its share of the machine's mass
  ``M`` (n wheels) at its rim radius ``r`` (the inertia it drives when rolling); speed loop
  ``gain = J w`` and integral gain ``ki = J w² / 4`` (``J s² + gain s + ki``: a double pole
  at ``w / 2``) with ``w = WHEEL_BANDWIDTH``, or the PD above for an angle hold.

The sampled loop (torques held over a control period T) stays stable with the wheel off
the ground, where it drives ``H_jj`` alone: ``kd <= STABLE_SHARE H_jj / T`` and
``kp <= STABLE_SHARE H_jj / T²`` (a first-order loop ``x+ = (1 - kd T / J) x`` needs
``kd T / J < 2``) -- also for ``gain`` and ``ki``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from derive.dynamics import crba

MANIPULATOR_BANDWIDTH = 8.0      # rad/s: natural frequency of a manipulator joint's PD
WHEEL_BANDWIDTH = 10.0           # rad/s: a wheel's speed loop (or angle hold)
DAMPING_RATIO = 1.0
STABLE_SHARE = 0.5


@dataclass(frozen=True)
class Default:
    """A joint's default gains and the inertia they come from."""
    inertia: float               # kg m² (kg for a prismatic joint)
    kp: float
    kd: float
    gain: float                  # speed loop: tau = gain (target - dq) + ki (angle target - q)
    ki: float


def wheel_radius(model, name: str) -> float:
    """The rim radius of the wheel body ``name`` (m), evaluated with the model's parameters."""
    b = next(b for b in model.bodies if b.name == name)
    return float(sp.sympify(b.rim_radius).xreplace(model.parameters))


def joint_inertias(tree, q_joints) -> tuple[np.ndarray, float]:
    """(diag(H) over the joints, the machine's mass H[3, 3]) at the level base and joint
    positions q_joints (CRBA)."""
    q = np.zeros(7 + len(q_joints))
    q[3] = 1.0
    q[7:] = q_joints
    H = np.asarray(crba(tree, q), dtype=float)
    return np.diag(H)[6:].copy(), float(H[3, 3])


def defaults(model, tree, q_joints, period: float) -> dict:
    """Joint name -> Default, at the joint positions q_joints (model order), control period T."""
    own, mass = joint_inertias(tree, q_joints)
    wheels = model.drive.wheels
    out = {}
    for j, name in enumerate(model.joint_names):
        if name in wheels:
            J, w = own[j] + mass / len(wheels) * wheel_radius(model, name) ** 2, WHEEL_BANDWIDTH
        else:
            J, w = own[j], MANIPULATOR_BANDWIDTH
        kd_max, kp_max = STABLE_SHARE * own[j] / period, STABLE_SHARE * own[j] / period ** 2
        out[name] = Default(inertia=float(J), kp=float(min(J * w * w, kp_max)),
                            kd=float(min(2 * DAMPING_RATIO * J * w, kd_max)), gain=float(min(J * w, kd_max)),
                            ki=float(min(J * w * w / 4, kp_max)))
    return out
