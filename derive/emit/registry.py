"""The registry of generated functions: one declaration a function, the only list of their names.

A declaration says what a function is (name, doc, inputs and outputs with their shapes in
the model's sizes), how it is built (``builder``: the builder of derive/emit/functions.py
under that name; ``of``: the program a derivative is taken of), its CSE policy, its C compile
guard and the subsets of the runtime that call it.  derive/emit/functions.py builds from it,
derive/emit/render.py reads guards from it, the runtime's subsets (the simulator's cached
model variants, the implicit step, the NMPC's) are ``subset(...)`` of it; the layout facts
the runtime needs at run time are emitted as data (header ``#define``s, module constants).

Shapes are tuples of sizes: an int, or the name of one of the model's sizes (``sizes()`` in
derive/emit/functions.py: nq, nv, ntau, nfext, nb, npts, nx, nxc, nwheels, nparams).
This module imports nothing of the derivation: the runtime reads it without SymEngine.
"""
from __future__ import annotations

from dataclasses import dataclass

# the subsets of the runtime that call generated functions
LOOP = "loop"                # the simulator's C loop (ssmm/sim/integrator.c: one macro each)
SIMULATOR = "simulator"      # the simulator's cached model variants (C and NumPy): the loop's and the law's
IMPLICIT = "implicit"        # only the simulator's implicit step (method 3)
CONTROLLER = "controller"    # the NMPC (ssmm/mpc: CasADi, the C shooting step)
ESTIMATOR = "estimator"      # EKF / MHE and implicit integrators (the state Jacobian)
USES = (LOOP, SIMULATOR, IMPLICIT, CONTROLLER, ESTIMATOR)
# the targets a subset's cached model variants render (None: every target)
TARGETS_OF = {LOOP: ("c",), SIMULATOR: ("c", "numpy"), IMPLICIT: ("c", "numpy"), CONTROLLER: None,
              ESTIMATOR: None}

# C compile guards: the macro(s) whose definition leaves a function out
GUARDS = {"derivatives": ("SSMM_NO_DERIVATIVES",), "implicit": ("SSMM_NO_IMPLICIT",),
          "state_jacobian": ("SSMM_NO_DERIVATIVES", "SSMM_NO_STATE_JACOBIAN")}

# when a model has a function (the condition's name; functions.py decides it)
ALWAYS, CONTACT, WHEELS, FEW_POINTS = "always", "contact", "wheels", "few_points"

# the largest function by far: left out beyond this many contact points (the paper's polygon)
STATE_JACOBIAN_POINTS = 32


@dataclass(frozen=True)
class Declaration:
    name: str
    doc: str
    inputs: tuple                 # ((name, size), ...)
    outputs: tuple                # ((name, shape), ...)
    of: str | None = None         # the program this one is the derivative of (a Declaration's name)
    cse: bool | int = True        # CSE over the program; an int: only up to that many contact points
    guard: str | None = None      # a key of GUARDS
    uses: frozenset = frozenset()
    full_model: bool = True       # takes the run-time parameters (`params`) last
    emitted: bool = True          # False: a program only derivatives are taken of
    when: str = ALWAYS
    large: bool = False           # large for many DOF: the C backend compiles it on its first call, at
                                  # the large functions' flags (ssmm/backends/compile.py)
    # a derivative: the program's outputs differentiated, with respect to which inputs, the sweep
    # (forward: tangent, few input directions or ones that stay local; reverse: adjoint), and the
    # program's own outputs it returns first (one program: what they share is computed once)
    differentiate: tuple = ()
    wrt: tuple = ()
    sweep: str = "reverse"
    primal: tuple = ()

    def key(self) -> str:
        """The declaration as text, the same in every process (a key of its product)."""
        return repr({**{f: getattr(self, f) for f in self.__dataclass_fields__}, "uses": sorted(self.uses)})

    @property
    def builder(self) -> str:
        """The builder's name in derive/emit/functions.py (BUILDERS)."""
        return self.name


def _d(name, doc, inputs, outputs, **kw) -> Declaration:
    for k in ("differentiate", "wrt", "primal"):
        if k in kw:
            kw[k] = tuple(kw[k])
    return Declaration(name, doc, tuple(inputs), tuple(outputs),
                       uses=frozenset(kw.pop("uses", ())), **kw)


def _jacobian(name, doc, of, differentiate, wrt, **kw) -> Declaration:
    """A sparse Jacobian: one output of structural non-zeros (CSC) per (output, input) pair,
    after the primal outputs; inputs: its program's."""
    outs = [(f"d{o}_d{w}", ("nnz",)) for o in differentiate for w in wrt]
    return _d(name, doc, [], outs, of=of, differentiate=differentiate, wrt=wrt, **kw)


_Q, _V, _TAU, _FEXT, _G = ("q", "nq"), ("v", "nv"), ("tau", "ntau"), ("fext", "nfext"), ("gravity", 3)
_GROUND = ("ground", "nground")
_P, _PD, _U = ("p", 3), ("pdot", 3), ("u", 2)
_XC, _PAYLOAD, _FB = ("xc", "nxc"), ("payload", 1), ("fext", 6)
_X = ("x", "nx")


def _jacobian_doc(what: str, name: str, output: str, wrt) -> str:
    return (f"Jacobian of {what} ({name}: {output}) with respect to {' and '.join(wrt)}, "
            "structural non-zeros in CSC order")


# in the order every target emits them
FUNCTIONS: tuple[Declaration, ...] = (
    _d("forward_dynamics", "vdot = dv/dt (ABA; base part: spatial acceleration in F1)",
       [_Q, _V, _TAU, _FEXT, _G], [("vdot", ("nv",))], uses=[LOOP, SIMULATOR]),
    _d("mass_matrix", "joint-space inertia H(q) (CRBA)", [_Q], [("H", ("nv", "nv"))], uses=[LOOP, SIMULATOR]),
    _d("bias_forces", "C(q, v): H vdot + C = [0; tau]", [_Q, _V, _FEXT, _G], [("C", ("nv",))]),
    _d("inverse_dynamics", "[base wrench; joint torques] for a given vdot (RNEA)",
       [_Q, _V, ("vdot", "nv"), _FEXT, _G], [("tau_full", ("nv",))], uses=[LOOP, SIMULATOR]),
    _d("forward_dynamics_split", "the paper's split of vdot into velocity-product/torque/gravity "
       "part and one part per body's external force", [_Q, _V, _TAU, _FEXT, _G],
       [("vdot_c", ("nv",)), ("vdot_ext", ("nb", "nv"))]),
    _d("contact_kinematics", "world positions and velocities of all contact points",
       [_Q, _V, _GROUND], [("p", ("npts", 3)), ("pdot", ("npts", 3))], uses=[SIMULATOR]),
    _d("contact_gaps", "per contact point: depth below the ground (vertical) and velocity along the "
       "ground tangents t1, t2", [_Q, _V, _GROUND], [("depth", ("npts",)), ("vt", ("npts", 2))],
       uses=[LOOP, SIMULATOR]),
    _d("contact_geometry", "", [_Q, _V, _GROUND],
       [("p", ("npts", 3)), ("pdot", ("npts", 3)), ("depth", ("npts",)), ("vt", ("npts", 2))], emitted=False),
    _d("contact_force", "the compliant contact law at one point; batch over points with the leading axis",
       [_P, _PD, _U, _GROUND], [("f", (3,)), ("udot", (2,)), ("fn", (1,)), ("lam", (1,))], uses=[SIMULATOR]),
    _d("configuration_rate", "dq/dt from q and v", [_Q, _V], [("qdot", ("nq",))], uses=[LOOP, SIMULATOR]),
    _d("state_derivative", "the simulator's right-hand side: x = [q, v, u] -> dx/dt, normal force "
       "per body, IMU specific force in F1", [_X, _TAU, _FEXT, _G, _GROUND],
       [("xdot", ("nx",)), ("fn", ("nb",)), ("imu", (3,)), ("lam", ("npts",))],
       uses=[LOOP, SIMULATOR, ESTIMATOR]),
    _d("control_dynamics", "control model (smooth soft wheel-ground force, wheels lumped, no tangential "
       "states): xc = [pos, quat, manipulator joints, w, v, their rates] -> dxc/dt, wheel normal loads",
       [_XC, _TAU, _PAYLOAD, _FB, _G, _GROUND], [("xcdot", ("nxc",)), ("fn", ("nwheels",))],
       full_model=False, when=WHEELS, uses=[CONTROLLER]),
    _d("wheel_loads", "control model: wheel normal loads f_n(xc) (the load-margin constraint)",
       [_XC, _GROUND], [("fn", ("nwheels",))], full_model=False, when=WHEELS, uses=[CONTROLLER]),
    # derivatives: reverse- or forward-mode differentiation of the programs above (derivatives.py)
    _d("forward_dynamics_derivatives",
       "∂vdot/∂q (tangent space: q ⊕ δ, δ in the coordinates of v), ∂vdot/∂v, ∂vdot/∂tau, "
       "∂vdot/∂fext of forward_dynamics (reverse-mode differentiation of its program)",
       [], [("dvdot_dq", ("nv", "nv")), ("dvdot_dv", ("nv", "nv")), ("dvdot_dtau", ("nv", "ntau")),
            ("dvdot_dfext", ("nv", "nfext"))], of="forward_dynamics", differentiate=["vdot"],
       wrt=["q", "v", "tau", "fext"], guard="derivatives", large=True),
    _jacobian("state_derivative_jacobian",
       "Jacobian of the simulator's right-hand side (state_derivative: xdot) with respect to x = [q, v, u] "
       "(plain coordinates, the quaternion's four components) and tau, structural non-zeros in CSC order",
       "state_derivative", ["xdot"], ["x", "tau"], sweep="forward", guard="state_jacobian", when=FEW_POINTS,
       uses=[ESTIMATOR], large=True),
    _jacobian("control_dynamics_jacobian", _jacobian_doc("the control model's dynamics", "control_dynamics",
                                                         "xcdot", ["xc", "tau"]),
              "control_dynamics", ["xcdot"], ["xc", "tau"], guard="derivatives", when=WHEELS,
              full_model=False, uses=[CONTROLLER], large=True),
    _jacobian("wheel_loads_jacobian", _jacobian_doc("the control model's wheel loads", "wheel_loads", "fn", ["xc"]),
              "wheel_loads", ["fn"], ["xc"], guard="derivatives", when=WHEELS, full_model=False,
              uses=[CONTROLLER]),
    # the simulator's implicit step (ssmm/sim/integrator.c, method 3)
    _jacobian("contact_force_jacobian", _jacobian_doc("the contact law's force", "contact_force", "f",
                                                      ["p", "pdot", "u"]),
              "contact_force", ["f"], ["p", "pdot", "u"], guard="implicit", uses=[IMPLICIT]),
    _jacobian("contact_linearization",
       "the contact points' positions, velocities, depths and tangential velocities (as contact_kinematics "
       "and contact_gaps) and the Jacobians of the velocities with respect to v (pdot = J v, vt = J_t v), "
       "structural non-zeros in CSC order: the simulator's implicit step",
       "contact_geometry", ["pdot", "vt"], ["v"], primal=["p", "pdot", "depth", "vt"], sweep="forward",
       guard="implicit", when=CONTACT, uses=[IMPLICIT],
       cse=STATE_JACOBIAN_POINTS),   # CSE of a many-point program: long, little gain
)

BY_NAME: dict[str, Declaration] = {d.name: d for d in FUNCTIONS}
EMITTED = tuple(d.name for d in FUNCTIONS if d.emitted)


def declaration(name: str) -> Declaration:
    return BY_NAME[name]


def subset(*uses: str) -> tuple[str, ...]:
    """The emitted functions any of ``uses`` calls, in the registry's order."""
    unknown = set(uses) - set(USES)
    if unknown:
        raise ValueError(f"unknown subset(s) {sorted(unknown)} (known: {', '.join(USES)})")
    return tuple(d.name for d in FUNCTIONS if d.emitted and d.uses & set(uses))


def needed(names) -> set[str]:
    """names and the programs their derivatives are taken of (derived whenever one is wanted)."""
    out = set(names)
    out |= {BY_NAME[n].of for n in names if BY_NAME[n].of}
    return out


def later() -> tuple[str, ...]:
    """The functions the C backend compiles only when one is first called, each on its own: the
    large ones (most of the compile time, called by few)."""
    return tuple(d.name for d in FUNCTIONS if d.large)


def guard_macros(name: str) -> tuple[str, ...]:
    """The macros whose definition leaves function ``name`` out of the C (none: always compiled)."""
    g = BY_NAME[name].guard
    return GUARDS[g] if g else ()
