#pragma once
#include <functional>
#include <utility>
#include "muslin/common/types.hpp"

namespace muslin {

/// Thread budget for the engine's parallel loops.  One kernel serves every thread count: with
/// threads == 1 the same loop body runs on the calling thread (libigl's parallel_for idea).
struct Parallelism {
    int threads = 1;
};

/// Calls body(begin, end) over contiguous chunks of [0, n).  Chunks are disjoint, so a body that
/// writes only to its own range is race-free.  Each thread gets at least `grain` items: below
/// that a loop runs on the calling thread, because waking a team costs more than it saves.
void parallel_for(Index n, const Parallelism& par, const std::function<void(Index, Index)>& body,
                  Index grain = 256);

/// Deterministic parallel sum: [0, n) is cut into fixed blocks of `block` items *independent of
/// the thread count*; each block's partial sum is computed by body(begin, end) and the partials
/// are added in block order.  The result is therefore bit-identical for any number of threads.
double parallel_sum(Index n, const Parallelism& par, const std::function<double(Index, Index)>& body,
                    Index block = 2048);

/// A team of threads running one body (a single parallel region), for kernels that need several
/// phases separated by barriers without paying a fork/join for each (the partitioned PCG).
class Team final {
public:
    Team(int thread, int size) : m_thread(thread), m_size(size) {}
    int thread() const { return m_thread; }
    int size() const { return m_size; }
    /// This thread's contiguous share [begin, end) of [0, n); the same split on every call.
    std::pair<Index, Index> share(Index n) const {
        return {static_cast<Index>(static_cast<std::int64_t>(n) * m_thread / m_size),
                static_cast<Index>(static_cast<std::int64_t>(n) * (m_thread + 1) / m_size)};
    }
    /// Waits for every thread of the team.
    void barrier() const;

private:
    int m_thread, m_size;
};

/// Runs body(team) on min(par.threads, processors, max_useful) threads.
void run_team(const Parallelism& par, Index max_useful, const std::function<void(const Team&)>& body);

/// Number of hardware threads OpenMP would use by default.
int hardware_threads();

/// True in a process forked from one that had run a team of 2+ threads: libgomp cannot start a
/// team there, so every parallel loop runs on the calling thread.
bool serial_after_fork();

/// Threads an OpenMP team may have: min(wanted, processors), or 1 in such a forked child.  Every
/// team outside this file is sized by it, so that the fork guard knows a team ran.
int team_size(int wanted);

}  // namespace muslin
