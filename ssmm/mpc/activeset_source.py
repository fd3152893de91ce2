"""C source of the NMPC's QP with its rows on the stage-wise form, ``ssmm_mpc_activeset`` (the
dual active-set method of Goldfarb & Idnani 1983; every H⁻¹a one Riccati solve on the
factorisation of ``ssmm_mpc_riccati``), appended to the shooting step's wrapper after
ssmm/mpc/qp_source.py's source, whose ``ssmm_qp_layout``, ``ssmm_mpc_rollout`` and ``QP_INF``
it uses (ssmm/mpc/shooting.py: NX, NU, NW).  The method and its outputs: the comment above
the function.
"""

SOURCE = r"""/* ---- the QP with its rows: a dual active-set method on the stage-wise form ----------------------
   The rows of ssmm_mpc_condense in its order, in the stage-wise variables (Δx_k, Δu_k):
   lo ≤ [Δx_k]_xi + xs Σ_a xv[a st] [Δx_k]_a + us [Δu_k]_ui ≤ hi (xi, ui < 0 and xv NULL: absent). */
typedef struct {
    int k, xi, ui, st, w;      /* w: the wheel of xv (the row's value from stage_loads) */
    const double *xv;
    double xs, us, lo, hi;
} qp_row;

/* FL_k = dfn_k Δx_k (NW per stage, k ≤ n): what the load and traction rows read of Δx */
static void stage_loads(int n, const double *dfn, const double *dX, double *FL) {
    for (int k = 0; k <= n; ++k) {
        const double *D = dfn + (size_t)k * NW * NX, *dx = dX + (size_t)k * NX;
        double *f = FL + (size_t)k * NW;
        for (int w = 0; w < NW; ++w) f[w] = 0.0;
        for (int a = 0; a < NX; ++a)
            for (int w = 0; w < NW; ++w) f[w] += D[a * NW + w] * dx[a];
    }
}

/* the row's value at (ΔX, ΔU) with FL = stage_loads(ΔX) */
static double row_dot(const qp_row *R, const double *dX, const double *dU, const double *FL) {
    double v = 0.0;
    if (R->xi >= 0) v += dX[(size_t)R->k * NX + R->xi];
    if (R->xv) v += R->xs * FL[(size_t)R->k * NW + R->w];
    if (R->ui >= 0) v += R->us * dU[(size_t)R->k * NU + R->ui];
    return v;
}

/* the rows at the linearisation (the bounds of ssmm_mpc_condense's rows with e_k in Δx_k); returns m */
static int qp_rows(const ssmm_qp_layout *L, const double *X, const double *U, const double *fn, const double *dfn,
                   qp_row *R) {
    const int n = L->n, nb = L->nb, fl0 = L->first_load;
    const double LS = L->load_scale;
    int m = 0;
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < NU; ++j) {
            const double u = U[(size_t)k * NU + j];
            R[m++] = (qp_row){k, -1, j, 0, -1, NULL, 0.0, 1.0, -1.0 - u, 1.0 - u};
        }
    for (int k = 1; k <= n; ++k)
        for (int q = 0; q < nb; ++q) {
            const int b = L->bidx[q];
            const double x = X[(size_t)k * NX + b];
            R[m++] = (qp_row){k, b, -1, 0, -1, NULL, 0.0, 0.0, L->xlo[q] - x, L->xhi[q] - x};
        }
    for (int k = fl0; k <= n; ++k)
        for (int w = 0; w < NW; ++w)
            R[m++] = (qp_row){k, -1, -1, NW, w, dfn + (size_t)k * NW * NX + w, LS, 0.0,
                              (L->margin - fn[(size_t)k * NW + w]) * LS, QP_INF};
    for (int s = -1; s <= 1; s += 2)                       /* traction: −, then + */
        for (int k = 0; k < n; ++k)
            for (int w = 0; w < NW; ++w) {
                const int u = L->wu[w];
                const double mu = L->rmu[w], tm = L->tau_max[u], tw = U[(size_t)k * NU + u] * tm;
                const double f = fn[(size_t)k * NW + w];
                R[m++] = (qp_row){k, -1, u, NW, w, dfn + (size_t)k * NW * NX + w, s * mu * LS, tm * LS,
                                  s < 0 ? -QP_INF : (-tw - mu * f) * LS, s < 0 ? (mu * f - tw) * LS : QP_INF};
            }
    return m;
}

/* lin += c a for the row R: its coefficients at its stage in cx ((n+1) x NX) and cu (n x NU) */
static void row_add(const qp_row *R, double c, double *cx, double *cu) {
    double *x = cx + (size_t)R->k * NX;
    if (R->xi >= 0) x[R->xi] += c;
    if (R->xv) {
        const double cs = c * R->xs;
        for (int i = 0; i < NX; ++i) x[i] += cs * R->xv[i * R->st];
    }
    if (R->ui >= 0) cu[(size_t)R->k * NU + R->ui] += c * R->us;
}

/* Y = H⁻¹ c (H the condensed Hessian) for the linear term c = (cx, cu) on the stages ≤ top (the
   others zero): the Riccati recursion's linear part with K_k and G_k = Lg Lgᵀ fixed (g = s + Bᵀp,
   k_k = +G⁻¹g: the sign of H⁻¹c, not of the minimiser −H⁻¹c; p ← q + Aᵀp + K_kᵀg), then the
   rollout from Δx_0 = 0 without defects.  Yx (n+1) x NX, Yu n x NU. */
static void hinv_solve(const ssmm_qp_layout *L, const double *cx, const double *cu, int top, const double *Sx,
                       const double *Su, const double *K, const double *Lg, double *Yx, double *Yu) {
    const int n = L->n, j0 = top < n ? top : n - 1;
    double p[NX], pn[NX], g[NU];
    if (top == n) memcpy(p, cx + (size_t)n * NX, sizeof p);
    else memset(p, 0, sizeof p);
    if (j0 + 1 < n) memset(Yu + (size_t)(j0 + 1) * NU, 0, sizeof(double) * (size_t)(n - 1 - j0) * NU);
    for (int j = j0; j >= 0; --j) {
        const double *A = Sx + (size_t)j * NX * NX, *B = Su + (size_t)j * NX * NU;
        const double *Kj = K + (size_t)j * NU * NX, *G = Lg + (size_t)j * NU * NU, *qx = cx + (size_t)j * NX;
        double *y = Yu + (size_t)j * NU;
        /* g = cu + Bᵀp, pn = Aᵀp: the NU (NX) sums side by side, not one after another */
        for (int u = 0; u < NU; ++u) g[u] = cu[(size_t)j * NU + u];
        for (int i = 0; i < NX; ++i)
            for (int u = 0; u < NU; ++u) g[u] += B[u * NX + i] * p[i];
        for (int u = 0; u < NU; ++u) {                     /* y = G⁻¹ g */
            double acc = g[u];
            for (int l = 0; l < u; ++l) acc -= G[u * NU + l] * y[l];
            y[u] = acc / G[u * NU + u];
        }
        for (int u = NU - 1; u >= 0; --u) {
            double acc = y[u];
            for (int l = u + 1; l < NU; ++l) acc -= G[l * NU + u] * y[l];
            y[u] = acc / G[u * NU + u];
        }
        if (j == 0) break;                                 /* p_0 is not needed: Δx_0 is given */
        memcpy(pn, qx, sizeof pn);
        for (int i = 0; i < NX; ++i)
            for (int a = 0; a < NX; ++a) pn[a] += A[a * NX + i] * p[i];
        for (int u = 0; u < NU; ++u)
            for (int a = 0; a < NX; ++a) pn[a] += Kj[u * NX + a] * g[u];
        memcpy(p, pn, sizeof p);
    }
    memset(Yx, 0, sizeof(double) * NX);
    for (int j = 0; j < n; ++j) {
        const double *A = Sx + (size_t)j * NX * NX, *B = Su + (size_t)j * NX * NU, *Kj = K + (size_t)j * NU * NX;
        const double *dx = Yx + (size_t)j * NX;
        double *du = Yu + (size_t)j * NU, *dn = Yx + (size_t)(j + 1) * NX;
        for (int a = 0; a < NX; ++a)
            for (int u = 0; u < NU; ++u) du[u] += Kj[u * NX + a] * dx[a];
        memset(dn, 0, sizeof(double) * NX);
        for (int a = 0; a < NX; ++a) {
            const double *Aa = A + a * NX, xa = dx[a];
            if (xa != 0.0)
                for (int i = 0; i < NX; ++i) dn[i] += Aa[i] * xa;
        }
        for (int u = 0; u < NU; ++u) {
            const double *Bu = B + u * NX, uu = du[u];
            for (int i = 0; i < NX; ++i) dn[i] += Bu[i] * uu;
        }
    }
}

/* C (lower, leading dimension ld, q x q, C Cᵀ = M) without row and column j: the rows below move
   up and the trailing block takes the removed column's part (L₃₃' L₃₃'ᵀ = L₃₃ L₃₃ᵀ + l lᵀ, the
   rank-one Cholesky update by plane rotations) */
static void chol_remove(double *C, int q, int ld, int j) {
    const int s = q - 1 - j;
    double x[s > 0 ? s : 1];
    for (int i = 0; i < s; ++i) x[i] = C[(size_t)(j + 1 + i) * ld + j];
    for (int i = j + 1; i < q; ++i) {
        double *dst = C + (size_t)(i - 1) * ld;
        const double *src = C + (size_t)i * ld;
        for (int c = 0; c < j; ++c) dst[c] = src[c];
        for (int c = j + 1; c <= i; ++c) dst[c - 1] = src[c];
    }
    for (int k = 0; k < s; ++k) {
        double *ckk = C + (size_t)(j + k) * ld + j + k;
        const double r = hypot(*ckk, x[k]), c = r / *ckk, sn = x[k] / *ckk;
        *ckk = r;
        for (int i = k + 1; i < s; ++i) {
            double *cik = C + (size_t)(j + i) * ld + j + k;
            *cik = (*cik + sn * x[i]) / c;
            x[i] = c * x[i] - sn * *cik;
        }
    }
}

#define AS_PRIMAL_TOL 1e-9     /* a row violated by more than this is added */
#define AS_ZERO_TOL 1e-12      /* relative to n_pᵀH⁻¹n_p: a new row in the span of the active ones */

/* The QP's solution (the condensed QP of ssmm_mpc_condense with Δx_0 = dx0, the same minimiser) by
   the dual active-set method of Goldfarb & Idnani (1983) in its range-space form: from the
   unconstrained minimiser (the Riccati step, ssmm_mpc_rollout), the most violated row p is added;
   with W the active rows (normals n_j = ±a_j, multipliers λ_j ≥ 0), M_W = N_Wᵀ H⁻¹ N_W = C Cᵀ,
   v = N_Wᵀ H⁻¹ n_p, r = M_W⁻¹ v, the primal direction dz = H⁻¹ (n_p − N_W r), its curvature
   δ = n_pᵀ dz = n_pᵀH⁻¹n_p − vᵀr; the step t = min(full step: violation / δ, the first
   λ_j − t r_j to reach 0); z += t dz, λ_W −= t r, λ_p += t; a row whose λ reaches 0 leaves W
   (C downdated), the full step adds p (C grows by a row, [vᵀC⁻ᵀ, √δ]).  Every H⁻¹c is one
   Riccati solve (hinv_solve) on the factorisation of ssmm_mpc_riccati (K, Lg): no dense H; dz
   from the stored H⁻¹n_j of W.  When every row holds within
   AS_PRIMAL_TOL, (dX, dU) is the solution.  info[0]: rows added, info[1]: |W| at the end.
   Returns 0; 1 when the QP is infeasible (a violated row in the span of W with every r_j ≤ 0);
   2 at max_iter; −1 when out of memory. */
int ssmm_mpc_activeset(const ssmm_qp_layout *L, const double *X, const double *U, const double *dx0,
                       const double *Sx, const double *Su, const double *xn, const double *fn,
                       const double *dfn, const double *K, const double *kff, const double *Lg,
                       int max_iter, double *dX, double *dU, int *info) {
    info[0] = info[1] = 0;
    if (ssmm_mpc_rollout(L, X, U, dx0, Sx, Su, xn, fn, dfn, K, kff, dX, dU) == 1) return 0;
    const int n = L->n, nU = n * NU, nxs = (n + 1) * NX, nzs = nxs + nU;
    const int mmax = nU + n * L->nb + (n + 1) * NW + 2 * n * NW, qmax = nU;
    qp_row *R = malloc(sizeof(qp_row) * (size_t)mmax);
    int *W = malloc(sizeof(int) * ((size_t)qmax + mmax));
    double *buf = malloc(sizeof(double) * ((size_t)qmax * nzs + (size_t)qmax * qmax + 5 * (size_t)qmax + 4 * (size_t)nzs
                                          + 2 * (size_t)(n + 1) * NW));
    if (!R || !W || !buf) {
        free(R); free(W); free(buf);
        return -1;
    }
    int *act = W + qmax;
    double *Y = buf, *C = Y + (size_t)qmax * nzs, *lam = C + (size_t)qmax * qmax;
    double *sg = lam + qmax, *v = sg + qmax, *l = v + qmax, *rr = l + qmax, *Yp = rr + qmax, *dz = Yp + nzs;
    double *cx = dz + nzs, *cu = cx + nxs;                 /* a linear term (nzs) */
    double *FL = cx + nzs, *FLp = FL + (size_t)(n + 1) * NW;   /* stage_loads of z and of Yp */
    const int m = qp_rows(L, X, U, fn, dfn, R);
    memset(act, 0, sizeof(int) * (size_t)m);
    int q = 0, status = 2, it;
    for (it = 0; it < max_iter; ++it) {
        int p = -1;
        double worst = AS_PRIMAL_TOL, sp = 0.0;
        stage_loads(n, dfn, dX, FL);
        for (int i = 0; i < m; ++i) {                      /* the most violated row */
            if (act[i]) continue;
            const double a = row_dot(R + i, dX, dU, FL);
            if (R[i].lo > -1e29 && R[i].lo - a > worst) worst = R[i].lo - a, p = i, sp = 1.0;
            if (R[i].hi < 1e29 && a - R[i].hi > worst) worst = a - R[i].hi, p = i, sp = -1.0;
        }
        if (p < 0) {
            status = 0;
            break;
        }
        const qp_row *Rp = R + p;
        memset(cx, 0, sizeof(double) * nzs);
        row_add(Rp, 1.0, cx, cu);
        hinv_solve(L, cx, cu, Rp->k, Sx, Su, K, Lg, Yp, Yp + nxs);
        stage_loads(n, dfn, Yp, FLp);
        const double mpp = row_dot(Rp, Yp, Yp + nxs, FLp);
        double lp = 0.0;
        for (;;) {
            for (int j = 0; j < q; ++j) v[j] = sg[j] * sp * row_dot(R + W[j], Yp, Yp + nxs, FLp);
            for (int j = 0; j < q; ++j) {                  /* l = C⁻¹ v, r = C⁻ᵀ l */
                double acc = v[j];
                for (int i = 0; i < j; ++i) acc -= C[(size_t)j * qmax + i] * l[i];
                l[j] = acc / C[(size_t)j * qmax + j];
            }
            double ll = 0.0;
            for (int j = 0; j < q; ++j) ll += l[j] * l[j];
            for (int j = q - 1; j >= 0; --j) {
                double acc = l[j];
                for (int i = j + 1; i < q; ++i) acc -= C[(size_t)i * qmax + j] * rr[i];
                rr[j] = acc / C[(size_t)j * qmax + j];
            }
            const double delta = mpp - ll;
            double t1 = HUGE_VAL;
            int jm = -1;
            for (int j = 0; j < q; ++j)
                if (rr[j] > 0.0 && lam[j] / rr[j] < t1) t1 = lam[j] / rr[j], jm = j;
            stage_loads(n, dfn, dX, FL);
            const double a = row_dot(Rp, dX, dU, FL), viol = sp > 0 ? Rp->lo - a : a - Rp->hi;
            const int dependent = !(delta > AS_ZERO_TOL * mpp);
            if (dependent && jm < 0) {
                status = 1;
                goto done;
            }
            const double t2 = dependent ? HUGE_VAL : viol / delta, t = t1 < t2 ? t1 : t2;
            if (!dependent) {                              /* z += t dz */
                for (int i = 0; i < nzs; ++i) dz[i] = sp * Yp[i];
                for (int j = 0; j < q; ++j) {
                    const double c = -sg[j] * rr[j];
                    const double *Yj = Y + (size_t)j * nzs;
                    for (int i = 0; i < nzs; ++i) dz[i] += c * Yj[i];
                }
                for (int i = 0; i < nxs; ++i) dX[i] += t * dz[i];
                for (int i = 0; i < nU; ++i) dU[i] += t * dz[nxs + i];
            }
            for (int j = 0; j < q; ++j) lam[j] -= t * rr[j];
            lp += t;
            if (t2 <= t1) {                                /* p joins W */
                if (q == qmax) goto done;
                for (int j = 0; j < q; ++j) C[(size_t)q * qmax + j] = l[j];
                C[(size_t)q * qmax + q] = sqrt(delta);
                memcpy(Y + (size_t)q * nzs, Yp, sizeof(double) * nzs);
                W[q] = p, sg[q] = sp, lam[q] = lp, act[p] = 1;
                ++q;
                break;
            }
            /* W[jm] leaves: the rows after it move up, C downdated */
            act[W[jm]] = 0;
            chol_remove(C, q, qmax, jm);
            for (int j = jm + 1; j < q; ++j) W[j - 1] = W[j], sg[j - 1] = sg[j], lam[j - 1] = lam[j];
            memmove(Y + (size_t)jm * nzs, Y + (size_t)(jm + 1) * nzs, sizeof(double) * (size_t)(q - 1 - jm) * nzs);
            --q;
        }
    }
done:
    info[0] = it, info[1] = q;
    free(R); free(W); free(buf);
    return status;
}
"""
