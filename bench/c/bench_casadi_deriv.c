/* Times CasADi's own C code generation of the Jacobian of the forward dynamics
 * (ca.jacobian of the generated casadi.Function, the q block mapped to the
 * tangent space), the same four blocks as forward_dynamics_derivatives.
 *
 * Usage: bench_casadi_deriv STATES OUT SECONDS REPEATS   (see bench_common.h)
 * Same STATES layout as bench_fdd.c; OUT: dvdot_dq[121] per record, CasADi's
 * column-major order.  Built against casadi_fdd.{c,h} (bench/bench_derivatives.py).
 */
#include "bench_common.h"
#include "casadi_fdd.h"

#define NQ 12
#define NV 11
#define NTAU 5
#define NFEXT 36
#define REC (NQ + NV + NTAU + NFEXT + 3)

int main(int argc, char **argv)
{
    long n;
    double *s, *out, acc = 0.0, dv[NV * NV], dt[NV * NTAU], df[NV * NFEXT];
    casadi_int sz_arg, sz_res, sz_iw, sz_w;
    const casadi_real **arg;
    casadi_real **res, *w;
    casadi_int *iw;
    int mem;
    if (argc < 5) {
        fprintf(stderr, "usage: %s STATES OUT SECONDS REPEATS\n", argv[0]);
        return 2;
    }
    s = bench_records(argv[1], REC, &n);
    out = (double *)malloc(sizeof(double) * (size_t)(n * NV * NV));
    fdd_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
    arg = (const casadi_real **)malloc(sizeof(*arg) * (size_t)(sz_arg > 5 ? sz_arg : 5));
    res = (casadi_real **)malloc(sizeof(*res) * (size_t)(sz_res > 4 ? sz_res : 4));
    iw = (casadi_int *)malloc(sizeof(*iw) * (size_t)(sz_iw > 0 ? sz_iw : 1));
    w = (casadi_real *)malloc(sizeof(*w) * (size_t)(sz_w > 0 ? sz_w : 1));
    fdd_incref();
    mem = fdd_checkout();
#define CALL(k)                                                                \
    do {                                                                       \
        const double *r_ = s + (k) * REC;                                      \
        arg[0] = r_;                                                           \
        arg[1] = r_ + NQ;                                                      \
        arg[2] = r_ + NQ + NV;                                                 \
        arg[3] = r_ + NQ + NV + NTAU;                                          \
        arg[4] = r_ + NQ + NV + NTAU + NFEXT;                                  \
        res[0] = out + (k) * NV * NV;                                          \
        res[1] = dv;                                                           \
        res[2] = dt;                                                           \
        res[3] = df;                                                           \
        fdd(arg, res, iw, w, mem);                                             \
    } while (0)
    {
        long i;
        for (i = 0; i < n; ++i)
            CALL(i);
    }
    bench_write(argv[2], out, n * NV * NV);
    BENCH_TIME(n, atof(argv[3]), atoi(argv[4]), CALL(i); acc += out[i * NV * NV] + df[0]);
    bench_sink = acc;
    return 0;
}
