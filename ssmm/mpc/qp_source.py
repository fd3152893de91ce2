"""C source of the Gauss–Newton QP of ssmm/mpc/condensed.py, appended to the shooting
step's wrapper (ssmm/mpc/shooting.py: it uses that file's NX, NU, NW, ``step`` and
``loads``), so the linearisation, the Riccati step and the condensing run in compiled
code with the sizes known at compile time.

* ``ssmm_mpc_linearise``: the horizon at the guess (X̄, Ū): x̄⁺_k = F(x̄_k, τ_k) with A_k,
  B_k (RK4 sensitivities, B scaled by the torque limits), the wheel loads f_k and ∂f_k/∂x
  for k ≤ N;
* ``ssmm_mpc_riccati`` / ``ssmm_mpc_rollout``: the unconstrained step on the stage-wise
  form (the recursion in the comment above the function) and whether it meets every row
  of the condensed QP strictly (the QP with its rows: ssmm/mpc/activeset_source.py);
* ``ssmm_mpc_condense``: with the residuals' values and Jacobians (r_k, J_x,k, J_u,k and
  the terminal r_N, J_x,N, from CasADi)
  1. condenses (Bock & Plitt 1984): d_k = x̄⁺_k − x̄_{k+1}, Δx_k = E_k z + e_k with
     E_0 = [I 0] (the initial step free, o = nx) or 0, E_{k+1} = A_k E_k + B_k P_k,
     e_{k+1} = A_k e_k + d_k, z = [Δx_0 (o of them); Δu];
  2. forms the Gauss–Newton cost Σ_k |c_k + M_k z|² with M_k = J_x,k E_k + J_u,k P_k,
     c_k = r_k + J_x,k e_k: H = Σ M_kᵀ M_k over the state-dependent rows (E_k has columns
     only before o + k nu: the upper triangle of the leading block, then mirrored), the
     input-only rows' J_uᵀ J_u on the diagonal blocks, f = Σ M_kᵀ c_k;
  3. writes the constraint rows in the NLP's order — state bounds (k ≥ 1), loads
     (k ≥ first_load), traction (−, then +) — and their bounds, split into the Δu columns
     (Au) and the Δx_0 columns (Ax), the leading nU bounds on Δu alone.
  Outputs (row-major): Hu (nU×nU, symmetric), Hux (nU×o), fu (nU), Au (m×nU), Ax (m×o),
  lb, ub (nU + m), E ((N+1)×NX×nz), e ((N+1)×NX); returns 0, or −1 when out of memory.
"""

SOURCE = r"""
#include <stdlib.h>
#define QP_INF 1e30

/* out[j] += Σ_i coef[i cs] src[i ss + j] (j < w, i < m): the non-zero coefficients four at a
   time, so that out is loaded and stored once per four rows */
static void axpy_rows(double *restrict out, int w, int m, const double *coef, int cs, const double *src,
                      int ss) {
    double c[m > 0 ? m : 1];
    const double *p[m > 0 ? m : 1];
    int nn = 0, i = 0;
    for (int q = 0; q < m; ++q) {
        const double v = coef[(size_t)q * cs];
        if (v != 0.0) {
            c[nn] = v;
            p[nn++] = src + (size_t)q * ss;
        }
    }
    for (; i + 4 <= nn; i += 4) {
        const double c0 = c[i], c1 = c[i + 1], c2 = c[i + 2], c3 = c[i + 3];
        const double *restrict p0 = p[i], *restrict p1 = p[i + 1], *restrict p2 = p[i + 2], *restrict p3 = p[i + 3];
        for (int j = 0; j < w; ++j) out[j] += c0 * p0[j] + c1 * p1[j] + c2 * p2[j] + c3 * p3[j];
    }
    for (; i < nn; ++i) {
        const double c0 = c[i];
        const double *restrict p0 = p[i];
        for (int j = 0; j < w; ++j) out[j] += c0 * p0[j];
    }
}

typedef struct {
    int n, o, first_load, nb, nr, nrN, nxr, nur;
    double load_scale, margin;
    const int *bidx, *wu, *xrows, *urows;   /* bounded states (nb); wheel inputs (NW); residual rows */
    const double *xlo, *xhi, *rmu, *tau_max; /* (nb), (nb), (NW), (NU) */
} ssmm_qp_layout;

/* The horizon at (X, U): xn_k, A_k[r][m] = Sx_k[m NX + r], B_k[r][j] = Su_k[j NX + r]
   (column-major, B scaled by the torque limits), the loads fn_k and dfn_k (column-major NW x NX) */
int ssmm_mpc_linearise(const ssmm_qp_layout *L, const double *X, const double *U, const double *pl,
                       const double *fe, double *Sx, double *Su, double *xn, double *fn, double *dfn) {
    const int n = L->n;
    double tau[NU];
    for (int k = 0; k < n; ++k) {
        for (int j = 0; j < NU; ++j) tau[j] = U[k * NU + j] * L->tau_max[j];
        double *Sk = Sx + (size_t)k * NX * NX, *Bk = Su + (size_t)k * NX * NU;
        step(X + (size_t)k * NX, tau, pl, fe, xn + (size_t)k * NX, Sk, Bk);
        for (int j = 0; j < NU; ++j)
            for (int i = 0; i < NX; ++i) Bk[j * NX + i] *= L->tau_max[j];
    }
    for (int k = 0; k <= n; ++k) loads(X + (size_t)k * NX, fn + (size_t)k * NW, dfn + (size_t)k * NW * NX);
    return 0;
}

/* The condensed QP from a linearisation (ssmm_mpc_linearise's outputs; the module docstring) */
int ssmm_mpc_condense(const ssmm_qp_layout *L, const double *X, const double *U, const double *r,
                      const double *Jx, const double *Ju, const double *rN, const double *JxN,
                      const double *Sx, const double *Su, const double *xn, const double *fn,
                      const double *dfn, double *E, double *e, double *Hu, double *Hux, double *fu,
                      double *Au, double *Ax, double *lb, double *ub) {
    const int n = L->n, o = L->o, nU = n * NU, nz = o + nU, nr = L->nr, nrN = L->nrN;
    const int nb = L->nb, nxr = L->nxr, nur = L->nur, fl0 = L->first_load;
    const double LS = L->load_scale;
    const int nmax = nxr > nrN ? nxr : nrN;
    double *H = malloc(sizeof(double) * ((size_t)nz * nz + (size_t)nmax * nz + nz + (size_t)NW * nz + nmax));
    if (!H) return -1;
    double *M = H + (size_t)nz * nz, *f = M + (size_t)nmax * nz, *DE = f + nz, *cs = DE + (size_t)NW * nz;

    /* 1. condensing */
    memset(E, 0, sizeof(double) * (size_t)(n + 1) * NX * nz);
    memset(e, 0, sizeof(double) * (size_t)(n + 1) * NX);
    for (int i = 0; i < o; ++i) E[(size_t)i * nz + i] = 1.0;
    for (int k = 0; k < n; ++k) {
        const double *Sk = Sx + (size_t)k * NX * NX, *Bk = Su + (size_t)k * NX * NU;
        const double *E0 = E + (size_t)k * NX * nz, *e0 = e + (size_t)k * NX;
        double *E1 = E + (size_t)(k + 1) * NX * nz, *e1 = e + (size_t)(k + 1) * NX;
        const int ck = o + k * NU;
        for (int i = 0; i < NX; ++i) {
            double *restrict row = E1 + (size_t)i * nz;
            double acc = xn[(size_t)k * NX + i] - X[(size_t)(k + 1) * NX + i];
            axpy_rows(row, ck, NX, Sk + i, NX, E0, nz);
            for (int m = 0; m < NX; ++m) acc += Sk[m * NX + i] * e0[m];
            for (int j = 0; j < NU; ++j) row[ck + j] = Bk[j * NX + i];
            e1[i] = acc;
        }
    }

    /* 2. the cost: H (nz x nz, upper triangle first), f */
    memset(H, 0, sizeof(double) * (size_t)nz * nz);
    memset(f, 0, sizeof(double) * nz);
    for (int k = 0; k <= n; ++k) {
        const int term = k == n, ck = o + k * NU, w = term ? nz : ck + NU;   /* M_k's columns */
        const int rows = term ? nrN : nxr, ld = term ? nrN : nr;
        const double *J = term ? JxN : Jx + (size_t)k * NX * nr;             /* column j at J[j ld + i] */
        const double *ek = e + (size_t)k * NX, *Ek = E + (size_t)k * NX * nz;
        for (int q = 0; q < rows; ++q) {
            const int i = term ? q : L->xrows[q];
            double *restrict Mq = M + (size_t)q * nz;
            double cq = term ? rN[i] : r[(size_t)k * nr + i];
            memset(Mq, 0, sizeof(double) * w);
            axpy_rows(Mq, ck, NX, J + i, ld, Ek, nz);
            for (int a = 0; a < NX; ++a) cq += J[(size_t)a * ld + i] * ek[a];
            if (!term)
                for (int p = 0; p < NU; ++p) Mq[ck + p] = Ju[((size_t)k * NU + p) * nr + i];
            cs[q] = cq;
        }
        /* H[:w, :w] upper += M_kᵀ M_k, f[:w] += M_kᵀ c_k */
        for (int a = 0; a < w; ++a) {
            axpy_rows(H + (size_t)a * nz + a, w - a, rows, M + a, nz, M + a, nz);
            for (int q = 0; q < rows; ++q) f[a] += M[(size_t)q * nz + a] * cs[q];
        }
        if (term) break;
        for (int q = 0; q < nur; ++q) {                    /* input-only rows: the diagonal block */
            const int i = L->urows[q];
            const double cq = r[(size_t)k * nr + i];
            for (int p = 0; p < NU; ++p) {
                const double jp = Ju[((size_t)k * NU + p) * nr + i];
                if (jp == 0.0) continue;
                double *Hp = H + (size_t)(ck + p) * nz + ck;
                for (int s = p; s < NU; ++s) Hp[s] += jp * Ju[((size_t)k * NU + s) * nr + i];
                f[ck + p] += jp * cq;
            }
        }
    }
    for (int i = 0; i < nU; ++i) {
        const double *Hi = H + (size_t)(o + i) * nz + o;
        double *out = Hu + (size_t)i * nU;
        for (int j = i; j < nU; ++j) out[j] = Hi[j];
        for (int j = 0; j < i; ++j) out[j] = Hu[(size_t)j * nU + i];
        for (int j = 0; j < o; ++j) Hux[(size_t)i * o + j] = H[(size_t)j * nz + o + i];
        fu[i] = f[o + i];
    }

    /* 3. the constraint rows */
    const int r_load = n * nb, r_minus = r_load + (n + 1 - fl0) * NW, r_plus = r_minus + n * NW;
    double *lbr = lb + nU, *ubr = ub + nU;
    for (int i = 0; i < nU; ++i) {
        lb[i] = -1.0 - U[i];
        ub[i] = 1.0 - U[i];
    }
    for (int k = 1; k <= n; ++k)
        for (int q = 0; q < nb; ++q) {
            const int b = L->bidx[q], row = (k - 1) * nb + q;
            const double xk = X[(size_t)k * NX + b] + e[(size_t)k * NX + b];
            const double *v = E + ((size_t)k * NX + b) * nz;
            memcpy(Au + (size_t)row * nU, v + o, sizeof(double) * nU);
            if (o) memcpy(Ax + (size_t)row * o, v, sizeof(double) * o);
            lbr[row] = L->xlo[q] - xk;
            ubr[row] = L->xhi[q] - xk;
        }
    for (int k = 0; k <= n; ++k) {
        const double *Ek = E + (size_t)k * NX * nz, *ek = e + (size_t)k * NX, *D = dfn + (size_t)k * NW * NX;
        const int ck = o + k * NU;
        double flk[NW];
        for (int wi = 0; wi < NW; ++wi) {                  /* DE_k = dfn_k E_k (columns < ck), the loads at z = 0 */
            double *restrict row = DE + (size_t)wi * nz;
            double acc = fn[(size_t)k * NW + wi];
            memset(row, 0, sizeof(double) * nz);
            axpy_rows(row, ck, NX, D + wi, NW, Ek, nz);
            for (int a = 0; a < NX; ++a) acc += D[a * NW + wi] * ek[a];
            flk[wi] = acc;
        }
        if (k >= fl0)
            for (int wi = 0; wi < NW; ++wi) {
                const int row = r_load + (k - fl0) * NW + wi;
                const double *v = DE + (size_t)wi * nz;
                double *au = Au + (size_t)row * nU;
                for (int j = o; j < nz; ++j) au[j - o] = v[j] * LS;
                for (int j = 0; j < o; ++j) Ax[(size_t)row * o + j] = v[j] * LS;
                lbr[row] = (L->margin - flk[wi]) * LS;
                ubr[row] = QP_INF;
            }
        if (k == n) break;
        for (int wi = 0; wi < NW; ++wi) {
            const int u = L->wu[wi], rm = r_minus + k * NW + wi, rp = r_plus + k * NW + wi;
            const double mu = L->rmu[wi], tm = L->tau_max[u], tw = U[(size_t)k * NU + u] * tm;
            const double *v = DE + (size_t)wi * nz;
            double *am = Au + (size_t)rm * nU, *ap = Au + (size_t)rp * nU;
            memset(am, 0, sizeof(double) * nU);
            memset(ap, 0, sizeof(double) * nU);
            for (int j = o; j < ck; ++j) {
                am[j - o] = -mu * v[j] * LS;
                ap[j - o] = mu * v[j] * LS;
            }
            am[k * NU + u] = tm * LS;
            ap[k * NU + u] = tm * LS;
            for (int j = 0; j < o; ++j) {
                Ax[(size_t)rm * o + j] = -mu * v[j] * LS;
                Ax[(size_t)rp * o + j] = mu * v[j] * LS;
            }
            lbr[rm] = -QP_INF;
            ubr[rm] = (mu * flk[wi] - tw) * LS;
            lbr[rp] = (-tw - mu * flk[wi]) * LS;
            ubr[rp] = QP_INF;
        }
    }
    free(H);
    return 0;
}

/* The unconstrained Gauss–Newton step by the Riccati recursion (the stage-wise form of the
   condensed QP without its rows: the same minimiser, −H⁻¹f): with the stage cost
   ½|r_k + J_x Δx + J_u Δu|² (Q = J_xᵀJ_x, S = J_uᵀJ_x, R = J_uᵀJ_u, q = J_xᵀr, s = J_uᵀr) and
   Δx_{k+1} = A_k Δx_k + B_k Δu_k + d_k, from P_N = Q_N, p_N = q_N backwards:
   G = R + BᵀPB, M = S + BᵀPA, g = s + Bᵀ(Pd + p), K_k = −G⁻¹M, k_k = −G⁻¹g,
   P ← Q + AᵀPA + MᵀK_k, p ← q + Aᵀ(Pd + p) + Mᵀk_k.  K (n x NU x NX), kff (n x NU), row-major;
   Lg (n x NU x NU, or NULL): the Cholesky factors of the G_k (lower triangles, G_k = Lg Lgᵀ).
   Returns 0, 1 when a G is not positive definite, −1 when out of memory. */
int ssmm_mpc_riccati(const ssmm_qp_layout *L, const double *X, const double *r, const double *Jx,
                     const double *Ju, const double *rN, const double *JxN, const double *Sx,
                     const double *Su, const double *xn, double *K, double *kff, double *Lg) {
    const int n = L->n, nr = L->nr, nrN = L->nrN;
    const int nj = nr > nrN ? nr : nrN;
    double P[NX * NX], p[NX], PA[NX * NX], PB[NX * NU], Pd[NX], Pn[NX * NX], pn[NX];
    double Ar[NX * NX], Br[NX * NU], G[NU * NU], Mm[NU * NX], g[NU];
    double *Jr = malloc(sizeof(double) * (size_t)nj * (NX + NU));         /* J_x, J_u row-major */
    if (!Jr) return -1;
    double *Jur = Jr + (size_t)nj * NX;
    /* the terminal cost: P = J_Nᵀ J_N, p = J_Nᵀ r_N (row-major products as row updates) */
    for (int i = 0; i < nrN; ++i)
        for (int a = 0; a < NX; ++a) Jr[i * NX + a] = JxN[a * nrN + i];
    memset(P, 0, sizeof P);
    for (int a = 0; a < NX; ++a) {
        axpy_rows(P + a * NX, NX, nrN, Jr + a, NX, Jr, NX);
        double acc = 0.0;
        for (int i = 0; i < nrN; ++i) acc += JxN[a * nrN + i] * rN[i];
        p[a] = acc;
    }
    for (int k = n - 1; k >= 0; --k) {
        const double *A = Sx + (size_t)k * NX * NX, *B = Su + (size_t)k * NX * NU;   /* column-major */
        const double *J = Jx + (size_t)k * NX * nr, *Jv = Ju + (size_t)k * NU * nr, *rk = r + (size_t)k * nr;
        for (int m = 0; m < NX; ++m) {
            for (int c = 0; c < NX; ++c) Ar[m * NX + c] = A[c * NX + m];
            for (int j = 0; j < NU; ++j) Br[m * NU + j] = B[j * NX + m];
        }
        for (int i = 0; i < nr; ++i) {
            for (int a = 0; a < NX; ++a) Jr[i * NX + a] = J[a * nr + i];
            for (int j = 0; j < NU; ++j) Jur[i * NU + j] = Jv[j * nr + i];
        }
        /* PA = P A, PB = P B, Pd = P d + p */
        memset(PA, 0, sizeof PA);
        memset(PB, 0, sizeof PB);
        for (int i = 0; i < NX; ++i) {
            axpy_rows(PA + i * NX, NX, NX, P + i * NX, 1, Ar, NX);
            axpy_rows(PB + i * NU, NU, NX, P + i * NX, 1, Br, NU);
            double acc = p[i];
            for (int m = 0; m < NX; ++m) acc += P[i * NX + m] * (xn[(size_t)k * NX + m] - X[(size_t)(k + 1) * NX + m]);
            Pd[i] = acc;
        }
        /* G = R + Bᵀ PB, M = S + Bᵀ PA, g = s + Bᵀ Pd */
        memset(G, 0, sizeof G);
        memset(Mm, 0, sizeof Mm);
        for (int j = 0; j < NU; ++j) {
            const double *Bj = B + j * NX, *Jj = Jv + j * nr;
            axpy_rows(G + j * NU, NU, nr, Jj, 1, Jur, NU);
            axpy_rows(G + j * NU, NU, NX, Bj, 1, PB, NU);
            axpy_rows(Mm + j * NX, NX, nr, Jj, 1, Jr, NX);
            axpy_rows(Mm + j * NX, NX, NX, Bj, 1, PA, NX);
            double acc = 0.0;
            for (int i = 0; i < nr; ++i) acc += Jj[i] * rk[i];
            for (int m = 0; m < NX; ++m) acc += Bj[m] * Pd[m];
            g[j] = acc;
        }
        /* G = L Lᵀ in place (lower), then K = −G⁻¹ M, kff = −G⁻¹ g */
        for (int j = 0; j < NU; ++j) {
            double d = G[j * NU + j];
            for (int l = 0; l < j; ++l) d -= G[j * NU + l] * G[j * NU + l];
            if (!(d > 0.0)) {
                free(Jr);
                return 1;
            }
            d = sqrt(d);
            G[j * NU + j] = d;
            for (int i = j + 1; i < NU; ++i) {
                double acc = G[i * NU + j];
                for (int l = 0; l < j; ++l) acc -= G[i * NU + l] * G[j * NU + l];
                G[i * NU + j] = acc / d;
            }
        }
        if (Lg) memcpy(Lg + (size_t)k * NU * NU, G, sizeof G);
        double *Kk = K + (size_t)k * NU * NX, *kk = kff + (size_t)k * NU;
        for (int c = 0; c <= NX; ++c) {                    /* the NX columns of M, then g */
            double y[NU];
            for (int j = 0; j < NU; ++j) {
                double acc = c < NX ? Mm[j * NX + c] : g[j];
                for (int l = 0; l < j; ++l) acc -= G[j * NU + l] * y[l];
                y[j] = acc / G[j * NU + j];
            }
            for (int j = NU - 1; j >= 0; --j) {
                double acc = y[j];
                for (int l = j + 1; l < NU; ++l) acc -= G[l * NU + j] * y[l];
                y[j] = acc / G[j * NU + j];
            }
            for (int j = 0; j < NU; ++j) {
                if (c < NX) Kk[j * NX + c] = -y[j];
                else kk[j] = -y[j];
            }
        }
        /* P ← Q + Aᵀ PA + Mᵀ K (symmetrised), p ← q + Aᵀ Pd + Mᵀ kff */
        memset(Pn, 0, sizeof Pn);
        for (int a = 0; a < NX; ++a) {
            axpy_rows(Pn + a * NX, NX, nr, Jr + a, NX, Jr, NX);
            axpy_rows(Pn + a * NX, NX, NX, Ar + a, NX, PA, NX);
            axpy_rows(Pn + a * NX, NX, NU, Mm + a, NX, Kk, NX);
            const double *Aa = A + a * NX, *Ja = J + a * nr;
            double acc = 0.0;
            for (int i = 0; i < nr; ++i) acc += Ja[i] * rk[i];
            for (int m = 0; m < NX; ++m) acc += Aa[m] * Pd[m];
            for (int j = 0; j < NU; ++j) acc += Mm[j * NX + a] * kk[j];
            pn[a] = acc;
        }
        for (int a = 0; a < NX; ++a) {
            for (int b = a; b < NX; ++b) P[a * NX + b] = P[b * NX + a] = 0.5 * (Pn[a * NX + b] + Pn[b * NX + a]);
            p[a] = pn[a];
        }
    }
    free(Jr);
    return 0;
}

/* The Riccati step's rollout from Δx_0 = dx0: Δu_k = K_k Δx_k + kff_k, Δx_{k+1} = A_k Δx_k +
   B_k Δu_k + d_k (dX (n+1) x NX, dU n x NU), and whether every row of the condensed QP holds
   strictly at it — Δu's bounds, the state bounds (k ≥ 1), the loads (k ≥ first_load) and
   the traction (k < n), at the linearised loads fn_k + dfn_k Δx_k: returns 1 if so, else 0. */
int ssmm_mpc_rollout(const ssmm_qp_layout *L, const double *X, const double *U, const double *dx0,
                     const double *Sx, const double *Su, const double *xn, const double *fn,
                     const double *dfn, const double *K, const double *kff, double *dX, double *dU) {
    const int n = L->n, nb = L->nb, fl0 = L->first_load;
    int ok = 1;
    for (int i = 0; i < NX; ++i) dX[i] = dx0 ? dx0[i] : 0.0;
    for (int k = 0; k <= n; ++k) {
        const double *dx = dX + (size_t)k * NX, *D = dfn + (size_t)k * NW * NX;
        double fl[NW];
        for (int w = 0; w < NW; ++w) {
            double acc = fn[(size_t)k * NW + w];
            for (int a = 0; a < NX; ++a) acc += D[a * NW + w] * dx[a];
            fl[w] = acc;
        }
        if (k >= 1)
            for (int q = 0; q < nb; ++q) {
                const double v = X[(size_t)k * NX + L->bidx[q]] + dx[L->bidx[q]];
                ok &= v > L->xlo[q] && v < L->xhi[q];
            }
        if (k >= fl0)
            for (int w = 0; w < NW; ++w) ok &= fl[w] > L->margin;
        if (k == n) break;
        const double *A = Sx + (size_t)k * NX * NX, *B = Su + (size_t)k * NX * NU;
        const double *Kk = K + (size_t)k * NU * NX;
        double *du = dU + (size_t)k * NU, *dn = dX + (size_t)(k + 1) * NX;
        for (int j = 0; j < NU; ++j) {
            double acc = kff[(size_t)k * NU + j];
            for (int a = 0; a < NX; ++a) acc += Kk[j * NX + a] * dx[a];
            du[j] = acc;
            const double u = U[(size_t)k * NU + j];
            ok &= acc > -1.0 - u && acc < 1.0 - u;
        }
        for (int w = 0; w < NW; ++w) {
            const int u = L->wu[w];
            const double tw = (U[(size_t)k * NU + u] + du[u]) * L->tau_max[u], lim = L->rmu[w] * fl[w];
            ok &= tw < lim && tw > -lim;
        }
        for (int i = 0; i < NX; ++i) dn[i] = xn[(size_t)k * NX + i] - X[(size_t)(k + 1) * NX + i];
        for (int a = 0; a < NX; ++a) {
            const double *Aa = A + a * NX, xa = dx[a];
            for (int i = 0; i < NX; ++i) dn[i] += Aa[i] * xa;
        }
        for (int j = 0; j < NU; ++j) {
            const double *Bj = B + j * NX, uj = du[j];
            for (int i = 0; i < NX; ++i) dn[i] += Bj[i] * uj;
        }
    }
    return ok;
}
"""
