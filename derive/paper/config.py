"""The configuration of the paper check: which model file expresses the paper's
assumptions, the assumptions themselves with the evidence read off the printed
formulas, the names of the 21 quantities, and the sizes and seeds of the random
point sets.  Every other module of the check reads its settings from here.
"""
from __future__ import annotations

from ..model import ROOT, Model, load_model
from .printed import PRINTED, SYMBOLS

PAPER_MODEL = ROOT / "models" / "paper_closed_forms.toml"
NAMES = tuple(PRINTED)
S = SYMBOLS
C6, S6 = S["c6"], S["s6"]
N_POINTS = 200         # random points for the RMS errors
N_SCREEN = 6           # random points for screening correction candidates
SEED_POINTS, SEED_SCREEN, SEED_CONVENTION = 20240601, 20240602, 20240603

ASSUMPTIONS = [
    "Only the base (body 1) and the arm (body 6) are modelled; the wheels (bodies 2-5) are "
    "left out (equivalently: massless). Evidence: the only parameters in the 21 formulas are "
    "m1, Ix1, Iy1, Iz1, m6, Iy6 and l6; no wheel mass m2..m5, radius r, width w or wheel "
    "location d, e, f appears.",
    "The origin of the base frame F1 is the base's centre of mass and the base's rotational "
    "inertia is diagonal there, diag(Ix1, Iy1, Iz1). Evidence: no products of inertia and no "
    "base dimensions a, b, c appear, and a pure moment on the base about y1 gives "
    "alpha_1ext_y = n1y/Iy1 with no linear acceleration.",
    "The arm joint axis is parallel to y1 and passes through the origin of F1 (the base's "
    "centre of mass): no joint-location parameter (h, nor any length but l6) appears, and "
    "alpha_1c_y = ((Iz1 - Ix1) wx wz - tau)/Iy1 is the base's own Euler equation plus the "
    "joint reaction torque, which holds only if the joint force passes through the base's "
    "centre of mass.",
    "The arm's centre of mass lies on the arm at l6/2 from the joint: every arm-dependent "
    "denominator contains D = 4 Iy6 (m1 + m6) + m1 m6 l6^2 = 4 (m1 + m6) (Iy6 + m6 (l6/2)^2 "
    "- m6^2 (l6/2)^2/(m1 + m6)), the arm's pitch inertia about the joint for a centre of mass "
    "at l6/2, reduced by the base's recoil; the planar linear denominators are "
    "(m1 + m6) D.",
    "The arm is a thin rod: its rotational inertia about its centre of mass is Iy6 about the "
    "joint axis only (Ix6 = Iz6 = 0). Evidence: Ix6 and Iz6 never appear, and the roll/yaw "
    "denominator 4 Ix1 Iz1 (m1 + m6) + m1 m6 l6^2 (Ix1 c6^2 + Iz1 s6^2) (alpha_1c_x, "
    "alpha_1c_z, a_1c_y, the alpha_1ext and alpha_1/6ext formulas) is 4 (m1 + m6) times the "
    "determinant of the roll/yaw inertia of the base plus a point mass m1 m6/(m1 + m6) at "
    "l6/2 along the arm, without Iy6 or any other arm inertia.",
    "The arm angle q6 is zero with the arm along +x1 and grows by a right-hand rotation about "
    "+y1 (the tip moves towards -z1), as in models/cat262c.toml. Evidence: with n6y = 0 the "
    "printed a_1/6ext and alpha_1/6ext are exactly a_1ext and alpha_1ext with f1 = R f6, "
    "n1 = R n6, R = [[c6, 0, s6], [0, 1, 0], [-s6, 0, c6]] (arm coordinates into F1 for that "
    "rotation), and of all candidate conventions (arm along +-x or +-z at q6 = 0, rotation "
    "about +y1 or -y1) this one makes the most printed formulas exact (see the convention "
    "note).",
    "The external forces are spatial forces on each body in the body's own frame about its "
    "origin: (n1, f1) on the base at F1's origin, (n6, f6) on the arm at the joint, in arm "
    "coordinates. Evidence: the identity above (a force on the arm at the joint acts like the "
    "same force on the base there), and no lever arm other than the arm's l6/2 appears.",
    "There is no gravity: no g appears in any formula (gravity = [0, 0, 0]).",
    "Velocities are those of the base in F1, v = [wx, wy, wz; vx, vy, vz], and a_1 is the "
    "spatial acceleration of the base (dv/dt in F1), not the classical acceleration of its "
    "origin. Evidence: a_1c contains the -w x v terms, e.g. a_1c_x -> -(wy vz - wz vy) for "
    "m6 -> 0.",
    "The paper's split is the split of forward_dynamics_split: the 'velocity-product' parts "
    "(subscript c) are the accelerations with the joint torque and no external force, each "
    "'ext' part the acceleration due to one body's external force alone (zero velocity, zero "
    "torque). Evidence: the c formulas contain no n, f; the ext formulas are linear in n, f "
    "with no velocities; the c formulas contain the arm torque tau6 (printed partly as tau1: "
    "-tau1/Iy1 in alpha_1c_y is the joint's reaction on the base, and in a_1c_x, a_1c_z tau1 "
    "has exactly the coefficient n6y has in a_1/6ext_x, a_1/6ext_z).",
    "Contact plays no part: the formulas contain no contact law (contact forces enter only "
    "through the external forces n, f). The [contact] table of the model file carries the "
    "CAT constants only because the model loader requires one; no contact points are "
    "declared.",
]


def paper_model() -> Model:
    """models/paper_closed_forms.toml: the general model configured as the paper's machine."""
    return load_model(PAPER_MODEL)


def check_model(model: Model):
    """The derivations of the check need the paper's two bodies: base and arm, one joint."""
    if [b.name for b in model.bodies] != ["base", "arm"] or model.nv != 7:
        raise ValueError(f"{model.path}: expected two bodies, base and arm (one joint)")
