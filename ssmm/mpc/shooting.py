"""The NMPC's shooting step from the emitted derivatives (no run-time AD).

The same four external functions as ``compiled.compiled_step`` (CasADi's external
C API, so ``ca.external`` uses them in the NLP):

    F(x, tau, payload, fext) -> xnext                 classical RK4 of control_dynamics
    jac_F(x, tau, payload, fext, out_xnext) -> dF/dx, dF/dtau, 0, 0
    Lw(x) -> fn, jac_Lw(x, out_fn) -> dfn/dx            wheel_loads and its emitted Jacobian

jac_F is the RK4 step's forward sensitivity, propagated stage by stage with the
emitted ``control_dynamics_jacobian`` (A = ∂f/∂x, B = ∂f/∂tau, sparse, CSC):
for z_i = z + c_i h k_{i-1}, Z_i = S + c_i h K_{i-1}, K_i = A(z_i) Z_i (+ B(z_i) for
tau), S' = S + h/6 (K_1 + 2K_2 + 2K_3 + K_4) (Hairer, Nørsett & Wanner I, II.6: the
variational equation integrated by the same method, so S' is the exact derivative
of the discrete step).  ``ssmm_mpc_horizon`` runs the whole horizon in one call and
ssmm/mpc/qp_source.py's functions the linearisation, the Riccati step and the condensing of
ssmm/mpc/condensed.py, ssmm/mpc/activeset_source.py's its QP with the rows.  Only the four
generated functions used are compiled, with
the wrapper below, at -O3 (the RK4 sensitivity's fixed-size loops vectorise there), the large
ones at their own flags, all for the host's instruction set (ssmm/mpc/host.py).
"""
from __future__ import annotations

import hashlib
from pathlib import Path

import casadi as ca

from derive.emit import registry
from derive.emit.targets import TARGETS

from ..backends import cache_dir, compile_functions
from ..backends.compile import large_cflags as backend_large_cflags
from . import activeset_source, qp_source
from .host import host_flags

FLAGS = ("-O3",)
USED = registry.subset(registry.CONTROLLER)      # the generated functions the step calls


def _ints(xs) -> str:
    return ", ".join(str(int(x)) for x in xs)


WRAPPER = r"""
#include <string.h>
#define casadi_int long long int
#define NX {nx}
#define NU {nu}
#define NW {nw}
#define SUBSTEPS {substeps}
static const double GRAVITY[3] = {{{gravity}}};
static const double GROUND[{nground}] = {{{ground}}};
static const double DT = {dt!r};
static const int A_colptr[] = {{{a_colptr}}}, A_rowind[] = {{{a_rowind}}};
static const int B_colptr[] = {{{b_colptr}}}, B_rowind[] = {{{b_rowind}}};
static const double ZERO[64] = {{0}};

/* M (CSC, nz) -> dense NX x ncols, column-major: A is over half full (a dense
   product with compile-time sizes vectorises; the CSC one cannot) */
static void csc_dense(const int *colptr, const int *rowind, const double *nz, int ncols, double *M) {{
    memset(M, 0, (size_t)NX * ncols * sizeof(double));
    for (int c = 0; c < ncols; ++c)
        for (int k = colptr[c]; k < colptr[c + 1]; ++k) M[c * NX + rowind[k]] = nz[k];
}}

/* K (NX x m, column-major) = A (NX x NX dense) Z (NX x m); restrict and a local
   accumulator let the compiler keep a column in vector registers */
static void gemm(const double *restrict A, const double *restrict Z, int m, double *restrict K) {{
    for (int j = 0; j < m; ++j) {{
        double acc[NX] = {{0}};
        for (int c = 0; c < NX; ++c) {{
            if (A_colptr[c] == A_colptr[c + 1]) continue;      /* a structurally zero column of A */
            const double s = Z[j * NX + c];
            for (int r = 0; r < NX; ++r) acc[r] += A[c * NX + r] * s;
        }}
        memcpy(K + j * NX, acc, sizeof acc);
    }}
}}

/* K (NX x NU) += B (CSC, nz): the direct tau term */
static void csc_add(const int *colptr, const int *rowind, const double *nz, int ncols, double *K) {{
    for (int c = 0; c < ncols; ++c)
        for (int k = colptr[c]; k < colptr[c + 1]; ++k) K[c * NX + rowind[k]] += nz[k];
}}

/* one RK4 step of dt in SUBSTEPS substeps; Sx (NX x NX), Su (NX x NU) column-major, or NULL */
static void step(const double *x0, const double *tau, const double *pl, const double *fe,
                 double *xn, double *Sx, double *Su) {{
    static const double c[4] = {{0.0, 0.5, 0.5, 1.0}}, w[4] = {{1.0, 2.0, 2.0, 1.0}};
    const double h = DT / SUBSTEPS;
    double z[NX], zs[NX], k[NX], acc[NX], fn[NW];
    double Zx[NX * NX], Zu[NX * NU], Kx[NX * NX], Ku[NX * NU], Ax[NX * NX], Au[NX * NU], Ad[NX * NX];
    double a[{nnz_a} + 1], b[{nnz_b} + 1];
    memcpy(z, x0, sizeof z);
    if (Sx) {{
        memset(Sx, 0, NX * NX * sizeof(double));
        for (int i = 0; i < NX; ++i) Sx[i * NX + i] = 1.0;
        memset(Su, 0, NX * NU * sizeof(double));
    }}
    for (int s = 0; s < SUBSTEPS; ++s) {{
        memset(acc, 0, sizeof acc);
        memset(k, 0, sizeof k);
        if (Sx) {{
            memset(Ax, 0, sizeof Ax); memset(Au, 0, sizeof Au);
            memset(Kx, 0, sizeof Kx); memset(Ku, 0, sizeof Ku);
        }}
        for (int i = 0; i < 4; ++i) {{
            for (int r = 0; r < NX; ++r) zs[r] = z[r] + c[i] * h * k[r];
            ssmm_{model}_control_dynamics(zs, tau, pl, fe, GRAVITY, GROUND, k, fn);
            for (int r = 0; r < NX; ++r) acc[r] += w[i] * k[r];
            if (!Sx) continue;
            for (int r = 0; r < NX * NX; ++r) Zx[r] = Sx[r] + c[i] * h * Kx[r];
            for (int r = 0; r < NX * NU; ++r) Zu[r] = Su[r] + c[i] * h * Ku[r];
            ssmm_{model}_control_dynamics_jacobian(zs, tau, pl, fe, GRAVITY, GROUND, a, b);
            if (s == 0 && i == 0) {{                      /* Z = [I 0]: K = [A B] (the same numbers) */
                csc_dense(A_colptr, A_rowind, a, NX, Kx);
                memset(Ku, 0, sizeof Ku);
            }} else {{
                csc_dense(A_colptr, A_rowind, a, NX, Ad);
                gemm(Ad, Zx, NX, Kx);
                gemm(Ad, Zu, NU, Ku);
            }}
            csc_add(B_colptr, B_rowind, b, NU, Ku);
            for (int r = 0; r < NX * NX; ++r) Ax[r] += w[i] * Kx[r];
            for (int r = 0; r < NX * NU; ++r) Au[r] += w[i] * Ku[r];
        }}
        for (int r = 0; r < NX; ++r) z[r] += h / 6.0 * acc[r];
        if (Sx) {{
            for (int r = 0; r < NX * NX; ++r) Sx[r] += h / 6.0 * Ax[r];
            for (int r = 0; r < NX * NU; ++r) Su[r] += h / 6.0 * Au[r];
        }}
    }}
    if (xn) memcpy(xn, z, sizeof z);
}}

#define IN(i, n) (arg[i] ? arg[i] : ZERO)
static const casadi_int sp_x[] = {{NX, 1, 1}}, sp_u[] = {{NU, 1, 1}}, sp_1[] = {{1, 1, 1}}, sp_6[] = {{6, 1, 1}};
static const casadi_int sp_xx[] = {{NX, NX, 1}}, sp_xu[] = {{NX, NU, 1}};
static const casadi_int sp_x1z[] = {{NX, 1, 0, 0}}, sp_x6z[] = {{NX, 6, 0, 0, 0, 0, 0, 0, 0}};
static const casadi_int sp_w[] = {{NW, 1, 1}}, sp_jw[] = {{NW, NX, {l_colptr}, {l_rowind}}};
static const char *names_F_in[] = {{"x", "tau", "payload", "fext", "out_xnext"}};
static const char *names_jF_out[] = {{"jac_xnext_x", "jac_xnext_tau", "jac_xnext_payload", "jac_xnext_fext"}};

casadi_int F_n_in(void) {{ return 4; }}
casadi_int F_n_out(void) {{ return 1; }}
const char *F_name_in(casadi_int i) {{ return names_F_in[i]; }}
const char *F_name_out(casadi_int i) {{ (void)i; return "xnext"; }}
const casadi_int *F_sparsity_in(casadi_int i) {{
    return i == 0 ? sp_x : i == 1 ? sp_u : i == 2 ? sp_1 : sp_6; }}
const casadi_int *F_sparsity_out(casadi_int i) {{ (void)i; return sp_x; }}
int F_work(casadi_int *sz_arg, casadi_int *sz_res, casadi_int *sz_iw, casadi_int *sz_w) {{
    *sz_arg = 4; *sz_res = 1; *sz_iw = 0; *sz_w = 0; return 0; }}
int F(const double **arg, double **res, casadi_int *iw, double *w, int mem) {{
    (void)iw; (void)w; (void)mem;
    step(IN(0, NX), IN(1, NU), IN(2, 1), IN(3, 6), res[0], 0, 0);
    return 0;
}}

casadi_int jac_F_n_in(void) {{ return 5; }}
casadi_int jac_F_n_out(void) {{ return 4; }}
const char *jac_F_name_in(casadi_int i) {{ return names_F_in[i]; }}
const char *jac_F_name_out(casadi_int i) {{ return names_jF_out[i]; }}
const casadi_int *jac_F_sparsity_in(casadi_int i) {{
    return i == 0 ? sp_x : i == 1 ? sp_u : i == 2 ? sp_1 : i == 3 ? sp_6 : sp_x; }}
const casadi_int *jac_F_sparsity_out(casadi_int i) {{
    return i == 0 ? sp_xx : i == 1 ? sp_xu : i == 2 ? sp_x1z : sp_x6z; }}
int jac_F_work(casadi_int *sz_arg, casadi_int *sz_res, casadi_int *sz_iw, casadi_int *sz_w) {{
    *sz_arg = 5; *sz_res = 4; *sz_iw = 0; *sz_w = 0; return 0; }}
int jac_F(const double **arg, double **res, casadi_int *iw, double *w, int mem) {{
    double Sx[NX * NX], Su[NX * NU];
    (void)iw; (void)w; (void)mem;
    step(IN(0, NX), IN(1, NU), IN(2, 1), IN(3, 6), 0, Sx, Su);
    if (res[0]) memcpy(res[0], Sx, sizeof Sx);
    if (res[1]) memcpy(res[1], Su, sizeof Su);
    return 0;
}}

casadi_int Lw_n_in(void) {{ return 1; }}
casadi_int Lw_n_out(void) {{ return 1; }}
const char *Lw_name_in(casadi_int i) {{ (void)i; return "x"; }}
const char *Lw_name_out(casadi_int i) {{ (void)i; return "fn"; }}
const casadi_int *Lw_sparsity_in(casadi_int i) {{ (void)i; return sp_x; }}
const casadi_int *Lw_sparsity_out(casadi_int i) {{ (void)i; return sp_w; }}
int Lw_work(casadi_int *sz_arg, casadi_int *sz_res, casadi_int *sz_iw, casadi_int *sz_w) {{
    *sz_arg = 1; *sz_res = 1; *sz_iw = 0; *sz_w = 0; return 0; }}
int Lw(const double **arg, double **res, casadi_int *iw, double *w, int mem) {{
    (void)iw; (void)w; (void)mem;
    if (res[0]) ssmm_{model}_wheel_loads(IN(0, NX), GROUND, res[0]);
    return 0;
}}

/* the wheel loads fn (NW) at x and, when dfn is given, dfn/dx (column-major NW x NX) */
static void loads(const double *x, double *fn, double *dfn) {{
    double nz[{nnz_l} + 1];
    static const int L_colptr[] = {{{l_colptr}}}, L_rowind[] = {{{l_rowind}}};
    ssmm_{model}_wheel_loads(x, GROUND, fn);
    if (!dfn) return;
    ssmm_{model}_wheel_loads_jacobian(x, GROUND, nz);
    memset(dfn, 0, NW * NX * sizeof(double));
    for (int c = 0; c < NX; ++c)
        for (int i = L_colptr[c]; i < L_colptr[c + 1]; ++i) dfn[c * NW + L_rowind[i]] = nz[i];
}}

/* The whole horizon in one call (ssmm/mpc/condensed.py's checks, the tests):
   x (n+1 states), tau (n inputs), row after row.  For k < n: xn_k = F(x_k, tau_k) and, when
   A is given, A_k = dF/dx_k, B_k = dF/dtau_k (column-major NX x NX, NX x NU); for k <= n:
   fn_k the wheel loads and, when dfn is given, dfn_k = dfn/dx_k (column-major NW x NX). */
int ssmm_mpc_horizon(int n, const double *x, const double *tau, const double *pl, const double *fe,
                     double *xn, double *A, double *B, double *fn, double *dfn) {{
    for (int k = 0; k <= n; ++k) {{
        const double *xk = x + k * NX;
        if (k < n) step(xk, tau + k * NU, pl, fe, xn + k * NX, A ? A + k * NX * NX : 0, A ? B + k * NX * NU : 0);
        loads(xk, fn + k * NW, dfn ? dfn + k * NW * NX : 0);
    }}
    return 0;
}}

casadi_int jac_Lw_n_in(void) {{ return 2; }}
casadi_int jac_Lw_n_out(void) {{ return 1; }}
const char *jac_Lw_name_in(casadi_int i) {{ return i == 0 ? "x" : "out_fn"; }}
const char *jac_Lw_name_out(casadi_int i) {{ (void)i; return "jac_fn_x"; }}
const casadi_int *jac_Lw_sparsity_in(casadi_int i) {{ return i == 0 ? sp_x : sp_w; }}
const casadi_int *jac_Lw_sparsity_out(casadi_int i) {{ (void)i; return sp_jw; }}
int jac_Lw_work(casadi_int *sz_arg, casadi_int *sz_res, casadi_int *sz_iw, casadi_int *sz_w) {{
    *sz_arg = 2; *sz_res = 1; *sz_iw = 0; *sz_w = 0; return 0; }}
int jac_Lw(const double **arg, double **res, casadi_int *iw, double *w, int mem) {{
    (void)iw; (void)w; (void)mem;
    if (res[0]) ssmm_{model}_wheel_loads_jacobian(IN(0, NX), GROUND, res[0]);
    return 0;
}}
"""


def emitted_library(dt: float, gravity, ground, substeps: int, model: str, generated: Path, patterns: dict,
                    nx: int, nu: int, nw: int, flags=FLAGS, large_flags=None) -> Path:
    """The shared library of the shooting step (F, jac_F, Lw, jac_Lw, ssmm_mpc_horizon),
    compiled once into the cache: its wrapper and the generated functions it calls, one cached
    object each (ssmm/backends/compile.py, compile_functions; the registry's large ones at their
    flags), all with the host's instruction set (ssmm/mpc/host.py)."""
    host = host_flags()
    flags = tuple(flags) + host
    large_flags = backend_large_cflags() if large_flags is None else large_flags
    source = (Path(generated) / TARGETS["c"].path(model, "source")).resolve()
    if not source.is_file():
        raise RuntimeError(f"{source}: not generated (run `ssmm regenerate`)")
    (_, a_colptr, a_rowind) = patterns["control_dynamics_jacobian"]["dxcdot_dxc"]
    (_, b_colptr, b_rowind) = patterns["control_dynamics_jacobian"]["dxcdot_dtau"]
    (_, l_colptr, l_rowind) = patterns["wheel_loads_jacobian"]["dfn_dxc"]
    src = (f'#include "{Path(TARGETS["c"].path(model, "header")).name}"\n#include <math.h>\n' + WRAPPER.format(
        model=model, nx=nx, nu=nu, nw=nw, substeps=int(substeps), dt=float(dt),
        gravity=", ".join(repr(float(g)) for g in gravity), nground=len(ground),
        ground=", ".join(repr(float(g)) for g in ground), a_colptr=_ints(a_colptr), a_rowind=_ints(a_rowind),
        b_colptr=_ints(b_colptr), b_rowind=_ints(b_rowind), nnz_a=len(a_rowind), nnz_b=len(b_rowind),
        l_colptr=_ints(l_colptr), l_rowind=_ints(l_rowind), nnz_l=len(l_rowind)) + qp_source.SOURCE
           + activeset_source.SOURCE)
    header = source.with_suffix(".h").read_bytes()        # included by name: part of the wrapper's key
    key = hashlib.sha256(src.encode() + header + " ".join(flags).encode()).hexdigest()[:16]
    out = cache_dir() / "mpc"
    out.mkdir(parents=True, exist_ok=True)
    c_file = out / f"mpc_emitted_{model}_{key}.c"
    if not c_file.is_file():
        tmp = c_file.with_suffix(".tmp")
        tmp.write_text(src)
        tmp.replace(c_file)
    large = tuple(f for f in USED if registry.declaration(f).large)
    return compile_functions(source, USED, flags, large=large, large_flags=tuple(large_flags) + host,
                             extra_sources=[c_file], extra=(f"-I{Path(generated) / 'c'}",), stem=f"mpc_emitted_{model}")


def emitted_step(*args, **kwargs):
    """The compiled F and Lw (ca.external) with Jacobians from the emitted derivatives
    (arguments: ``emitted_library``'s)."""
    so = str(emitted_library(*args, **kwargs))
    return ca.external("F", so), ca.external("Lw", so)
