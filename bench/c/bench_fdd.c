/* Times ssmm_cat262c_forward_dynamics_derivatives (generated/c) on precomputed
 * states, or (mode fd) central finite differences of the emitted forward
 * dynamics giving the same four blocks (q perturbed with q ⊕ δ to first order).
 *
 * Usage: bench_fdd STATES OUT SECONDS REPEATS [emitted|fd]   (see bench_common.h)
 * STATES record (67 doubles): q[12] v[11] tau[5] fext[36] gravity[3].
 * OUT: dvdot_dq[121] per record (row-major).
 */
#include "bench_common.h"   /* first: it sets _POSIX_C_SOURCE */
#include <string.h>
#include "ssmm_cat262c.h"

#define NQ SSMM_CAT262C_NQ
#define NV SSMM_CAT262C_NV
#define NTAU (SSMM_CAT262C_NV - 6)
#define NFEXT (6 * SSMM_CAT262C_NB)
#define REC (NQ + NV + NTAU + NFEXT + 3)
#define NIN (NV + NV + NTAU + NFEXT)

static double dq[NV * NV], dv[NV * NV], dt[NV * NTAU], df[NV * NFEXT];

/* q ⊕ δ to first order: position + R δp, quaternion ⊗ (1, δω/2), joints + δ */
static void oplus(const double *q, const double *d, double *out)
{
    const double w = q[3], x = q[4], y = q[5], z = q[6], a = d[0] / 2, b = d[1] / 2, c = d[2] / 2;
    const double R[9] = {w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y),
                         2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x),
                         2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z};
    for (int i = 0; i < 3; ++i) out[i] = q[i] + R[3 * i] * d[3] + R[3 * i + 1] * d[4] + R[3 * i + 2] * d[5];
    out[3] = w - x * a - y * b - z * c;
    out[4] = w * a + x + y * c - z * b;
    out[5] = w * b - x * c + y + z * a;
    out[6] = w * c + x * b - y * a + z;
    for (int i = 7; i < NQ; ++i) out[i] = q[i] + d[i - 1];
}

/* all four blocks by central differences: 2 NIN forward-dynamics calls */
static void finite_differences(const double *s)
{
    double in[REC], d[NV], a[NV], b[NV];
    const double h = 1e-6;
    for (int k = 0; k < NIN; ++k) {
        for (int sign = 0; sign < 2; ++sign) {
            double *o = sign ? b : a;
            const double e = sign ? -h : h;
            memcpy(in, s, sizeof in);
            if (k < NV) {
                memset(d, 0, sizeof d);
                d[k] = e;
                oplus(s, d, in);
            } else {
                in[NQ + (k - NV)] += e;
            }
            ssmm_cat262c_forward_dynamics(in, in + NQ, in + NQ + NV, in + NQ + NV + NTAU,
                                          in + NQ + NV + NTAU + NFEXT, o);
        }
        for (int r = 0; r < NV; ++r) {
            const double g = (a[r] - b[r]) / (2 * h);
            if (k < NV) dq[r * NV + k] = g;
            else if (k < 2 * NV) dv[r * NV + k - NV] = g;
            else if (k < 2 * NV + NTAU) dt[r * NTAU + k - 2 * NV] = g;
            else df[r * NFEXT + k - 2 * NV - NTAU] = g;
        }
    }
}

int main(int argc, char **argv)
{
    long n;
    double *s, *out, acc = 0.0;
    int fd;
    if (argc < 5) {
        fprintf(stderr, "usage: %s STATES OUT SECONDS REPEATS [emitted|fd]\n", argv[0]);
        return 2;
    }
    fd = argc > 5 && strcmp(argv[5], "fd") == 0;
    s = bench_records(argv[1], REC, &n);
    out = (double *)malloc(sizeof(double) * (size_t)(n * NV * NV));

#define CALL(k) do { const double *r_ = s + (k) * REC;                                        \
        if (fd) finite_differences(r_);                                                    \
        else ssmm_cat262c_forward_dynamics_derivatives(r_, r_ + NQ, r_ + NQ + NV,          \
                 r_ + NQ + NV + NTAU, r_ + NQ + NV + NTAU + NFEXT, dq, dv, dt, df); } while (0)
    for (long i = 0; i < n; ++i) {
        CALL(i);
        memcpy(out + i * NV * NV, dq, sizeof dq);
    }
    bench_write(argv[2], out, n * NV * NV);

    BENCH_TIME(n, atof(argv[3]), atoi(argv[4]), CALL(i); acc += dq[i % (NV * NV)] + df[0]);
    bench_sink = acc;
    return 0;
}
