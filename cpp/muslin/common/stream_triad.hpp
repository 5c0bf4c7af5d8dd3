#pragma once
#include "muslin/common/parallel.hpp"

namespace muslin {

/// STREAM-style triad a = b + s c over `n` doubles, best of `repeats`, in GB/s (24 bytes moved per
/// element), run with the engine's own parallel_for so it is comparable to the solver kernels.
double stream_triad_gbps(Index n, int repeats, const Parallelism& par);

}  // namespace muslin
