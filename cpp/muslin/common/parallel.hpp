#pragma once
#include <functional>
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

/// Number of hardware threads OpenMP would use by default.
int hardware_threads();

}  // namespace muslin
