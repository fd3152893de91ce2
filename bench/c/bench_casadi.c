/* Times CasADi's own C code generation of the same forward_dynamics Function.
 *
 * Usage: bench_casadi STATES OUT SECONDS REPEATS   (see bench_common.h)
 * Same STATES/OUT layout as bench_fd.c.  Built against casadi_fd.{c,h},
 * written by bench/run_all.py with casadi.CodeGenerator (with_header=True).
 * Calls FN(arg, res, iw, w, mem) with the work sizes from FN_work().
 */
#include "bench_common.h"
#include "casadi_fd.h"

#ifndef CASADI_FN
#define CASADI_FN forward_dynamics
#endif
#define CAT_(a, b) a##b
#define CAT(a, b) CAT_(a, b)

#define NQ 12
#define NV 11
#define NTAU 5
#define NFEXT 36
#define REC (NQ + NV + NTAU + NFEXT + 3)

int main(int argc, char **argv)
{
    long n;
    double *s, *out, acc = 0.0;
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
    out = (double *)malloc(sizeof(double) * (size_t)(n * NV));
    if (CAT(CASADI_FN, _n_in)() != 5 || CAT(CASADI_FN, _n_out)() != 1) {
        fprintf(stderr, "unexpected signature\n");
        return 2;
    }
    CAT(CASADI_FN, _work)(&sz_arg, &sz_res, &sz_iw, &sz_w);
    arg = (const casadi_real **)malloc(sizeof(*arg) * (size_t)(sz_arg > 5 ? sz_arg : 5));
    res = (casadi_real **)malloc(sizeof(*res) * (size_t)(sz_res > 1 ? sz_res : 1));
    iw = (casadi_int *)malloc(sizeof(*iw) * (size_t)(sz_iw > 0 ? sz_iw : 1));
    w = (casadi_real *)malloc(sizeof(*w) * (size_t)(sz_w > 0 ? sz_w : 1));
    CAT(CASADI_FN, _incref)();
    mem = CAT(CASADI_FN, _checkout)();
    fprintf(stderr, "casadi work sizes: arg %lld res %lld iw %lld w %lld\n",
            (long long)sz_arg, (long long)sz_res, (long long)sz_iw, (long long)sz_w);

#define CALL(k)                                                                \
    do {                                                                       \
        const double *r_ = s + (k) * REC;                                      \
        arg[0] = r_;                                                           \
        arg[1] = r_ + NQ;                                                      \
        arg[2] = r_ + NQ + NV;                                                 \
        arg[3] = r_ + NQ + NV + NTAU;                                          \
        arg[4] = r_ + NQ + NV + NTAU + NFEXT;                                  \
        res[0] = out + (k) * NV;                                               \
        CASADI_FN(arg, res, iw, w, mem);                                       \
    } while (0)
    {
        long i;
        for (i = 0; i < n; ++i)
            CALL(i);
    }
    bench_write(argv[2], out, n * NV);

    BENCH_TIME(n, atof(argv[3]), atoi(argv[4]), CALL(i); acc += out[i * NV]);
    bench_sink = acc;
    CAT(CASADI_FN, _release)(mem);
    CAT(CASADI_FN, _decref)();
    return 0;
}
