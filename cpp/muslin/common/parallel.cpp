#include "muslin/common/parallel.hpp"

#include <omp.h>
#include <pthread.h>

#include <algorithm>
#include <atomic>
#include <vector>

namespace muslin {

namespace {

int processor_count() {
    static const int processors = omp_get_num_procs();
    return processors;
}

// libgomp keeps its thread pool across fork() but not the threads: a child of a process that ran
// a team of 2+ threads hangs forever in its first parallel region (Python's multiprocessing forks
// by default on Linux).  Such a child runs every loop on the calling thread instead; results do
// not depend on the thread count, so it computes the same numbers, serially.
std::atomic<bool> g_team_started{false};
std::atomic<bool> g_serial_after_fork{false};

void child_after_fork() {
    if (g_team_started.load()) g_serial_after_fork.store(true);
}

const bool g_fork_handler_registered = pthread_atfork(nullptr, nullptr, child_after_fork) == 0;

/// At most this many threads: the processors, or 1 in a forked child of a threaded process.
int thread_cap() {
    if (g_serial_after_fork.load(std::memory_order_relaxed)) return 1;
    g_team_started.store(true, std::memory_order_relaxed);
    return processor_count();
}

}  // namespace

void Team::barrier() const {
    if (m_size > 1) {
#pragma omp barrier
    }
}

void run_team(const Parallelism& par, Index max_useful, const std::function<void(const Team&)>& body) {
    if (std::min<Index>(par.threads, max_useful) <= 1) {
        body(Team(0, 1));
        return;
    }
    const int threads = std::max(1, std::min({par.threads, thread_cap(), static_cast<int>(max_useful)}));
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
    const Index useful = n / std::max<Index>(grain, 1);
    const int threads =
        par.threads <= 1 || useful <= 1
            ? 1
            : std::max(1, std::min({par.threads, thread_cap(), static_cast<int>(std::min<Index>(useful, 1 << 20))}));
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

bool serial_after_fork() { return g_fork_handler_registered && g_serial_after_fork.load(); }

int team_size(int wanted) { return wanted <= 1 ? 1 : std::min(wanted, thread_cap()); }

}  // namespace muslin
