"""The fixed-step C hot loop (integrator.c) behind ctypes, and a solve_ivp route.

``CSim(generated, name)`` compiles one shared library from the generated model
source and ssmm/sim/integrator.c (a wrapper translation unit that #includes
both, written into the cache; compiled once per source hash and flags) and
offers:

* ``integrate(x, nsteps, dt, tau, fext, ...)``: steps in place with inputs held
  (the route for Python controllers and ``extra_forces``);
* ``run(x, k0, nperiods, ...)``: a whole stretch under a ``Program`` (per-joint
  PD / speed / torque tables), torques evaluated in C at every control period,
  log rows written in C;
* ``rhs``, ``control``, ``max_penetration`` (single evaluations).

Methods: ``"euler"`` (semi-implicit / symplectic Euler; the sliding tangential
states by the slip step, integrator.c ``slip_step``; one right-hand side per step),
``"rk4"``, ``"implicit"``; for comparison ``"euler_explicit_u"``, ``"euler_held_slip"``
(the slip direction held over a step, the step before ``slip_step``) and
``"euler_resolved_slip"`` (the slip step's reference: its relaxation by RK4 in
sub-steps of D/K; slow where D/K << dt).
``solve_ivp_route`` integrates the same right-hand side (C or NumPy) with
``scipy.integrate.solve_ivp``, for checking short horizons.
"""
from __future__ import annotations

import ctypes
import hashlib
import re
from pathlib import Path

import numpy as np

from derive.emit import registry
from derive.emit.targets import TARGETS

from ..backends import CFLAGS, GENERATED, cache_dir, compile_functions, load_model
from ..transaction import write_atomic
from .errors import ScenarioError

HERE = Path(__file__).resolve().parent
INTEGRATOR_C = HERE / "integrator.c"
DEFAULT_FLAGS = CFLAGS
METHODS = {"euler": 0, "rk4": 1, "euler_explicit_u": 2, "implicit": 3, "euler_held_slip": 4,
           "euler_resolved_slip": 5}
SLIP_MODES = {"step": 0, "resolved": 1, "held": 2}   # ssmm_sim_slip_step
INFO_STATUS = {0: "ok", 1: "not finite", 2: "penetration"}
WALL_BUDGET = 0.2     # s of wall time a call into the C loop may take before it returns (ssmm_sim_run)

# float64 arrays go to C as their address (void *): a.ctypes.data is cheaper than
# a.ctypes.data_as(POINTER(c_double)), and a Python-controlled run makes
# a dozen such calls per control period (the callers make each array float64 and contiguous)
_P = ctypes.c_void_p
_PI = ctypes.POINTER(ctypes.c_int)


def _ptr(a):
    return None if a is None else a.ctypes.data


def _f64(a, n=None, name="array"):
    a = np.ascontiguousarray(a, dtype=np.float64)
    if n is not None and a.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {a.shape}")
    return a


def as_table(field: str, t, y) -> tuple[np.ndarray, np.ndarray]:
    """A validated piecewise-linear table: finite, times non-decreasing, same length."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    y = np.atleast_1d(np.asarray(y, dtype=float))
    if t.ndim != 1 or y.ndim != 1 or len(t) != len(y) or len(t) == 0:
        raise ScenarioError(f"{field}: t and value must be non-empty lists of the same length "
                            f"(got {t.size} and {y.size})")
    for nm, a in (("t", t), ("value", y)):
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise ScenarioError(f"{field}.{nm}[{bad[0]}]: must be finite, got {float(a[bad[0]])!r}")
    dec = np.flatnonzero(np.diff(t) < 0)
    if dec.size:
        i = dec[0] + 1
        raise ScenarioError(f"{field}.t[{i}]: times must be sorted (non-decreasing), "
                            f"got {float(t[i])!r} after {float(t[i - 1])!r}")
    return t, y


class Program:
    """A control program evaluated in C: per joint j

        tau_j = ff_j(t) + kp_j (qref_j(t) - q_j) + kd_j (vref_j(t) - dq_j) + gc_j g_j(q)

    clipped to ±limit_j (limit 0: none); g(q) the static gravity torque.
    ff, qref, vref: constants or (t, value) piecewise-linear tables."""

    def __init__(self, ntau: int = 5):
        self.ntau = ntau
        self.gains = np.zeros((ntau, 4))
        self.tables = [[None, None, None] for _ in range(ntau)]

    def set(self, j: int, *, kp=0.0, kd=0.0, limit=0.0, gravity_compensation=0.0,
            ff=None, qref=None, vref=None, field="control"):
        self.gains[j] = (kp, kd, limit, float(gravity_compensation))
        for m, tab in enumerate((ff, qref, vref)):
            if tab is None:
                continue
            if np.isscalar(tab):
                tab = ([0.0], [float(tab)])
            self.tables[j][m] = as_table(f"{field}.{('ff', 'qref', 'vref')[m]}", *tab)
        return self

    def pack(self):
        tabs = np.zeros(6 * self.ntau, dtype=np.int32)
        tt, ty = [], []
        off = 0
        for j in range(self.ntau):
            for m in range(3):
                tab = self.tables[j][m]
                if tab is None:
                    continue
                tabs[6 * j + 2 * m], tabs[6 * j + 2 * m + 1] = off, len(tab[0])
                tt.extend(tab[0]); ty.extend(tab[1])
                off += len(tab[0])
        return (np.ascontiguousarray(self.gains.ravel()), tabs,
                np.array(tt + [0.0], dtype=float), np.array(ty + [0.0], dtype=float))

    def evaluate(self, t: float, q, v, gravity_torque=None) -> np.ndarray:
        """The same law in Python (for checks, and the control of the MuJoCo engine,
        ssmm/sim/mujoco_engine.py, once per control period)."""
        def tab(x):
            if x is None:
                return 0.0
            return float(x[1][0]) if len(x[0]) == 1 else float(np.interp(t, x[0], x[1]))
        tau = np.zeros(self.ntau)
        for j, (kp, kd, lim, gc) in enumerate(self.gains.tolist()):
            ff, qr, vr = self.tables[j]
            u = tab(ff)
            if kp:
                u += kp * (tab(qr) - float(q[7 + j]))
            if kd:
                u += kd * (tab(vr) - float(v[6 + j]))
            if gc and gravity_torque is not None:
                u += gc * float(gravity_torque[6 + j])
            tau[j] = min(max(u, -lim), lim) if lim > 0 else u
        return tau


def _header_sizes(header: Path, name: str) -> dict:
    """NQ, NV, NB, the contact points NC, the state size NX and the effect states NZ
    (derive/effects, after u in x) from the header's defines (derive/emit/render.py emits them
    for a set with state_derivative)."""
    text = header.read_text()
    out = {}
    for key, define in (("NQ", "NQ"), ("NV", "NV"), ("NB", "NB"), ("NC", "NCONTACT"), ("NX", "NX"),
                        ("NZ", "NEFFECT_STATES")):
        m = re.search(rf"^#define SSMM_{name.upper()}_{define} (\d+)$", text, re.M)
        if not m:
            raise RuntimeError(f"{header}: no SSMM_{name.upper()}_{define} (a set without state_derivative?)")
        out[key] = int(m.group(1))
    return out


_LIBS: dict = {}


# the loop's calls and the implicit step's (derive/emit/registry.py, the one list of them)
MODEL_CALLS = registry.subset(registry.LOOP)
IMPLICIT_CALLS = registry.subset(registry.IMPLICIT)
# what the simulator calls (its library: the calls above; solve_ivp_route's NumPy right-hand
# side; contact_force, the law): its cached model variants hold these only, as
# (functions, targets); the implicit step's functions only in the variants of a simulator
# that uses it
SIMULATOR = (registry.subset(registry.SIMULATOR), registry.TARGETS_OF[registry.SIMULATOR])
SIMULATOR_IMPLICIT = (registry.subset(registry.SIMULATOR, registry.IMPLICIT), SIMULATOR[1])


def simulator_set(method: str) -> tuple:
    """The (functions, targets) a simulator stepping with ``method`` calls."""
    return SIMULATOR_IMPLICIT if method == "implicit" else SIMULATOR


# the implicit step's sparsity patterns (header macros SSMM_<MODEL>_<FUNCTION>_<OUTPUT>_*)
PATTERNS = {"JK": "CONTACT_LINEARIZATION_DPDOT_DV", "JT": "CONTACT_LINEARIZATION_DVT_DV",
            "FP": "CONTACT_FORCE_JACOBIAN_DF_DP", "FD": "CONTACT_FORCE_JACOBIAN_DF_DPDOT",
            "FU": "CONTACT_FORCE_JACOBIAN_DF_DU"}


def model_call_macro(header_text: str, name: str, fn: str) -> str:
    """``#define SSMM_<FN>(P, args...)``: the generated function with the run-time
    parameters P put where it takes ``params`` (dropped for a model without them)."""
    m = re.search(rf"void ssmm_{name}_{fn}\(([^)]*)\);", header_text)
    if not m:
        raise RuntimeError(f"ssmm_{name}.h: no declaration of ssmm_{name}_{fn}")
    args = [a.split("*")[-1].strip() for a in m.group(1).split(",")]
    own = [f"a{i}" for i, a in enumerate(args) if a != "params"]
    call = [("P" if a == "params" else f"a{i}") for i, a in enumerate(args)]
    use = "" if "params" in args else "(void)(P), "     # P unused: no warning
    return f"#define SSMM_{fn.upper()}(P, {', '.join(own)}) ({use}ssmm_{name}_{fn}({', '.join(call)}))\n"


def header_parameters(header_text: str, name: str) -> int:
    """The number of run-time parameters (SSMM_<NAME>_NPARAMS; 0 when the model has none)."""
    m = re.search(rf"#define SSMM_{name.upper()}_NPARAMS (\d+)", header_text)
    return int(m.group(1)) if m else 0


def header_parameter_names(header_text: str, name: str) -> list[str]:
    """The run-time parameters' names in params order (SSMM_<NAME>_PARAMETER_NAMES; none when
    the model has none)."""
    m = re.search(rf"^#define SSMM_{name.upper()}_PARAMETER_NAMES \{{(.*)\}}$", header_text, re.M)
    return re.findall(r'"(\w+)"', m.group(1)) if m else []


def wrapper_source(generated: Path, name: str, implicit: bool = False) -> str:
    """The loop's translation unit of the simulator library: the generated model's header and
    the loop (the model's functions are objects of their own, ``build_library``); the implicit
    step only when ``implicit``.  Its text names the hashes of what it includes (its object's key)."""
    hdr = (generated / TARGETS["c"].path(name, "header")).resolve()
    sizes = _header_sizes(hdr, name)
    htext = hdr.read_text()
    missing = [f for f in IMPLICIT_CALLS if f"ssmm_{name}_{f}(" not in htext] if implicit else []
    if missing:
        raise ScenarioError(f"method implicit: {hdr.name} has no {', '.join(missing)} (a model variant for "
                            "the other methods: render it with integrate.simulator_set('implicit'))")
    nc = sizes["NC"]
    h = hashlib.sha256(hdr.read_bytes() + INTEGRATOR_C.read_bytes()).hexdigest()
    up = name.upper()
    return (f"/* ssmm simulator for model {name}: {hdr.name} + {INTEGRATOR_C.name}; sources sha256 {h} */\n"
            "#ifndef _POSIX_C_SOURCE\n#define _POSIX_C_SOURCE 199309L\n#endif\n"   # clock_gettime under -std=c99
            + ("" if implicit else "#define SSMM_NO_IMPLICIT\n")
            + f'#include "{hdr}"\n'
            f"#define SSMM_NQ SSMM_{up}_NQ\n#define SSMM_NV SSMM_{up}_NV\n"
            f"#define SSMM_NB SSMM_{up}_NB\n#define SSMM_NC {nc}\n#define SSMM_NZ {sizes['NZ']}\n"
            + "".join(model_call_macro(htext, name, f) for f in MODEL_CALLS)
            + ("".join(model_call_macro(htext, name, f) for f in IMPLICIT_CALLS)
               + "".join(f"#define SSMM_{k}_{part} SSMM_{up}_{v}_{part}\n" for k, v in PATTERNS.items()
                         for part in ("NNZ", "COLPTR", "ROWIND")) if implicit else "")
            + f'#include "{INTEGRATOR_C}"\n')


def build_library(generated: Path = GENERATED, name: str = "cat262c", flags=DEFAULT_FLAGS,
                  implicit: bool = False) -> Path:
    text = wrapper_source(Path(generated), name, implicit)
    key = hashlib.sha256(text.encode()).hexdigest()[:16]
    wrapper = cache_dir() / "sim" / f"ssmm_sim_{name}_{key}.c"
    if not wrapper.is_file() or wrapper.read_text() != text:
        write_atomic(wrapper, text)
    calls = MODEL_CALLS + (IMPLICIT_CALLS if implicit else ())
    source = (Path(generated) / TARGETS["c"].path(name)).resolve()
    return compile_functions(source, calls, tuple(flags), large=(), extra_sources=[wrapper], stem=f"ssmm_sim_{name}")


class CSim:
    """The compiled simulator of one generated model (see the module docstring)."""

    def __init__(self, generated: Path | str = GENERATED, name: str = "cat262c", flags=DEFAULT_FLAGS,
                 params=None, implicit: bool = False):
        generated = Path(generated)
        self.generated, self.name, self.flags = generated, name, tuple(flags)
        header = generated / TARGETS["c"].path(name, "header")
        s = _header_sizes(header, name)
        # [parameters] runtime: the values every model call reads (None: the baked-in ones)
        self.nparams = header_parameters(header.read_text(), name)
        self.parameter_names = header_parameter_names(header.read_text(), name)
        if len(self.parameter_names) != self.nparams:
            raise RuntimeError(f"{header}: {self.nparams} run-time parameters, {len(self.parameter_names)} named")
        self.params = None
        if params is not None:
            self.params = _f64(params, self.nparams, "params")
            if not np.all(np.isfinite(self.params)):
                raise ScenarioError(f"params: must be finite, got {self.params.tolist()}")
        self.nq, self.nv, self.nb, self.nc = s["NQ"], s["NV"], s["NB"], s["NC"]
        self.ntau = self.nv - 6
        self.nz = s["NZ"]                     # effect states (derive/effects), after u
        self.nx = self.nq + self.nv + 2 * self.nc + self.nz
        self.nstats = 7 + 2 * self.nb
        self.log_width = 1 + self.nq + self.nv + self.ntau + 3 + self.nb
        self.implicit = bool(implicit)       # the library holds the implicit step (method "implicit")
        key = (str(generated.resolve()), name, self.flags, self.implicit)
        if key not in _LIBS:
            _LIBS[key] = ctypes.CDLL(str(build_library(generated, name, flags, self.implicit)))
        lib = self.lib = _LIBS[key]
        d, i, l_ = ctypes.c_double, ctypes.c_int, ctypes.c_long
        # every entry point takes the run-time parameters last (NULL: the baked-in values)
        lib.ssmm_sim_integrate.argtypes = [_P, i, d, i, _P, _P, _P, _P, _P, d, _P, _P, _P, _P, _P]
        lib.ssmm_sim_integrate.restype = i
        lib.ssmm_sim_run.argtypes = [_P, l_, i, i, d, i, _P, _PI, _P, _P, _P, _P, _P, _P, d, i, _P,
                                     _PI, _P, _P, _P, d]
        lib.ssmm_sim_run.restype = i
        lib.ssmm_sim_control.argtypes = [d, _P, _P, _PI, _P, _P, _P, _P, _P]
        lib.ssmm_sim_rhs.argtypes = [_P, _P, _P, _P, _P, _P, _P, _P, _P, _P, _P]
        lib.ssmm_sim_mass_matrix.argtypes = [_P, _P, _P]
        lib.ssmm_sim_max_penetration.argtypes = [_P, _P, _PI, _P]
        lib.ssmm_sim_max_penetration.restype = d
        lib.ssmm_sim_time_rhs.argtypes = [_P, i, _P, _P, _P, _P, i, i, _P]
        lib.ssmm_sim_time_rhs.restype = d
        lib.ssmm_sim_slip_step.argtypes = [_P, _P, d, _P, d, i]
        sizes = (ctypes.c_int * 7)()
        lib.ssmm_sim_sizes(sizes)
        assert tuple(sizes) == (self.nq, self.nv, self.nb, self.nc, self.nx, self.nstats, int(self.implicit)), \
            tuple(sizes)

    # --- single evaluations ------------------------------------------------------
    def rhs(self, x, tau, fext, gravity, ground, damping=None):
        """(xdot, fn per body, imu, lam per point) at x."""
        x = _f64(x, self.nx, "x")
        xdot, fn = np.empty(self.nx), np.empty(self.nb)
        imu, lam = np.empty(3), np.empty(self.nc)
        self.lib.ssmm_sim_rhs(_ptr(x), _ptr(_f64(tau, self.ntau, "tau")), _ptr(_f64(fext, 6 * self.nb, "fext")),
                              _ptr(_f64(gravity, 3, "gravity")), _ptr(_f64(ground, 7, "ground")),
                              _ptr(None if damping is None else _f64(damping, self.nv, "damping")),
                              _ptr(xdot), _ptr(fn), _ptr(imu), _ptr(lam), _ptr(self.params))
        return xdot, fn, imu, lam

    def control(self, t: float, x, packed, gravity) -> np.ndarray:
        gains, tabs, tt, ty = packed
        tau = np.empty(self.ntau)
        self.lib.ssmm_sim_control(float(t), _ptr(_f64(x, self.nx, "x")), _ptr(gains),
                                  tabs.ctypes.data_as(_PI), _ptr(tt), _ptr(ty),
                                  _ptr(_f64(gravity, 3, "gravity")), _ptr(tau), _ptr(self.params))
        return tau

    def mass_matrix(self, q) -> np.ndarray:
        H = np.empty((self.nv, self.nv))
        self.lib.ssmm_sim_mass_matrix(_ptr(_f64(q, self.nq, "q")), _ptr(H), _ptr(self.params))
        return H

    def max_penetration(self, x, ground) -> tuple[float, int]:
        which = ctypes.c_int(-1)
        d = self.lib.ssmm_sim_max_penetration(_ptr(_f64(x, self.nx, "x")), _ptr(_f64(ground, 7, "ground")),
                                              ctypes.byref(which), _ptr(self.params))
        return d, which.value

    def time_rhs(self, xs, tau, fext, gravity, ground, n: int, which: int = 0) -> float:
        """Call state_derivative (which=0) or forward_dynamics (1) n times in C,
        cycling through the states xs (m, nx)."""
        xs = np.ascontiguousarray(np.atleast_2d(xs), dtype=float)
        assert xs.shape[1] == self.nx
        return self.lib.ssmm_sim_time_rhs(_ptr(xs), xs.shape[0], _ptr(_f64(tau, self.ntau)),
                                          _ptr(_f64(fext, 6 * self.nb)), _ptr(_f64(gravity, 3)),
                                          _ptr(_f64(ground, 7)), int(n), int(which), _ptr(self.params))

    def slip_step(self, u, udot, lam: float, v, h: float, mode: str = "step") -> np.ndarray:
        """One sliding point's tangential state after a step h (integrator.c slip_step; mode
        "resolved": its RK4 reference, "held": the exponential step with udot held): u, udot
        and lam from the contact law at the step's start, v the tangential velocity held."""
        out = _f64(u, 2, "u").copy()
        self.lib.ssmm_sim_slip_step(_ptr(out), _ptr(_f64(udot, 2, "udot")), float(lam), _ptr(_f64(v, 2, "v")),
                                    float(h), SLIP_MODES[mode])
        return out

    # --- stepping ------------------------------------------------------------------
    def _method(self, method: str) -> int:
        if method == "implicit" and not self.implicit:
            raise ScenarioError("method 'implicit': this simulator library was built without the implicit "
                                "step (CSim(..., implicit=True))")
        return METHODS[method]

    def integrate(self, x: np.ndarray, nsteps: int, dt: float, tau, fext, gravity, ground, method="euler",
                  damping=None, max_penetration=0.05, stats=None):
        """Step x (float64, contiguous, modified in place) nsteps times with the inputs
        held.  Returns (steps done, fn, imu at the first step, info[4])."""
        fn, imu, info = np.empty(self.nb), np.empty(3), np.zeros(4)
        done = self.lib.ssmm_sim_integrate(
            _ptr(x), int(nsteps), float(dt), self._method(method), _ptr(_f64(tau, self.ntau, "tau")),
            _ptr(_f64(fext, 6 * self.nb, "fext")), _ptr(_f64(gravity, 3, "gravity")),
            _ptr(_f64(ground, 7, "ground")), _ptr(None if damping is None else _f64(damping, self.nv)),
            float(max_penetration), _ptr(fn), _ptr(imu), _ptr(stats), _ptr(info), _ptr(self.params))
        return done, fn, imu, info

    def stepper(self, x: np.ndarray, gravity, ground, method="euler", damping=None, max_penetration=0.05,
                stats=None) -> "Stepper":
        """``integrate`` on one state array with gravity, ground and damping held, for a loop
        that calls it every control period (see Stepper)."""
        return Stepper(self, x, gravity, ground, method, damping, max_penetration, stats)

    def evaluator(self, gravity, ground, damping=None) -> "Evaluator":
        """``rhs`` with gravity, ground and damping held, for a loop that calls it every
        control period (see Evaluator)."""
        return Evaluator(self, gravity, ground, damping)

    def run(self, x: np.ndarray, k0: int, nperiods: int, steps_per_period: int, dt: float, packed,
            fext, gravity, ground, method="euler", damping=None, max_penetration=0.05, log_every=0,
            stats=None, budget=None):
        """Run nperiods control periods under a packed Program.  Returns
        (periods done, log rows (n, log_width), info[4]).  Fewer periods than asked with
        info[0] == 0: the call used up ``budget`` seconds of wall time (default WALL_BUDGET;
        0: none) and hands control back (signals are handled between calls); go on from
        k0 + done."""
        gains, tabs, tt, ty = packed
        nrows = nperiods // log_every + 1 if log_every > 0 else 0
        log = np.empty((max(nrows, 1), self.log_width))
        nlog, info = ctypes.c_int(0), np.zeros(4)
        done = self.lib.ssmm_sim_run(
            _ptr(x), int(k0), int(nperiods), int(steps_per_period), float(dt), self._method(method),
            _ptr(gains), tabs.ctypes.data_as(_PI), _ptr(tt), _ptr(ty), _ptr(_f64(fext, 6 * self.nb, "fext")),
            _ptr(_f64(gravity, 3, "gravity")), _ptr(_f64(ground, 7, "ground")),
            _ptr(None if damping is None else _f64(damping, self.nv)), float(max_penetration),
            int(log_every), _ptr(log), ctypes.byref(nlog), _ptr(stats), _ptr(info), _ptr(self.params),
            float(WALL_BUDGET if budget is None else budget))
        return done, log[:nlog.value].copy(), info


def _held(c: CSim, gravity, ground, damping) -> list:
    """Validated float64 copies of the inputs a Stepper or an Evaluator holds."""
    return [_f64(gravity, 3, "gravity").copy(), _f64(ground, 7, "ground").copy(),
            None if damping is None else _f64(damping, c.nv, "damping").copy()]


class Stepper:
    """Repeated ssmm_sim_integrate calls on one state array x (float64, contiguous, stepped in
    place) with gravity, ground, damping and the statistics array held: their addresses are
    taken once (not ``a.ctypes.data`` again at every call) and the torques and forces of each
    call are copied into held buffers.  ``fn``, ``imu`` and ``info`` are the buffers the last
    call wrote (copy them to keep them)."""

    def __init__(self, c: CSim, x, gravity, ground, method, damping, max_penetration, stats):
        if not (isinstance(x, np.ndarray) and x.dtype == np.float64 and x.shape == (c.nx,)
                and x.flags.c_contiguous):
            raise ScenarioError(f"x: expected a contiguous float64 array of {c.nx} values (the full state), "
                                f"got {getattr(x, 'shape', type(x).__name__)}")
        self.c, self.x, self.stats = c, x, stats
        self.tau, self.fext = np.zeros(c.ntau), np.zeros(6 * c.nb)
        self.held = _held(c, gravity, ground, damping)
        self.out = np.zeros(c.nb + 3 + 4)
        self.fn, self.imu, self.info = self.out[:c.nb], self.out[c.nb:c.nb + 3], self.out[c.nb + 3:]
        a = self.out.ctypes.data
        self._args = (x.ctypes.data, c._method(method), self.tau.ctypes.data, self.fext.ctypes.data,
                      *(_ptr(h) for h in self.held), float(max_penetration), a, a + 8 * c.nb,
                      _ptr(stats), a + 8 * (c.nb + 3), _ptr(c.params))

    def __call__(self, nsteps: int, dt: float, tau, fext, with_stats: bool = True) -> int:
        """Step nsteps times with tau and fext held; returns the steps done (info: why fewer)."""
        self.tau[:] = tau
        self.fext[:] = fext
        x, method, pt, pf, pg, pgr, pd, mp, pfn, pimu, ps, pinfo, pp = self._args
        return self.c.lib.ssmm_sim_integrate(x, nsteps, dt, method, pt, pf, pg, pgr, pd, mp, pfn, pimu,
                                             ps if with_stats else None, pinfo, pp)


class Evaluator:
    """Repeated ssmm_sim_rhs calls with gravity, ground and damping held (addresses taken
    once, like Stepper): ``ev(x, tau, fext)`` writes ``xdot``, ``fn``, ``imu`` and ``lam``,
    buffers the next call overwrites; x may be the held ``ev.x``, filled in place."""

    def __init__(self, c: CSim, gravity, ground, damping):
        self.c = c
        self.x, self.tau, self.fext = np.zeros(c.nx), np.zeros(c.ntau), np.zeros(6 * c.nb)
        self.held = _held(c, gravity, ground, damping)
        self.xdot, self.fn, self.imu, self.lam = np.zeros(c.nx), np.zeros(c.nb), np.zeros(3), np.zeros(c.nc)
        self._args = tuple(_ptr(a) for a in (self.x, self.tau, self.fext, *self.held, self.xdot, self.fn,
                                              self.imu, self.lam, c.params))

    def __call__(self, x, tau, fext) -> None:
        if x is not self.x:
            self.x[:] = x
        self.tau[:] = tau
        self.fext[:] = fext
        self.c.lib.ssmm_sim_rhs(*self._args)


def load_sim(generated: Path | str = GENERATED, name: str = "cat262c", flags=DEFAULT_FLAGS,
             params=None) -> CSim:
    return CSim(generated, name, flags, params)


def solve_ivp_route(sim: CSim, x0, t_span, tau_fn, gravity, ground, fext_fn=None, rhs="c",
                    method="LSODA", rtol=1e-9, atol=1e-12, t_eval=None, max_step=np.inf, **kw):
    """Integrate x' = f(x) with scipy.integrate.solve_ivp (no quaternion
    normalisation, inputs evaluated at every call: no hold).  rhs = "c" uses the
    compiled state_derivative, "numpy" the generated NumPy module.
    tau_fn(t, q, v) -> tau; fext_fn(t, q, v) -> fext (36) or None."""
    from scipy.integrate import solve_ivp  # lazy: SciPy only for the reference integrator
    nq, nv = sim.nq, sim.nv
    zero_fext = np.zeros(6 * sim.nb)
    if rhs == "numpy":
        npm = load_model(sim.name, "numpy", sim.generated)

        def f_rhs(x, tau, fext):
            extra = () if sim.params is None else (sim.params,)
            return npm.state_derivative(x, tau, fext, gravity, ground, *extra)[0]
    else:
        def f_rhs(x, tau, fext):
            return sim.rhs(x, tau, fext, gravity, ground)[0]

    def f(t, x):
        q, v = x[:nq], x[nq:nq + nv]
        fext = zero_fext if fext_fn is None else fext_fn(t, q, v)
        return f_rhs(x, tau_fn(t, q, v), fext)

    return solve_ivp(f, t_span, np.asarray(x0, dtype=float), method=method, rtol=rtol, atol=atol,
                     t_eval=t_eval, max_step=max_step, **kw)
