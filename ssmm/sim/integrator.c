/* Fixed-step hot loop of the ssmm simulator (ssmm/sim/integrate.py).
 *
 * Not compiled on its own: integrate.py writes a small wrapper translation unit
 * that #includes the generated model source, defines the model macros below
 * and then #includes this file, so that one shared library holds the model and
 * the loop (no call crosses ctypes inside the loop).
 *
 *   SSMM_NQ, SSMM_NV, SSMM_NB, SSMM_NC      sizes (generated header)
 *   SSMM_STATE_DERIVATIVE                    ssmm_<model>_state_derivative
 *   SSMM_CONFIGURATION_RATE                  ssmm_<model>_configuration_rate
 *   SSMM_CONTACT_KINEMATICS                  ssmm_<model>_contact_kinematics
 *
 * State x = [q (NQ), v (NV), u (2 NC)].  Inputs held over the call: tau (NV-6),
 * fext (6 NB), gravity (3), ground (7); optional per-DOF damping c (NV):
 * generalized force -c_i v_i re-evaluated every step (used to settle a
 * scenario into equilibrium; NULL for none).
 *
 * Methods
 *   0  semi-implicit (symplectic) Euler: v += dt vdot(x); q += dt qdot(q, v_new);
 *      u by the exponential step u += udot (1 - exp(-lam dt)) / lam (u += dt udot
 *      where lam = 0, i.e. sticking).  One right-hand side per step.
 *   1  classical RK4 on q and v; the stage values and the update of u use the
 *      same exponential step with each stage's lam (exact RK4 while sticking,
 *      a contraction onto the slip equilibrium while slipping).  Four per step.
 * Both normalise the quaternion after the step.
 *
 * Return value: number of steps completed.  info[0] = status (0 ok, 1 not
 * finite, 2 penetration beyond max_penetration), info[1] = index of the
 * offending state entry or contact point, info[2] = its value.
 * fn_out (NB) and imu_out (3) receive the normal forces and IMU specific force
 * of the first right-hand side evaluation (at the state passed in).
 * stats (may be NULL) accumulates per step: [0] steps, [1 + b] steps with no
 * normal force on body b, [1 + NB + i] sum of imu_i, [4 + NB + i] sum of imu_i^2,
 * [7 + NB + b] sum of fn_b.
 */
#include <math.h>
#include <string.h>

#define SSMM_NX (SSMM_NQ + SSMM_NV + 2 * SSMM_NC)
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
                double *lam)
{
    if (damping) {
        double t[SSMM_NTAU], f[SSMM_NFEXT];
        const double *v = x + SSMM_NQ;
        memcpy(f, fext, sizeof f);
        for (int i = 0; i < 6; ++i) f[i] -= damping[i] * v[i];
        for (int j = 0; j < SSMM_NTAU; ++j) t[j] = tau[j] - damping[6 + j] * v[6 + j];
        SSMM_STATE_DERIVATIVE(x, t, f, gravity, ground, xdot, fn, imu, lam);
    } else {
        SSMM_STATE_DERIVATIVE(x, tau, fext, gravity, ground, xdot, fn, imu, lam);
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

static double ground_height(const double *g, double x, double y)
{
    double dx = x - g[4], dy = y - g[5];
    return g[0] + g[1] * x + g[2] * y + g[3] * exp(-(dx * dx + dy * dy) / (2 * g[6] * g[6]));
}

/* deepest penetration (vertical) of any contact point; its index in *which */
double ssmm_sim_max_penetration(const double *x, const double *ground, int *which)
{
    double p[3 * SSMM_NC], pd[3 * SSMM_NC];
    double worst = -INFINITY;
    SSMM_CONTACT_KINEMATICS(x, x + SSMM_NQ, ground, p, pd);
    *which = -1;
    for (int k = 0; k < SSMM_NC; ++k) {
        double d = ground_height(ground, p[3 * k], p[3 * k + 1]) - p[3 * k + 2];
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

static void euler_step(double *x, double dt, const double *tau, const double *fext,
                       const double *gravity, const double *ground, const double *damping,
                       double *fn, double *imu)
{
    double xdot[SSMM_NX], lam[SSMM_NC], qdot[SSMM_NQ];
    double *q = x, *v = x + SSMM_NQ, *u = x + SSMM_NQ + SSMM_NV;
    rhs(x, tau, fext, gravity, ground, damping, xdot, fn, imu, lam);
    for (int i = 0; i < SSMM_NV; ++i) v[i] += dt * xdot[SSMM_NQ + i];
    SSMM_CONFIGURATION_RATE(q, v, qdot);
    for (int i = 0; i < SSMM_NQ; ++i) q[i] += dt * qdot[i];
    for (int k = 0; k < SSMM_NC; ++k) {
        double h = phi(lam[k], dt);
        u[2 * k] += h * xdot[SSMM_NQ + SSMM_NV + 2 * k];
        u[2 * k + 1] += h * xdot[SSMM_NQ + SSMM_NV + 2 * k + 1];
    }
    normalise_quaternion(q);
}

static void rk4_step(double *x, double dt, const double *tau, const double *fext,
                     const double *gravity, const double *ground, const double *damping,
                     double *fn, double *imu)
{
    static const double a[4] = {0.0, 0.5, 0.5, 1.0}, b[4] = {1.0 / 6, 1.0 / 3, 1.0 / 3, 1.0 / 6};
    double xs[SSMM_NX], k[SSMM_NX], lam[SSMM_NC], acc[SSMM_NX], fns[SSMM_NB], imus[3];
    memset(acc, 0, sizeof acc);
    memcpy(xs, x, sizeof xs);
    for (int s = 0; s < 4; ++s) {
        if (s > 0) {                              /* stage value from the previous slope */
            for (int i = 0; i < SSMM_NQ + SSMM_NV; ++i) xs[i] = x[i] + a[s] * dt * k[i];
            for (int p = 0; p < SSMM_NC; ++p) {
                double h = phi(lam[p], a[s] * dt);
                int i = SSMM_NQ + SSMM_NV + 2 * p;
                xs[i] = x[i] + h * k[i];
                xs[i + 1] = x[i + 1] + h * k[i + 1];
            }
        }
        rhs(xs, tau, fext, gravity, ground, damping, k, s == 0 ? fn : fns, s == 0 ? imu : imus, lam);
        for (int i = 0; i < SSMM_NQ + SSMM_NV; ++i) acc[i] += b[s] * dt * k[i];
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
                       double *imu_out, double *stats, double *info)
{
    double fn[SSMM_NB], imu[3];
    info[0] = 0; info[1] = -1; info[2] = 0;
    for (int n = 0; n < nsteps; ++n) {
        if (method == 1)
            rk4_step(x, dt, tau, fext, gravity, ground, damping, fn, imu);
        else
            euler_step(x, dt, tau, fext, gravity, ground, damping, fn, imu);
        if (n == 0) {
            memcpy(fn_out, fn, sizeof fn);
            memcpy(imu_out, imu, sizeof imu);
        }
        accumulate(stats, fn, imu);
        if (!check_finite(x, info)) return n;
    }
    if (max_penetration > 0 && nsteps > 0) {
        int which;
        double d = ssmm_sim_max_penetration(x, ground, &which);
        if (!(d <= max_penetration)) {
            info[0] = 2; info[1] = which; info[2] = d;
            return nsteps - 1;
        }
    }
    return nsteps;
}

/* one right-hand side evaluation (for solve_ivp and checks) */
int ssmm_sim_rhs(const double *x, const double *tau, const double *fext, const double *gravity,
                 const double *ground, const double *damping, double *xdot, double *fn, double *imu,
                 double *lam)
{
    rhs(x, tau, fext, gravity, ground, damping, xdot, fn, imu, lam);
    return 0;
}

/* many right-hand side evaluations of the same x (timing: the loop without stepping) */
double ssmm_sim_time_rhs(const double *x, const double *tau, const double *fext, const double *gravity,
                         const double *ground, int n, int which)
{
    double xdot[SSMM_NX], fn[SSMM_NB], imu[3], lam[SSMM_NC], acc = 0;
    for (int i = 0; i < n; ++i) {
        if (which == 0) {
            SSMM_STATE_DERIVATIVE(x, tau, fext, gravity, ground, xdot, fn, imu, lam);
            acc += xdot[SSMM_NQ];
        } else {
            double vdot[SSMM_NV];
            SSMM_FORWARD_DYNAMICS(x, x + SSMM_NQ, tau, fext, gravity, vdot);
            acc += vdot[0];
        }
    }
    return acc;
}
