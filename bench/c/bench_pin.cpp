// Times Pinocchio's C++ ABA (pinocchio::aba with external forces) on the
// same states as bench_fd.c, converted to Pinocchio's conventions by
// bench/run_all.py.
//
// Usage: bench_pin STATES OUT SECONDS REPEATS MODEL [fext|nofext|fext-world]
// MODEL: pinocchio::Model saved with model.saveToBinary() from Python
//        (buildModelFromUrdf + JointModelFreeFlyer, gravity set there).
// STATES record: q[nq] v[nv] tau[nv] fext[6 * njoints] (per joint, joint
//        frame, [linear; angular], joint 0 = universe, ignored by ABA).
// OUT:   ddq[nv] per record (Pinocchio's order).
// mode fext (default): aba(model, data, q, v, tau, fext), Convention::LOCAL
// (Pinocchio's default); nofext: aba(model, data, q, v, tau); fext-world: as
// fext with Convention::WORLD (both informational).
#include <cstring>
#include <string>
#include <vector>

#include <pinocchio/config.hpp>
#if PINOCCHIO_MAJOR_VERSION >= 4
#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>
#else
#include <pinocchio/multibody/model.hpp>
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/serialization/model.hpp>
#endif
#include <pinocchio/algorithm/aba.hpp>

#include "bench_common.h"

int main(int argc, char **argv)
{
    if (argc < 6) {
        std::fprintf(stderr, "usage: %s STATES OUT SECONDS REPEATS MODEL [fext|nofext|fext-world]\n", argv[0]);
        return 2;
    }
    const char *mode = argc > 6 ? argv[6] : "fext";
    const bool with_fext = std::strcmp(mode, "nofext") != 0;
    const pinocchio::Convention conv =
        std::strcmp(mode, "fext-world") == 0 ? pinocchio::Convention::WORLD : pinocchio::Convention::LOCAL;
    if (with_fext && conv == pinocchio::Convention::LOCAL && std::strcmp(mode, "fext") != 0) {
        std::fprintf(stderr, "unknown mode %s\n", mode);
        return 2;
    }
    pinocchio::Model model;
    model.loadFromBinary(argv[5]);
    pinocchio::Data data(model);
    const int nq = model.nq, nv = model.nv, nj = model.njoints;
    const long rec = nq + 2 * nv + 6 * nj;
    long n;
    double *s = bench_records(argv[1], rec, &n);
    std::fprintf(stderr, "pinocchio %s, model nq %d nv %d njoints %d, gravity %g %g %g, %ld states\n",
                 PINOCCHIO_VERSION, nq, nv, nj, model.gravity.linear()[0],
                 model.gravity.linear()[1], model.gravity.linear()[2], n);

    std::vector<Eigen::VectorXd> q(n), v(n), tau(n);
    std::vector<PINOCCHIO_ALIGNED_STD_VECTOR(pinocchio::Force)> fext(n);
    for (long k = 0; k < n; ++k) {
        const double *r = s + k * rec;
        q[k] = Eigen::Map<const Eigen::VectorXd>(r, nq);
        v[k] = Eigen::Map<const Eigen::VectorXd>(r + nq, nv);
        tau[k] = Eigen::Map<const Eigen::VectorXd>(r + nq + nv, nv);
        fext[k].resize(nj, pinocchio::Force::Zero());
        for (int j = 0; j < nj; ++j) {
            const double *f = r + nq + 2 * nv + 6 * j;
            fext[k][j] = pinocchio::Force(Eigen::Vector3d(f[0], f[1], f[2]),
                                          Eigen::Vector3d(f[3], f[4], f[5]));
        }
    }

    std::vector<double> out(n * nv);
    for (long k = 0; k < n; ++k) {
        if (with_fext)
            pinocchio::aba(model, data, q[k], v[k], tau[k], fext[k], conv);
        else
            pinocchio::aba(model, data, q[k], v[k], tau[k]);
        Eigen::Map<Eigen::VectorXd>(out.data() + k * nv, nv) = data.ddq;
    }
    bench_write(argv[2], out.data(), n * nv);

    double acc = 0.0;
    const double seconds = std::atof(argv[3]);
    const int repeats = std::atoi(argv[4]);
    if (with_fext && conv == pinocchio::Convention::LOCAL)
        BENCH_TIME(n, seconds, repeats,
                   pinocchio::aba(model, data, q[i], v[i], tau[i], fext[i]); acc += data.ddq[0]);
    else if (with_fext)
        BENCH_TIME(n, seconds, repeats,
                   pinocchio::aba(model, data, q[i], v[i], tau[i], fext[i], pinocchio::Convention::WORLD);
                   acc += data.ddq[0]);
    else
        BENCH_TIME(n, seconds, repeats,
                   pinocchio::aba(model, data, q[i], v[i], tau[i]); acc += data.ddq[0]);
    bench_sink = acc;
    return 0;
}
