#pragma once
#include <cstdint>
#include <string>

#include "muslin/common/fields.hpp"

namespace muslin {

/// How a traversal turns entries of its stack into parallel tasks (paper sec. 5.1-5.2).  At each
/// expanded node pair one child is tested at once by the current task; the strategy picks which one
/// and which of the others become tasks.  Every other child goes on the task's own stack.
enum class SplitStrategy {
    /// The first child at once; every other child big enough (see work_threshold) becomes a task.
    leftmost,
    /// A child drawn at random at once (hash of seed and node pair: reproducible, independent of
    /// thread timing); every other child big enough becomes a task.
    randomized,
    /// The child with the most work in the previous pass at once; another child becomes a task only
    /// if its previous-pass work reaches work_threshold.
    work_estimate,
};

/// "leftmost", "randomized" or "work_estimate"; throws std::invalid_argument naming the choices.
SplitStrategy split_strategy_from_name(const std::string& name);
const char* split_strategy_name(SplitStrategy strategy);

/// work_threshold's unit is one BV test or one leaf test: node pairs whose subtree can hold fewer
/// tests (an upper bound from the subtree sizes) are traversed inline and never become tasks.
#define MUSLIN_TRAVERSAL_SETTINGS_FIELDS(X)                                                                    \
    X(SplitStrategy, strategy, SplitStrategy::work_estimate,                                                   \
      "how traversals split into parallel tasks: 'work_estimate', 'randomized' or 'leftmost'")                  \
    X(int, threads, 1, "worker threads (1 runs the same code on the calling thread)")                          \
    X(std::uint64_t, seed, 0, "seed of the randomized strategy")                                               \
    X(std::int64_t, work_threshold, 1024,                                                                      \
      "tests a node pair's subtree must be able to hold to become a task (work_estimate: also its previous "   \
      "work); clamped to >= 3")

struct TraversalSettings {
    MUSLIN_FIELDS(TraversalSettings, MUSLIN_TRAVERSAL_SETTINGS_FIELDS)
};

}  // namespace muslin
