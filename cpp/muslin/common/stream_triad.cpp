#include "muslin/common/stream_triad.hpp"

#include <algorithm>
#include <chrono>
#include <vector>

namespace muslin {

double stream_triad_gbps(Index n, int repeats, const Parallelism& par) {
    std::vector<double> a(n), b(n), c(n);
    // First touch by the same threads and ranges that run the triad.
    parallel_for(n, par, [&](Index i0, Index i1) {
        for (Index i = i0; i < i1; ++i) {
            a[i] = 0.0;
            b[i] = 1.0 + i % 7;
            c[i] = 2.0 - i % 5;
        }
    });
    double best = 1e300;
    for (int r = 0; r < std::max(1, repeats); ++r) {
        const auto start = std::chrono::steady_clock::now();
        parallel_for(n, par, [&](Index i0, Index i1) {
            double* __restrict pa = a.data();
            const double* __restrict pb = b.data();
            const double* __restrict pc = c.data();
            for (Index i = i0; i < i1; ++i) pa[i] = pb[i] + 3.0 * pc[i];
        });
        best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    }
    return 24.0 * double(n) / best * 1e-9;
}

}  // namespace muslin
