#pragma once
#include "muslin/common/parallel.hpp"
#include "muslin/linalg/partitioned_matrix.hpp"

namespace muslin {

/// Best-of-`repeats` seconds of the solver's matrix kernels on A, run the way PCG runs them (one
/// team, parts split across threads, a barrier after each pass), for benchmarks
/// (benchmarks/simd_spmv.py): bandwidth = bytes moved / seconds.
struct KernelTimes {
    double spmv = 0.0;        ///< y = A x: the symmetric Aloc kernel and Aext, every part
    double aext = 0.0;        ///< y += Aext x alone (the partitioned SSOR's explicit product)
    double ssor_sweeps = 0.0; ///< the partitioned block SSOR's backward + forward sweep over each part's Aloc
};

template <typename Real>
KernelTimes time_matrix_kernels(const PartitionedMatrix<Real>& A, const Parallelism& par, int repeats);

}  // namespace muslin
