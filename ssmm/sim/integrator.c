/* Fixed-step hot loop of the ssmm simulator (ssmm/sim/integrate.py).
 *
 * Not compiled on its own: integrate.py writes a small wrapper translation unit
 * that #includes the generated model header, defines the model macros below
 * and then #includes this file; its object and one object per generated function
 * the loop calls are linked into one shared library (no call crosses ctypes
 * inside the loop).
 *
 *   SSMM_NQ, SSMM_NV, SSMM_NB, SSMM_NC      sizes (generated header)
 *   SSMM_STATE_DERIVATIVE(P, ...)            ssmm_<model>_state_derivative
 *   SSMM_CONFIGURATION_RATE(P, ...)          ssmm_<model>_configuration_rate
 *   SSMM_CONTACT_GAPS(P, ...)                ssmm_<model>_contact_gaps
 *   SSMM_FORWARD_DYNAMICS, SSMM_INVERSE_DYNAMICS, SSMM_MASS_MATRIX (P, ...)
 * each called with the run-time parameters P first and then the generated
 * function's own arguments (the wrapper puts P where the function takes it).
 *
 * State x = [q (NQ), v (NV), u (2 NC)].  Inputs held over the call: tau (NV-6),
 * fext (6 NB), gravity (3), ground (7); optional per-DOF damping c (NV):
 * generalized force -c_i v_i re-evaluated every step (used to settle a
 * scenario into equilibrium; NULL for none).
 *
 * Methods
 *   0  semi-implicit (symplectic) Euler: v += dt vdot(x); q += dt qdot(q, v_new);
 *      sticking tangential states (lam = 0) u += dt v_t(q, v_new) (contact-point
 *      velocities at the new v: one contact_gaps call); slipping ones by the slip
 *      step (slip_step below: the relaxation solved over the step with the sliding
 *      direction following the point's motion v_t(q, v_new)); free ones (out of
 *      contact) by the exact exponential step u += udot (1 - exp(-lam dt)) / lam.
 *      One right-hand side and one contact_gaps per step.
 *   2  as 0 but sticking u += dt udot and slipping u with v_t at the old v:
 *      explicit Euler for the tangential spring; kept for comparison (unstable
 *      beyond ~5e-5 s).
 *   4  as 0 but slipping u by the exponential step with the start's udot (the
 *      sliding direction held over the step: the step before slip_step, wrong
 *      where D/K << dt); kept for comparison (bench/bench_slip.py).
 *   5  as 0 with slipping u by slip_step_resolved (the same relaxation integrated
 *      by RK4 in sub-steps of at most D/K): the reference slip_step is checked
 *      against (bench/bench_slip.py, tests/test_sim_slip.py); slow where D/K << dt.
 *   1  classical RK4 on q and v; the stage values and the update of sticking or free
 *      u use the exponential step with each stage's lam (exact RK4 while sticking);
 *      the points slipping in contact at the start take slip_step over each stage
 *      and the step (rk4_step).  Four right-hand sides per step.
 *   3  linearly implicit Euler in the contact forces (the "implicit" step): as 0,
 *      but v_{n+1} solves (H - h dF/dv - h^2 dF/dq) (v_{n+1} - v_n) = h H vdot_n
 *      + h^2 (dF/dq) v_n, with F the generalized contact force linearized at the
 *      step's start: per point in contact, J^T (df/dpdot J + h df/dp J + h df/du J_t)
 *      (sticking u moves with h v_t(v_{n+1}); J = d pdot/dv, J_t = d v_t/dv, the
 *      contact law's Jacobians: all generated).  The stiff normal and tangential
 *      springs and dampers are then stable at steps 0 cannot take (MuJoCo's
 *      implicitfast makes the same trade), and so is the settling damping c;
 *      everything else is as in 0.
 * All normalise the quaternion after the step.
 *
 * Return value: number of steps completed.  info (4) [0] = status (0 ok, 1 not
 * finite, 2 penetration beyond max_penetration), [1] = index of the offending
 * state entry or contact point, [2] = its value, [3] = global step index
 * (ssmm_sim_run).
 * params: the model's run-time parameters ([parameters] runtime; the generated
 * functions' `params` input), passed through to every model call; NULL: the
 * baked-in values (and ignored by a model without run-time parameters).  Every
 * model macro takes it first: SSMM_STATE_DERIVATIVE(params, x, tau, ...).
 * fn_out (NB) and imu_out (3) receive the normal forces and IMU specific force
 * of the first right-hand side evaluation (at the state passed in).
 * stats (may be NULL) accumulates per step: [0] steps, [1 + b] steps with no
 * normal force on body b, [1 + NB + i] sum of imu_i, [4 + NB + i] sum of imu_i^2,
 * [7 + NB + b] sum of fn_b.
 */
#include <math.h>
#include <string.h>
#include <time.h>

#ifndef SSMM_NZ
#define SSMM_NZ 0   /* states of active effects (e.g. drive_lag), after u: explicit Euler */
#endif
#define SSMM_NX (SSMM_NQ + SSMM_NV + 2 * SSMM_NC + SSMM_NZ)
#define SSMM_IZ (SSMM_NQ + SSMM_NV + 2 * SSMM_NC)
#define SSMM_NTAU (SSMM_NV - 6)
#define SSMM_NFEXT (6 * SSMM_NB)
#define SSMM_NSTATS (7 + 2 * SSMM_NB)

int ssmm_sim_sizes(int *out)
{
    out[0] = SSMM_NQ; out[1] = SSMM_NV; out[2] = SSMM_NB; out[3] = SSMM_NC; out[4] = SSMM_NX;
    out[5] = SSMM_NSTATS;
#ifdef SSMM_NO_IMPLICIT
    out[6] = 0;                 /* built without the implicit step */
#else
    out[6] = 1;
#endif
    return 0;
}

static void rhs(const double *x, const double *tau, const double *fext, const double *gravity,
                const double *ground, const double *damping, double *xdot, double *fn, double *imu,
                double *lam, const double *P)
{
    if (damping) {
        double t[SSMM_NTAU], f[SSMM_NFEXT];
        const double *v = x + SSMM_NQ;
        memcpy(f, fext, sizeof f);
        for (int i = 0; i < 6; ++i) f[i] -= damping[i] * v[i];
        for (int j = 0; j < SSMM_NTAU; ++j) t[j] = tau[j] - damping[6 + j] * v[6 + j];
        SSMM_STATE_DERIVATIVE(P, x, t, f, gravity, ground, xdot, fn, imu, lam);
    } else {
        SSMM_STATE_DERIVATIVE(P, x, tau, fext, gravity, ground, xdot, fn, imu, lam);
    }
}

/* (1 - exp(-l h)) / l, and h for l = 0 */
static double phi(double l, double h)
{
    return l > 0 ? -expm1(-l * h) / l : h;
}

/* ---- the slip step: one sliding contact point's tangential state over a step
 *
 * The contact law (derive/contact.py contact_law) with w = K u + D v_t and the sliding
 * limit c = mu f_n / sqrt(delta): sticking (|w| <= c) u' = v_t; slipping u' = (c w/|w| - K u) / D.
 * In a = w / K = u + v_t / lam (lam = K / D) and rho = c / K (the spring deflection that
 * carries the sliding force mu f_n) the two branches are one law,
 *
 *     a' = v - lam (|a| - rho)+ a / |a|                                          (S)
 *
 * with v = v_t held over the step (the tangential velocity at the step's new v, as the
 * sticking update uses) and rho held (the normal force is explicit): a moves with the point
 * inside the disc |a| <= rho (sticking) and outside it relaxes onto the disc at the rate lam
 * while its direction turns toward v.  Polar coordinates about v (a = r e, theta the angle
 * from v to e, V = |v|):
 *
 *     r' = V cos(theta) - lam (r - rho),      r theta' = -V sin(theta),
 *
 * radially an exponential relaxation toward r_eq = rho + V cos(theta) / lam, angularly
 * (r held) tan(theta/2) = tan(theta0/2) exp(-V t / r): the direction turns toward the motion
 * over a sliding distance of order r (~ mu delta), whatever lam.  The step solves (S)
 * piecewise: inside the disc exactly (a + v t, up to the time it reaches the boundary);
 * outside in chunks over which r and theta are each advanced by their exact solution with
 * the other held at its chunk value (r at its time average over the chunk, theta at the
 * chunk's middle, one correction; a chunk ends where r reaches rho moving inward); a chunk
 * turns a by at most SLIP_TURN rad (length V h_c / r <= SLIP_TURN), lengthened by lam r / V
 * when the spring dominates the damper (r' then barely depends on theta: where D/K << dt);
 * at most SLIP_MAX_CHUNKS pieces, the last one to the step's end.
 * The exponential step of u with the start's udot (method 4) instead holds the direction
 * w / |w| of the start: over a step it turns by D V sin(theta) / c instead of V h sin(theta) / r,
 * (D/K) / h of the turn (wrong by orders of magnitude where D/K << h: the paper's D).
 * Against (S) solved by RK4 in sub-steps of D/K (slip_step_resolved) and by scipy's Radau:
 * tests/test_sim_slip.py.
 * u, udot: the point's tangential state and its rate from the right-hand side at the step's
 * start (slipping: u + udot / lam = -f_t / (K sqrt(delta)), so |u + udot / lam| = rho);
 * v: the tangential velocity held over the step.
 */
#define SLIP_TURN 0.1
#define SLIP_MAX_CHUNKS 32

static void slip_step(double *u, const double *udot, double lam, const double *v, double h)
{
    const double rho = hypot(u[0] + udot[0] / lam, u[1] + udot[1] / lam);
    const double V = hypot(v[0], v[1]);
    double a[2] = {u[0] + v[0] / lam, u[1] + v[1] / lam};
    double t = 0;
    int entering = 0;                           /* the last chunk ended on the disc moving in */
    for (int it = 0; it < SLIP_MAX_CHUNKS && t < h; ++it) {
        const double rem = h - t, r = hypot(a[0], a[1]), av = a[0] * v[0] + a[1] * v[1];
        const int on = fabs(r - rho) <= 1e-12 * rho;
        if (!(r > rho && !on) && !(on && av > 0 && !entering)) {       /* inside: sticking */
            double disc, tau;
            entering = 0;
            if (!(V > 0)) break;
            disc = av * av + V * V * (rho * rho - r * r);
            tau = (-av + sqrt(disc > 0 ? disc : 0)) / (V * V);    /* |a + v tau| = rho */
            if (tau >= rem || it == SLIP_MAX_CHUNKS - 1) {
                a[0] += v[0] * rem; a[1] += v[1] * rem;
                break;
            }
            a[0] += v[0] * tau; a[1] += v[1] * tau;
            {
                double n = hypot(a[0], a[1]);
                if (n > 0) { a[0] *= rho / n; a[1] *= rho / n; }
            }
            t += tau;
            continue;
        }
        {
            const double e0 = a[0] / r, e1 = a[1] / r;
            double hc = rem, hk = rem, x, r1, c1 = 1, s1 = 0;
            int ent = 0;
            if (!(V > 0)) {                             /* not moving: radial relaxation only */
                r1 = rho + (r - rho) * exp(-lam * hc);
                a[0] = r1 * e0; a[1] = r1 * e1;
                break;
            }
            {
                const double vx = v[0] / V, vy = v[1] / V;
                const double c = vx * e0 + vy * e1, s = vx * e1 - vy * e0;  /* e = rot(theta) v/V */
                const double tan0 = 1 + c > 1e-300 ? s / (1 + c) : 0;      /* opposite v: stays */
                double cm = c, req = rho;
                if (it < SLIP_MAX_CHUNKS - 1) {
                    double grow = lam * r / V;
                    hc = SLIP_TURN * r / V * (grow > 1 ? grow : 1);
                    if (hc > rem) hc = rem;
                }
                for (int pass = 0; pass < 2; ++pass) {      /* theta at the chunk's middle */
                    double rbar, t1;
                    req = rho + V * cm / lam;
                    hk = hc; ent = 0;
                    if (req < rho && r > req) {                  /* moving inward: r reaches rho */
                        double ts = log((r - req) / (rho - req)) / lam;
                        if (ts < hk) { hk = ts > 0 ? ts : 0; ent = 1; }
                    }
                    x = lam * hk;
                    rbar = req + (r - req) * (x > 0 ? -expm1(-x) / x : 1.0);
                    t1 = tan0 * exp(-V * hk / (rbar > 0 ? rbar : r));
                    c1 = (1 - t1 * t1) / (1 + t1 * t1);
                    s1 = 2 * t1 / (1 + t1 * t1);
                    if (1 + c <= 1e-300) { c1 = c; s1 = s; }
                    {
                        double mx = c + c1, my = s + s1, mn = hypot(mx, my);
                        cm = mn > 0 ? mx / mn : c;
                    }
                }
                r1 = ent ? rho : req + (r - req) * exp(-x);
                a[0] = r1 * (c1 * vx - s1 * vy);
                a[1] = r1 * (s1 * vx + c1 * vy);
                t += hk;
                entering = ent;
            }
        }
    }
    u[0] = a[0] - v[0] / lam;
    u[1] = a[1] - v[1] / lam;
}

/* (S) of slip_step for a = u + v / lam: a' */
static void slip_rate(const double *a, const double *v, double lam, double rho, double *out)
{
    double r = hypot(a[0], a[1]), k = r > rho ? lam * (r - rho) / r : 0;
    out[0] = v[0] - k * a[0];
    out[1] = v[1] - k * a[1];
}

/* the reference for slip_step: (S) integrated by classical RK4 in sub-steps of at most
 * 1 / lam (= D/K; RK4 is stable to 2.78 / lam and keeps the relaxation's equilibrium exactly) */
static void slip_step_resolved(double *u, const double *udot, double lam, const double *v, double h)
{
    const double rho = hypot(u[0] + udot[0] / lam, u[1] + udot[1] / lam);
    double a[2] = {u[0] + v[0] / lam, u[1] + v[1] / lam};
    double n = ceil(lam * h);
    long m = n > 1 ? (long)n : 1;
    double hs = h / (double)m;
    for (long i = 0; i < m; ++i) {
        double k1[2], k2[2], k3[2], k4[2], s[2];
        slip_rate(a, v, lam, rho, k1);
        s[0] = a[0] + 0.5 * hs * k1[0]; s[1] = a[1] + 0.5 * hs * k1[1];
        slip_rate(s, v, lam, rho, k2);
        s[0] = a[0] + 0.5 * hs * k2[0]; s[1] = a[1] + 0.5 * hs * k2[1];
        slip_rate(s, v, lam, rho, k3);
        s[0] = a[0] + hs * k3[0]; s[1] = a[1] + hs * k3[1];
        slip_rate(s, v, lam, rho, k4);
        a[0] += hs / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]);
        a[1] += hs / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]);
    }
    u[0] = a[0] - v[0] / lam;
    u[1] = a[1] - v[1] / lam;
}

/* slip_step (or, for checking, its reference or the held-direction step) on one point:
 * u, udot, lam as in slip_step; for tests/test_sim_slip.py (mode 0 slip_step, 1 resolved,
 * 2 the exponential step with udot held) */
int ssmm_sim_slip_step(double *u, const double *udot, double lam, const double *v, double h, int mode)
{
    if (mode == 1) slip_step_resolved(u, udot, lam, v, h);
    else if (mode == 2) {
        double k = phi(lam, h);
        u[0] += k * udot[0];
        u[1] += k * udot[1];
    } else slip_step(u, udot, lam, v, h);
    return 0;
}

static void normalise_quaternion(double *q)
{
    double n = sqrt(q[3] * q[3] + q[4] * q[4] + q[5] * q[5] + q[6] * q[6]);
    for (int i = 3; i < 7; ++i) q[i] /= n;
}

/* deepest penetration (vertical) of any contact point; its index in *which */
double ssmm_sim_max_penetration(const double *x, const double *ground, int *which, const double *P)
{
    double depth[SSMM_NC], vt[2 * SSMM_NC];       /* the ground geometry: generated (derive/contact.py) */
    double worst = -INFINITY;
    SSMM_CONTACT_GAPS(P, x, x + SSMM_NQ, ground, depth, vt);
    *which = -1;
    for (int k = 0; k < SSMM_NC; ++k) {
        double d = depth[k];
        if (d > worst) { worst = d; *which = k; }
    }
    return worst;
}

static void accumulate(double *stats, const double *fn, const double *imu)
{
    if (!stats) return;
    stats[0] += 1;
    for (int b = 0; b < SSMM_NB; ++b) {
        if (!(fn[b] > 0)) stats[1 + b] += 1;
        stats[7 + SSMM_NB + b] += fn[b];
    }
    for (int i = 0; i < 3; ++i) {
        stats[1 + SSMM_NB + i] += imu[i];
        stats[4 + SSMM_NB + i] += imu[i] * imu[i];
    }
}

static int check_finite(const double *x, double *info)
{
    for (int i = 0; i < SSMM_NX; ++i)
        if (!isfinite(x[i])) { info[0] = 1; info[1] = i; info[2] = x[i]; return 0; }
    return 1;
}

/* depths and tangential velocities (t1, t2 components, 2 NC) of every contact point at
 * (q, v), in the ground frame at the point: the rate of u while sticking (generated) */
static void tangential_velocities(const double *q, const double *v, const double *g, double *depth,
                                  double *vt, const double *P)
{
    SSMM_CONTACT_GAPS(P, q, v, g, depth, vt);
}

enum { SLIP_STEP = 0, SLIP_RESOLVED = 1, SLIP_HELD = 2 };

/* the end of an Euler-type step, v already at v_{n+1}: q with the new v, the tangential
 * states (free: the exponential step; slipping in contact, depth > 0: slip_step with v_t
 * held, or as `slip` says; sticking: u += dt v_t(v_{n+1}) when symplectic, else dt udot),
 * the effect states (explicit), the quaternion normalised.  vt and depth: the points'
 * tangential velocities and depths (contact_gaps), NULL when no point sticks or slips
 * (or slip == SLIP_HELD and none sticks) */
static void finish_step(double *x, double dt, const double *xdot, const double *lam, const double *vt,
                        const double *depth, int symplectic, int slip, const double *P)
{
    double qdot[SSMM_NQ];
    double *q = x, *v = x + SSMM_NQ, *u = x + SSMM_NQ + SSMM_NV;
    const double *udot = xdot + SSMM_NQ + SSMM_NV;
    SSMM_CONFIGURATION_RATE(P, q, v, qdot);
    for (int i = 0; i < SSMM_NQ; ++i) q[i] += dt * qdot[i];
    for (int k = 0; k < SSMM_NC; ++k) {
        if (lam[k] > 0 && slip != SLIP_HELD && depth[k] > 0) {      /* slipping */
            if (slip == SLIP_RESOLVED) slip_step_resolved(u + 2 * k, udot + 2 * k, lam[k], vt + 2 * k, dt);
            else slip_step(u + 2 * k, udot + 2 * k, lam[k], vt + 2 * k, dt);
        } else if (lam[k] > 0) {                                     /* free (or held) */
            double h = phi(lam[k], dt);
            u[2 * k] += h * udot[2 * k];
            u[2 * k + 1] += h * udot[2 * k + 1];
        } else if (symplectic) {
            u[2 * k] += dt * vt[2 * k];
            u[2 * k + 1] += dt * vt[2 * k + 1];
        } else {
            u[2 * k] += dt * udot[2 * k];
            u[2 * k + 1] += dt * udot[2 * k + 1];
        }
    }
    for (int i = SSMM_IZ; i < SSMM_NX; ++i) x[i] += dt * xdot[i];
    normalise_quaternion(q);
}

/* method 0 (symplectic = 1): v first, then q and the sticking u with the new v
 * (u is a position-like state: updating it with the old v would make the
 * tangential spring an explicit-Euler oscillator, unstable without damping);
 * method 2 (symplectic = 0): sticking u with the old v (one evaluation fewer). */
static void euler_step(double *x, double dt, const double *tau, const double *fext,
                       const double *gravity, const double *ground, const double *damping,
                       double *fn, double *imu, int symplectic, int slip, const double *P)
{
    double xdot[SSMM_NX], lam[SSMM_NC], vt[2 * SSMM_NC], depth[SSMM_NC];
    double *q = x, *v = x + SSMM_NQ;
    rhs(x, tau, fext, gravity, ground, damping, xdot, fn, imu, lam, P);
    int sticking = 0, sliding = 0;
    for (int k = 0; k < SSMM_NC; ++k) {
        sticking |= !(lam[k] > 0);
        sliding |= lam[k] > 0;
    }
    sliding &= slip != SLIP_HELD;
    /* explicit: the slip step with the old v */
    if (!symplectic && sliding) tangential_velocities(q, v, ground, depth, vt, P);
    for (int i = 0; i < SSMM_NV; ++i) v[i] += dt * xdot[SSMM_NQ + i];
    if (symplectic && (sticking || sliding)) tangential_velocities(q, v, ground, depth, vt, P);
    finish_step(x, dt, xdot, lam, vt, depth, symplectic, slip, P);
}

#ifndef SSMM_NO_IMPLICIT   /* the implicit step (method 3) and what only it uses */
/* dense (row-major, nrows x ncols, zeroed first) from CSC structural non-zeros */
static void csc_dense(const int *colptr, const int *rowind, const double *nz, int nrows, int ncols,
                      double *out)
{
    memset(out, 0, sizeof(double) * nrows * ncols);
    for (int c = 0; c < ncols; ++c)
        for (int k = colptr[c]; k < colptr[c + 1]; ++k) out[rowind[k] * ncols + c] = nz[k];
}

/* solve A x = b in place (A: n x n row-major, destroyed; b -> x), partial pivoting;
 * returns 0 when A is singular */
static int solve_dense(double *A, double *b, int n)
{
    for (int k = 0; k < n; ++k) {
        int piv = k;
        for (int i = k + 1; i < n; ++i) if (fabs(A[i * n + k]) > fabs(A[piv * n + k])) piv = i;
        if (!(fabs(A[piv * n + k]) > 0)) return 0;
        if (piv != k) {
            for (int j = 0; j < n; ++j) { double t = A[k * n + j]; A[k * n + j] = A[piv * n + j]; A[piv * n + j] = t; }
            double t = b[k]; b[k] = b[piv]; b[piv] = t;
        }
        for (int i = k + 1; i < n; ++i) {
            double m = A[i * n + k] / A[k * n + k];
            if (m == 0) continue;
            for (int j = k; j < n; ++j) A[i * n + j] -= m * A[k * n + j];
            b[i] -= m * b[k];
        }
    }
    for (int k = n - 1; k >= 0; --k) {
        double acc = b[k];
        for (int j = k + 1; j < n; ++j) acc -= A[k * n + j] * b[j];
        b[k] = acc / A[k * n + k];
    }
    return 1;
}

static const int JK_colptr[] = SSMM_JK_COLPTR, JK_rowind[] = SSMM_JK_ROWIND;
static const int JT_colptr[] = SSMM_JT_COLPTR, JT_rowind[] = SSMM_JT_ROWIND;
static const int FP_colptr[] = SSMM_FP_COLPTR, FP_rowind[] = SSMM_FP_ROWIND;
static const int FD_colptr[] = SSMM_FD_COLPTR, FD_rowind[] = SSMM_FD_ROWIND;
static const int FU_colptr[] = SSMM_FU_COLPTR, FU_rowind[] = SSMM_FU_ROWIND;

/* method 3 (see the header comment): the velocity update implicit in the contact forces */
static void implicit_step(double *x, double dt, const double *tau, const double *fext,
                          const double *gravity, const double *ground, const double *damping,
                          double *fn, double *imu, const double *P)
{
    enum { NV = SSMM_NV, NC = SSMM_NC };
    double xdot[SSMM_NX], lam[NC], vt[2 * NC];
    double *q = x, *v = x + SSMM_NQ, *u = x + SSMM_NQ + NV;
    double J[3 * NC * NV], Jt[2 * NC * NV];
    double A[NV * NV], b[NV], p[3 * NC], pd[3 * NC], depth[NC], vt0[2 * NC];
    double jk[SSMM_JK_NNZ], jt[SSMM_JT_NNZ], fpz[SSMM_FP_NNZ], fdz[SSMM_FD_NNZ], fuz[SSMM_FU_NNZ];
    double Fp[9], Fd[9], Fu[6];
    rhs(x, tau, fext, gravity, ground, damping, xdot, fn, imu, lam, P);
    SSMM_MASS_MATRIX(P, q, A);
    for (int i = 0; i < NV; ++i) {                          /* b = h H vdot */
        double acc = 0;
        for (int j = 0; j < NV; ++j) acc += A[i * NV + j] * xdot[SSMM_NQ + j];
        b[i] = dt * acc;
    }
    /* positions, velocities, depths, tangential velocities and d pdot/dv, d vt/dv: one call */
    SSMM_CONTACT_LINEARIZATION(P, q, v, ground, p, pd, depth, vt0, jk, jt);
    int moving = 0;                         /* a point sticks or slips: v_t needed */
    for (int k = 0; k < NC; ++k) moving |= !(lam[k] > 0) || depth[k] > 0;
    csc_dense(JK_colptr, JK_rowind, jk, 3 * NC, NV, J);
    csc_dense(JT_colptr, JT_rowind, jt, 2 * NC, NV, Jt);
    for (int k = 0; k < NC; ++k) {
        if (!(depth[k] > 0)) continue;                      /* no force, no Jacobian */
        const double *Jk = J + 3 * k * NV, *Jtk = Jt + 2 * k * NV;
        int stick = !(lam[k] > 0), cols[NV], n = 0;
        double G[3 * NV], c[3];
        for (int j = 0; j < NV; ++j)            /* the point moves with these velocities only */
            if (Jk[j] != 0 || Jk[NV + j] != 0 || Jk[2 * NV + j] != 0
                || (stick && (Jtk[j] != 0 || Jtk[NV + j] != 0))) cols[n++] = j;
        SSMM_CONTACT_FORCE_JACOBIAN(P, p + 3 * k, pd + 3 * k, u + 2 * k, ground, fpz, fdz, fuz);
        csc_dense(FP_colptr, FP_rowind, fpz, 3, 3, Fp);
        csc_dense(FD_colptr, FD_rowind, fdz, 3, 3, Fd);
        csc_dense(FU_colptr, FU_rowind, fuz, 3, 2, Fu);
        for (int r = 0; r < 3; ++r) {
            /* G = (df/dpdot + h df/dp) J + h df/du J_t;  c = h^2 (df/dp pdot + df/du v_t) */
            for (int a = 0; a < n; ++a) {
                int j = cols[a];
                double g = 0;
                for (int m = 0; m < 3; ++m) g += (Fd[3 * r + m] + dt * Fp[3 * r + m]) * Jk[m * NV + j];
                if (stick) g += dt * (Fu[2 * r] * Jtk[j] + Fu[2 * r + 1] * Jtk[NV + j]);
                G[r * NV + a] = g;
            }
            c[r] = 0;
            for (int m = 0; m < 3; ++m) c[r] += Fp[3 * r + m] * pd[3 * k + m];
            if (stick) c[r] += Fu[2 * r] * vt0[2 * k] + Fu[2 * r + 1] * vt0[2 * k + 1];
            c[r] *= dt * dt;
        }
        for (int a = 0; a < n; ++a) {                 /* A -= h J^T G,  b += J^T c */
            int i = cols[a];
            for (int e = 0; e < n; ++e) {
                double acc = 0;
                for (int r = 0; r < 3; ++r) acc += Jk[r * NV + i] * G[r * NV + e];
                A[i * NV + cols[e]] -= dt * acc;
            }
            for (int r = 0; r < 3; ++r) b[i] += Jk[r * NV + i] * c[r];
        }
    }
    if (damping)                            /* the settling damping -c v, implicit too */
        for (int i = 0; i < NV; ++i) A[i * NV + i] += dt * damping[i];
    if (!solve_dense(A, b, NV))                               /* cannot happen for H > 0; */
        for (int i = 0; i < NV; ++i) b[i] = dt * xdot[SSMM_NQ + i];   /* explicit then */
    for (int i = 0; i < NV; ++i) v[i] += b[i];
    if (moving)                             /* v_t(q_n, v_{n+1}) = J_t v_{n+1} (linear in v) */
        for (int r = 0; r < 2 * NC; ++r) {
            double acc = 0;
            for (int j = 0; j < NV; ++j) acc += Jt[r * NV + j] * v[j];
            vt[r] = acc;
        }
    finish_step(x, dt, xdot, lam, vt, depth, 1, SLIP_STEP, P);
}

#endif

/* method 1: classical RK4 on q, v and the sticking or free tangential states (their stage
 * values and update by the exponential step with each stage's lam); the points that slip in
 * contact at the step's start by slip_step from u_n with the start's udot and lam, over a
 * stage with the tangential velocity at the stage's v and over the step with v_t at the RK4
 * mean velocity sum_s b_s v_s (all at q_n: contact_gaps is linear in v) */
static void rk4_step(double *x, double dt, const double *tau, const double *fext,
                     const double *gravity, const double *ground, const double *damping,
                     double *fn, double *imu, const double *P)
{
    static const double a[4] = {0.0, 0.5, 0.5, 1.0}, b[4] = {1.0 / 6, 1.0 / 3, 1.0 / 3, 1.0 / 6};
    double xs[SSMM_NX], k[SSMM_NX], lam[SSMM_NC], acc[SSMM_NX], fns[SSMM_NB], imus[3];
    double lam0[SSMM_NC], udot0[2 * SSMM_NC], depth[SSMM_NC], vt[2 * SSMM_NC], vbar[SSMM_NV];
    int slipping[SSMM_NC], any = 0;
    const double *u0 = x + SSMM_NQ + SSMM_NV;
    memset(acc, 0, sizeof acc);
    memset(vbar, 0, sizeof vbar);
    memcpy(xs, x, sizeof xs);
    for (int s = 0; s < 4; ++s) {
        if (s > 0) {                              /* stage value from the previous slope */
            for (int i = 0; i < SSMM_NQ + SSMM_NV; ++i) xs[i] = x[i] + a[s] * dt * k[i];
            for (int i = SSMM_IZ; i < SSMM_NX; ++i) xs[i] = x[i] + a[s] * dt * k[i];
            if (any) tangential_velocities(x, xs + SSMM_NQ, ground, depth, vt, P);
            for (int p = 0; p < SSMM_NC; ++p) {
                int i = SSMM_NQ + SSMM_NV + 2 * p;
                if (slipping[p]) {
                    xs[i] = u0[2 * p];
                    xs[i + 1] = u0[2 * p + 1];
                    slip_step(xs + i, udot0 + 2 * p, lam0[p], vt + 2 * p, a[s] * dt);
                    continue;
                }
                double h = phi(lam[p], a[s] * dt);
                xs[i] = x[i] + h * k[i];
                xs[i + 1] = x[i + 1] + h * k[i + 1];
            }
        }
        rhs(xs, tau, fext, gravity, ground, damping, k, s == 0 ? fn : fns, s == 0 ? imu : imus, lam, P);
        if (s == 0) {                             /* who slips in contact at the start */
            memcpy(lam0, lam, sizeof lam0);
            memcpy(udot0, k + SSMM_NQ + SSMM_NV, sizeof udot0);
            for (int p = 0; p < SSMM_NC; ++p) any |= lam[p] > 0;
            if (any) tangential_velocities(x, x + SSMM_NQ, ground, depth, vt, P);
            any = 0;
            for (int p = 0; p < SSMM_NC; ++p) {
                slipping[p] = lam[p] > 0 && depth[p] > 0;
                any |= slipping[p];
            }
        }
        for (int i = 0; i < SSMM_NV; ++i) vbar[i] += b[s] * xs[SSMM_NQ + i];
        for (int i = 0; i < SSMM_NQ + SSMM_NV; ++i) acc[i] += b[s] * dt * k[i];
        for (int i = SSMM_IZ; i < SSMM_NX; ++i) acc[i] += b[s] * dt * k[i];
        for (int p = 0; p < SSMM_NC; ++p) {
            double h = phi(lam[p], dt);
            int i = SSMM_NQ + SSMM_NV + 2 * p;
            acc[i] += b[s] * h * k[i];
            acc[i + 1] += b[s] * h * k[i + 1];
        }
    }
    if (any) tangential_velocities(x, vbar, ground, depth, vt, P);
    for (int p = 0; p < SSMM_NC; ++p)
        if (slipping[p]) {
            int i = SSMM_NQ + SSMM_NV + 2 * p;
            double u[2] = {x[i], x[i + 1]};
            slip_step(u, udot0 + 2 * p, lam0[p], vt + 2 * p, dt);
            acc[i] = u[0] - x[i];
            acc[i + 1] = u[1] - x[i + 1];
        }
    for (int i = 0; i < SSMM_NX; ++i) x[i] += acc[i];
    normalise_quaternion(x);
}

int ssmm_sim_integrate(double *x, int nsteps, double dt, int method, const double *tau,
                       const double *fext, const double *gravity, const double *ground,
                       const double *damping, double max_penetration, double *fn_out,
                       double *imu_out, double *stats, double *info, const double *params)
{
    double fn[SSMM_NB], imu[3];
    info[0] = 0; info[1] = -1; info[2] = 0; info[3] = 0;
    for (int n = 0; n < nsteps; ++n) {
        if (method == 1)
            rk4_step(x, dt, tau, fext, gravity, ground, damping, fn, imu, params);
#ifndef SSMM_NO_IMPLICIT
        else if (method == 3)
            implicit_step(x, dt, tau, fext, gravity, ground, damping, fn, imu, params);
#endif
        else
            euler_step(x, dt, tau, fext, gravity, ground, damping, fn, imu, method != 2,
                       method == 4 ? SLIP_HELD : method == 5 ? SLIP_RESOLVED : SLIP_STEP, params);
        if (n == 0) {
            memcpy(fn_out, fn, sizeof fn);
            memcpy(imu_out, imu, sizeof imu);
        }
        accumulate(stats, fn, imu);
        if (!check_finite(x, info)) return n;
    }
    if (max_penetration > 0 && nsteps > 0) {
        int which;
        double d = ssmm_sim_max_penetration(x, ground, &which, params);
        if (!(d <= max_penetration)) {
            info[0] = 2; info[1] = which; info[2] = d;
            return nsteps - 1;
        }
    }
    return nsteps;
}

/* ---- the control program: per joint j (NTAU joints)
 *   tau_j = ff_j(t) + kp_j (qref_j(t) - q_j) + kd_j (vref_j(t) - dq_j) + gc_j g_j(q),
 * clipped to +-limit_j when limit_j > 0; g(q) is the static gravity torque
 * (inverse dynamics at v = 0, vdot = 0, no external force).  ff, qref and vref
 * are piecewise-linear tables in t (held constant beyond their ends; repeated
 * times make a jump; an empty table is 0).
 *   gains[4 j + (0..3)] = kp, kd, limit, gc
 *   tabs[6 j + 2 m], tabs[6 j + 2 m + 1] = offset and length in tt/ty of table m
 *   (m = 0: ff, 1: qref, 2: vref)
 */
static double wall_seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double table(const double *tt, const double *ty, int off, int n, double t)
{
    const double *T = tt + off, *Y = ty + off;
    int lo = 0, hi = n - 1;
    if (n <= 0) return 0.0;
    if (t <= T[0]) return Y[0];
    if (t >= T[n - 1]) return Y[n - 1];
    while (hi - lo > 1) {                  /* T[lo] <= t < T[hi] */
        int mid = (lo + hi) / 2;
        if (T[mid] <= t) lo = mid; else hi = mid;
    }
    return Y[lo] + (Y[hi] - Y[lo]) * (t - T[lo]) / (T[hi] - T[lo]);
}

int ssmm_sim_control(double t, const double *x, const double *gains, const int *tabs,
                     const double *tt, const double *ty, const double *gravity, double *tau,
                     const double *params)
{
    const double *q = x, *v = x + SSMM_NQ;
    double g[SSMM_NV];
    int need_g = 0;
    for (int j = 0; j < SSMM_NTAU; ++j) need_g |= gains[4 * j + 3] != 0;
    if (need_g) {
        double zv[SSMM_NV] = {0}, zf[SSMM_NFEXT] = {0};
        SSMM_INVERSE_DYNAMICS(params, q, zv, zv, zf, gravity, g);
    }
    for (int j = 0; j < SSMM_NTAU; ++j) {
        const double *k = gains + 4 * j;
        const int *m = tabs + 6 * j;
        double u = table(tt, ty, m[0], m[1], t);
        if (k[0] != 0) u += k[0] * (table(tt, ty, m[2], m[3], t) - q[7 + j]);
        if (k[1] != 0) u += k[1] * (table(tt, ty, m[4], m[5], t) - v[6 + j]);
        if (k[3] != 0) u += k[3] * g[6 + j];
        if (k[2] > 0) u = u > k[2] ? k[2] : (u < -k[2] ? -k[2] : u);
        tau[j] = u;
    }
    return 0;
}

/* ---- a whole run under the control program, in C
 * Periods k = k0 .. k0 + nperiods - 1 of steps_per_period steps each; period k
 * starts at t = k * steps_per_period * dt, where the torques are evaluated and
 * held.  When k % log_every == 0 one log row is written:
 *   [t, x[0 .. NQ+NV-1], tau (NTAU), imu (3), fn (NB)]   (1 + NQ + NV + NTAU + 3 + NB)
 * *nlog receives the number of rows.  Returns the number of periods completed
 * (the state is that at the end of the last completed step); see
 * ssmm_sim_integrate for info and stats.  budget > 0: return after the first period
 * that ends budget seconds of wall time (CLOCK_MONOTONIC) after the call began, so that
 * the caller (Python, where signals are handled) gets control back that often whatever
 * the step; the caller continues with k0 + the periods done.
 */
int ssmm_sim_run(double *x, long k0, int nperiods, int steps_per_period, double dt, int method,
                 const double *gains, const int *tabs, const double *tt, const double *ty,
                 const double *fext, const double *gravity, const double *ground,
                 const double *damping, double max_penetration, int log_every, double *log_out,
                 int *nlog, double *stats, double *info, const double *params, double budget)
{
    const int row = 1 + SSMM_NQ + SSMM_NV + SSMM_NTAU + 3 + SSMM_NB;
    double tau[SSMM_NTAU], fn[SSMM_NB], imu[3];
    const double deadline = budget > 0 ? wall_seconds() + budget : 0;
    *nlog = 0;
    for (int p = 0; p < nperiods; ++p) {
        long k = k0 + p;
        double t = (double)k * steps_per_period * dt;
        double *r = NULL;
        int done;
        ssmm_sim_control(t, x, gains, tabs, tt, ty, gravity, tau, params);
        if (log_every > 0 && k % log_every == 0) {
            r = log_out + (long)row * *nlog;
            r[0] = t;
            memcpy(r + 1, x, sizeof(double) * (SSMM_NQ + SSMM_NV));
            memcpy(r + 1 + SSMM_NQ + SSMM_NV, tau, sizeof tau);
        }
        done = ssmm_sim_integrate(x, steps_per_period, dt, method, tau, fext, gravity, ground,
                                  damping, max_penetration, fn, imu, stats, info, params);
        if (r) {
            memcpy(r + 1 + SSMM_NQ + SSMM_NV + SSMM_NTAU, imu, sizeof imu);
            memcpy(r + 1 + SSMM_NQ + SSMM_NV + SSMM_NTAU + 3, fn, sizeof fn);
            *nlog += 1;
        }
        if (info[0] != 0) {
            info[3] = (double)(k * steps_per_period + done);     /* global step index */
            return p;
        }
        if (deadline > 0 && p + 1 < nperiods && wall_seconds() >= deadline)
            return p + 1;
    }
    return nperiods;
}

/* joint-space inertia H(q) (NV x NV, row-major) */
int ssmm_sim_mass_matrix(const double *q, double *H, const double *params)
{
    SSMM_MASS_MATRIX(params, q, H);
    return 0;
}

/* one right-hand side evaluation (for solve_ivp and checks) */
int ssmm_sim_rhs(const double *x, const double *tau, const double *fext, const double *gravity,
                 const double *ground, const double *damping, double *xdot, double *fn, double *imu,
                 double *lam, const double *params)
{
    rhs(x, tau, fext, gravity, ground, damping, xdot, fn, imu, lam, params);
    return 0;
}

/* n evaluations of state_derivative (which = 0) or forward_dynamics (1), cycling
 * through the m states xs (m x NX, row-major), called through volatile pointers
 * (so that nothing is inlined or hoisted out of the loop): for timing */
static void call_sd(const double *P, const double *x, const double *tau, const double *fext,
                    const double *gravity, const double *ground, double *xdot, double *fn, double *imu,
                    double *lam)
{
    SSMM_STATE_DERIVATIVE(P, x, tau, fext, gravity, ground, xdot, fn, imu, lam);
}

static void call_fd(const double *P, const double *q, const double *v, const double *tau,
                    const double *fext, const double *gravity, double *vdot)
{
    SSMM_FORWARD_DYNAMICS(P, q, v, tau, fext, gravity, vdot);
}

double ssmm_sim_time_rhs(const double *xs, int m, const double *tau, const double *fext,
                         const double *gravity, const double *ground, int n, int which,
                         const double *params)
{
    void (*volatile sd)(const double *, const double *, const double *, const double *, const double *,
                        const double *, double *, double *, double *, double *) = call_sd;
    void (*volatile fd)(const double *, const double *, const double *, const double *, const double *,
                        const double *, double *) = call_fd;
    double xdot[SSMM_NX], fn[SSMM_NB], imu[3], lam[SSMM_NC], vdot[SSMM_NV], acc = 0;
    for (int i = 0; i < n; ++i) {
        const double *x = xs + (long)(i % m) * SSMM_NX;
        if (which == 0) {
            sd(params, x, tau, fext, gravity, ground, xdot, fn, imu, lam);
            acc += xdot[SSMM_NQ];
        } else {
            fd(params, x, x + SSMM_NQ, tau, fext, gravity, vdot);
            acc += vdot[0];
        }
    }
    return acc;
}
