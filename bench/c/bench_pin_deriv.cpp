// Times Pinocchio's C++ computeABADerivatives (with external forces) on the
// same states as bench_fdd.c, converted to Pinocchio's conventions by
// bench/bench_derivatives.py (as bench_pin.cpp does for aba).
//
// Usage: bench_pin_deriv STATES OUT SECONDS REPEATS MODEL
// STATES record: q[nq] v[nv] tau[nv] fext[6 * njoints]; OUT: ddq_dq[nv * nv]
// per record (row-major, Pinocchio's order).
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
#include <pinocchio/algorithm/aba-derivatives.hpp>

#include "bench_common.h"

int main(int argc, char **argv)
{
    if (argc < 6) {
        std::fprintf(stderr, "usage: %s STATES OUT SECONDS REPEATS MODEL\n", argv[0]);
        return 2;
    }
    pinocchio::Model model;
    model.loadFromBinary(argv[5]);
    pinocchio::Data data(model);
    const int nq = model.nq, nv = model.nv, nj = model.njoints;
    const long rec = nq + 2 * nv + 6 * nj;
    long n;
    double *s = bench_records(argv[1], rec, &n);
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
            fext[k][j] = pinocchio::Force(Eigen::Vector3d(f[0], f[1], f[2]), Eigen::Vector3d(f[3], f[4], f[5]));
        }
    }
    std::vector<double> out(n * nv * nv);
    for (long k = 0; k < n; ++k) {
        pinocchio::computeABADerivatives(model, data, q[k], v[k], tau[k], fext[k]);
        Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
            out.data() + k * nv * nv, nv, nv) = data.ddq_dq;
    }
    bench_write(argv[2], out.data(), n * nv * nv);
    double acc = 0.0;
    BENCH_TIME(n, atof(argv[3]), atoi(argv[4]),
               pinocchio::computeABADerivatives(model, data, q[i], v[i], tau[i], fext[i]);
               acc += data.ddq_dq(0, 0));
    bench_sink = acc;
    return 0;
}
