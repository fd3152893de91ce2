/* Shared helpers of the benchmark drivers (C99 and C++).
 *
 * Every driver is run as
 *     DRIVER STATES OUT SECONDS REPEATS [extra...]
 * STATES: raw little-endian doubles, N records of a driver-specific layout;
 * OUT: the driver writes its N outputs there (once, before timing) so that
 *      bench/run_all.py can check that all targets compute the same thing;
 * SECONDS: wall time of one timing repeat; REPEATS: how many repeats.
 * It prints one line per repeat on stdout: "ns/call WALL CPU", ns per call
 * by the wall clock (CLOCK_MONOTONIC) and by the thread's CPU time.
 */
#ifndef SSMM_BENCH_COMMON_H
#define SSMM_BENCH_COMMON_H

#ifndef _POSIX_C_SOURCE
#define _POSIX_C_SOURCE 199309L
#endif
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

static double bench_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* CPU time of this thread: unlike the wall clock it does not count the time
 * the thread waits while other processes run on a busy machine. */
static double bench_cpu(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Read a whole file of doubles; *count is the number of doubles. */
static double *bench_read(const char *path, long *count)
{
    FILE *f = fopen(path, "rb");
    long bytes;
    double *buf;
    if (!f) {
        fprintf(stderr, "cannot open %s\n", path);
        exit(2);
    }
    fseek(f, 0, SEEK_END);
    bytes = ftell(f);
    fseek(f, 0, SEEK_SET);
    buf = (double *)malloc((size_t)bytes + 8);
    if (!buf || fread(buf, 1, (size_t)bytes, f) != (size_t)bytes) {
        fprintf(stderr, "cannot read %s\n", path);
        exit(2);
    }
    fclose(f);
    *count = bytes / (long)sizeof(double);
    return buf;
}

/* Read a file of N records of `rec` doubles each; *n is N (exit 2 unless N >= 1
 * and the file holds a whole number of records). */
static double *bench_records(const char *path, long rec, long *n)
{
    long count;
    double *buf = bench_read(path, &count);
    *n = count / rec;
    if (*n < 1 || *n * rec != count) {
        fprintf(stderr, "%s: %ld doubles is not a multiple of %ld\n", path, count, rec);
        exit(2);
    }
    return buf;
}

static void bench_write(const char *path, const double *data, long count)
{
    FILE *f = fopen(path, "wb");
    if (!f || fwrite(data, sizeof(double), (size_t)count, f) != (size_t)count) {
        fprintf(stderr, "cannot write %s\n", path);
        exit(2);
    }
    fclose(f);
}

/* Cheap sink that the optimiser cannot remove. */
static volatile double bench_sink;

/* Time the statement(s) given last (BODY; they may use the state index `i`)
 * over all N states, again and again for SECONDS, REPEATS times after one
 * untimed warm-up repeat; print ns per execution of BODY for each repeat
 * (wall clock and thread CPU time). */
#define BENCH_TIME(N, SECONDS, REPEATS, ...)                                   \
    do {                                                                       \
        int rep_;                                                              \
        for (rep_ = -1; rep_ < (REPEATS); ++rep_) {                            \
            long calls_ = 0, i;                                                \
            double c0_ = bench_cpu(), t0_ = bench_now(), t1_, c1_;             \
            double limit_ = rep_ < 0 ? 0.2 * (SECONDS) : (SECONDS);            \
            do {                                                               \
                for (i = 0; i < (N); ++i) {                                    \
                    __VA_ARGS__;                                               \
                }                                                              \
                calls_ += (N);                                                 \
                t1_ = bench_now();                                             \
            } while (t1_ - t0_ < limit_);                                      \
            c1_ = bench_cpu();                                                 \
            if (rep_ >= 0)                                                     \
                printf("ns/call %.4f %.4f\n", 1e9 * (t1_ - t0_) / (double)calls_, \
                       1e9 * (c1_ - c0_) / (double)calls_);                    \
        }                                                                      \
        fflush(stdout);                                                        \
    } while (0)

#endif
