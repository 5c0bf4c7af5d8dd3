#include "muslin/common/parallel.hpp"

#include <omp.h>

#include <algorithm>
#include <vector>

namespace muslin {

namespace {

int processor_count() {
    static const int processors = omp_get_num_procs();
    return processors;
}

}  // namespace

void Team::barrier() const {
    if (m_size > 1) {
#pragma omp barrier
    }
}

void run_team(const Parallelism& par, Index max_useful, const std::function<void(const Team&)>& body) {
    const int threads = std::max(1, std::min({par.threads, processor_count(), static_cast<int>(max_useful)}));
    if (threads == 1) {
        body(Team(0, 1));
        return;
    }
#pragma omp parallel num_threads(threads)
    body(Team(omp_get_thread_num(), omp_get_num_threads()));
}

void parallel_for(Index n, const Parallelism& par, const std::function<void(Index, Index)>& body, Index grain) {
    if (n <= 0) return;
    // Never more threads than processors: an oversubscribed OpenMP team spins at every barrier
    // while one of its threads waits to be scheduled (docs/benchmarks.md).  Results do not depend on the count, so capping changes only the speed.
    const int threads =
        std::max(1, std::min({par.threads, processor_count(), static_cast<int>(n / std::max<Index>(grain, 1))}));
    if (threads == 1) {
        body(0, n);
        return;
    }
#pragma omp parallel num_threads(threads)
    {
        const int t = omp_get_thread_num();
        const int nt = omp_get_num_threads();
        const Index begin = static_cast<Index>(static_cast<std::int64_t>(n) * t / nt);
        const Index end = static_cast<Index>(static_cast<std::int64_t>(n) * (t + 1) / nt);
        if (begin < end) body(begin, end);
    }
}

double parallel_sum(Index n, const Parallelism& par, const std::function<double(Index, Index)>& body,
                    Index block) {
    if (n <= 0) return 0.0;
    const Index blocks = (n + block - 1) / block;
    std::vector<double> partial(blocks, 0.0);
    parallel_for(
        blocks, par,
        [&](Index b0, Index b1) {
            for (Index b = b0; b < b1; ++b) partial[b] = body(b * block, std::min(n, (b + 1) * block));
        },
        1);
    double sum = 0.0;
    for (double p : partial) sum += p;
    return sum;
}

int hardware_threads() { return omp_get_num_procs(); }

}  // namespace muslin
