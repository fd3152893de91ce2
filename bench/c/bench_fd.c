/* Times ssmm_cat262c_forward_dynamics (generated/c) on precomputed states.
 *
 * Usage: bench_fd STATES OUT SECONDS REPEATS   (see bench_common.h)
 * STATES record (67 doubles): q[12] v[11] tau[5] fext[36] gravity[3], our
 * conventions (generated/README.md).  OUT: vdot[11] per record.
 */
#include "bench_common.h"
#include "ssmm_cat262c.h"

#define NQ SSMM_CAT262C_NQ
#define NV SSMM_CAT262C_NV
#define NTAU (SSMM_CAT262C_NV - 6)
#define NFEXT (6 * SSMM_CAT262C_NB)
#define REC (NQ + NV + NTAU + NFEXT + 3)

int main(int argc, char **argv)
{
    long n;
    double *s, *out, acc = 0.0;
    if (argc < 5) {
        fprintf(stderr, "usage: %s STATES OUT SECONDS REPEATS\n", argv[0]);
        return 2;
    }
    s = bench_records(argv[1], REC, &n);
    out = (double *)malloc(sizeof(double) * (size_t)(n * NV));

#define CALL(k) ssmm_cat262c_forward_dynamics(s + (k) * REC, s + (k) * REC + NQ,              \
                                              s + (k) * REC + NQ + NV,                       \
                                              s + (k) * REC + NQ + NV + NTAU,                \
                                              s + (k) * REC + NQ + NV + NTAU + NFEXT,        \
                                              out + (k) * NV)
    {
        long i;
        for (i = 0; i < n; ++i)
            CALL(i);
    }
    bench_write(argv[2], out, n * NV);

    BENCH_TIME(n, atof(argv[3]), atoi(argv[4]), CALL(i); acc += out[i * NV]);
    bench_sink = acc;
    return 0;
}
