#include "muslin/linalg/kernel_timing.hpp"

#include <algorithm>
#include <chrono>

#include "muslin/linalg/preconditioners.hpp"

namespace muslin {

template <typename Real>
KernelTimes time_matrix_kernels(const PartitionedMatrix<Real>& A, const Parallelism& par, int repeats) {
    using Clock = std::chrono::steady_clock;
    const DomainDecomposition& dd = A.pattern().decomposition();
    const Index parts = dd.num_parts(), n = A.num_rows();
    VecX x(3 * size_t(n)), y = VecX::Zero(3 * size_t(n)), t = VecX::Zero(3 * size_t(n));
    for (Index k = 0; k < 3 * n; ++k) x[k] = 1.0 + 0.25 * double(k % 7);
    const std::vector<char> free_mask(n, 1);
    SsorSplitting<Real> M(PreconditionerKind::partitioned_ssor, 1.0);
    M.prepare(A);
    for (Index p = 0; p < parts; ++p) M.setup_part(A, p);
    M.throw_if_not_spd();

    KernelTimes best{1e300, 1e300, 1e300};
    run_team(par, parts, [&](const Team& team) {
        const auto [first, last] = team.share(parts);
        auto timed = [&](double& slot, auto&& pass) {
            for (int r = 0; r < std::max(1, repeats); ++r) {
                team.barrier();
                const auto start = Clock::now();
                for (Index p = first; p < last; ++p) pass(p, dd.part_begin(p), dd.part_end(p));
                team.barrier();
                if (team.thread() == 0)
                    slot = std::min(slot, std::chrono::duration<double>(Clock::now() - start).count());
            }
        };
        timed(best.spmv, [&](Index p, Index, Index) { A.multiply_part(p, x, y); });
        timed(best.aext, [&](Index, Index b, Index e) { A.multiply_add_rows(b, e, false, false, x, y); });
        timed(best.ssor_sweeps, [&](Index, Index b, Index e) {
            M.backward_solve(A, b, e, x, t, free_mask);
            M.forward_solve(A, b, e, t, y, free_mask);
        });
    });
    return best;
}

template KernelTimes time_matrix_kernels(const PartitionedMatrix<float>&, const Parallelism&, int);
template KernelTimes time_matrix_kernels(const PartitionedMatrix<double>&, const Parallelism&, int);

}  // namespace muslin
