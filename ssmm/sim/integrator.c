/* Fixed-step hot loop of the ssmm simulator (ssmm/sim/integrate.py).
 *
 * Not compiled on its own: integrate.py writes a small wrapper translation unit
 * that #includes the generated model source, defines the model macros below
 * and then #includes this file, so that one shared library holds the model and
 * the loop (no call crosses ctypes inside the loop).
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
 *      velocities at the new v: one contact_kinematics call); slipping or free
 *      ones by the exponential step u += udot (1 - exp(-lam dt)) / lam.
 *      One right-hand side and one contact_kinematics per step.
 *   2  as 0 but sticking u += dt udot (the old v): explicit Euler for the
 *      tangential spring; kept for comparison (unstable beyond ~5e-5 s).
 *   1  classical RK4 on q and v; the stage values and the update of u use the
 *      same exponential step with each stage's lam (exact RK4 while sticking,
 *      a contraction onto the slip equilibrium while slipping).  Four per step.
 * Both normalise the quaternion after the step.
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

/* tangential velocities (t1, t2 components, 2 NC) of every contact point at (q, v),
 * in the ground frame at the point: the rate of u while sticking (generated) */
static void tangential_velocities(const double *q, const double *v, const double *g, double *vt,
                                  const double *P)
{
    double depth[SSMM_NC];
    SSMM_CONTACT_GAPS(P, q, v, g, depth, vt);
}

/* method 0 (symplectic = 1): v first, then q and the sticking u with the new v
 * (u is a position-like state: updating it with the old v would make the
 * tangential spring an explicit-Euler oscillator, unstable without damping);
 * method 2 (symplectic = 0): sticking u with the old v (one evaluation fewer). */
static void euler_step(double *x, double dt, const double *tau, const double *fext,
                       const double *gravity, const double *ground, const double *damping,
                       double *fn, double *imu, int symplectic, const double *P)
{
    double xdot[SSMM_NX], lam[SSMM_NC], qdot[SSMM_NQ], vt[2 * SSMM_NC];
    double *q = x, *v = x + SSMM_NQ, *u = x + SSMM_NQ + SSMM_NV;
    const double *udot = xdot + SSMM_NQ + SSMM_NV;
    rhs(x, tau, fext, gravity, ground, damping, xdot, fn, imu, lam, P);
    int sticking = 0;
    for (int k = 0; k < SSMM_NC; ++k) sticking |= !(lam[k] > 0);
    for (int i = 0; i < SSMM_NV; ++i) v[i] += dt * xdot[SSMM_NQ + i];
    if (symplectic && sticking) tangential_velocities(q, v, ground, vt, P);   /* only when needed */
    SSMM_CONFIGURATION_RATE(P, q, v, qdot);
    for (int i = 0; i < SSMM_NQ; ++i) q[i] += dt * qdot[i];
    for (int k = 0; k < SSMM_NC; ++k) {
        if (lam[k] > 0) {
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

static void rk4_step(double *x, double dt, const double *tau, const double *fext,
                     const double *gravity, const double *ground, const double *damping,
                     double *fn, double *imu, const double *P)
{
    static const double a[4] = {0.0, 0.5, 0.5, 1.0}, b[4] = {1.0 / 6, 1.0 / 3, 1.0 / 3, 1.0 / 6};
    double xs[SSMM_NX], k[SSMM_NX], lam[SSMM_NC], acc[SSMM_NX], fns[SSMM_NB], imus[3];
    memset(acc, 0, sizeof acc);
    memcpy(xs, x, sizeof xs);
    for (int s = 0; s < 4; ++s) {
        if (s > 0) {                              /* stage value from the previous slope */
            for (int i = 0; i < SSMM_NQ + SSMM_NV; ++i) xs[i] = x[i] + a[s] * dt * k[i];
            for (int i = SSMM_IZ; i < SSMM_NX; ++i) xs[i] = x[i] + a[s] * dt * k[i];
            for (int p = 0; p < SSMM_NC; ++p) {
                double h = phi(lam[p], a[s] * dt);
                int i = SSMM_NQ + SSMM_NV + 2 * p;
                xs[i] = x[i] + h * k[i];
                xs[i + 1] = x[i + 1] + h * k[i + 1];
            }
        }
        rhs(xs, tau, fext, gravity, ground, damping, k, s == 0 ? fn : fns, s == 0 ? imu : imus, lam, P);
        for (int i = 0; i < SSMM_NQ + SSMM_NV; ++i) acc[i] += b[s] * dt * k[i];
        for (int i = SSMM_IZ; i < SSMM_NX; ++i) acc[i] += b[s] * dt * k[i];
        for (int p = 0; p < SSMM_NC; ++p) {
            double h = phi(lam[p], dt);
            int i = SSMM_NQ + SSMM_NV + 2 * p;
            acc[i] += b[s] * h * k[i];
            acc[i + 1] += b[s] * h * k[i + 1];
        }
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
        else
            euler_step(x, dt, tau, fext, gravity, ground, damping, fn, imu, method == 0, params);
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
 * ssmm_sim_integrate for info and stats.
 */
int ssmm_sim_run(double *x, long k0, int nperiods, int steps_per_period, double dt, int method,
                 const double *gains, const int *tabs, const double *tt, const double *ty,
                 const double *fext, const double *gravity, const double *ground,
                 const double *damping, double max_penetration, int log_every, double *log_out,
                 int *nlog, double *stats, double *info, const double *params)
{
    const int row = 1 + SSMM_NQ + SSMM_NV + SSMM_NTAU + 3 + SSMM_NB;
    double tau[SSMM_NTAU], fn[SSMM_NB], imu[3];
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
