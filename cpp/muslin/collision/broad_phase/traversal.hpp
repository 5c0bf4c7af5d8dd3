#pragma once
#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "muslin/collision/broad_phase/bvh.hpp"
#include "muslin/common/fields.hpp"
#include "muslin/common/types.hpp"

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

/// Outcome and cost of one traversal.  Counts do not depend on strategy or thread count.
struct TraversalStats {
    std::int64_t bv_tests = 0;         ///< k-DOP overlap tests
    std::int64_t leaf_tests = 0;       ///< overlapping leaf pairs handed to the leaf visitor
    std::int64_t culled_adjacent = 0;  ///< overlapping self leaf pairs skipped for sharing a vertex
    std::int64_t tasks = 0;            ///< OpenMP tasks created (depends on strategy and threads)
    std::int64_t actual_work = 0;      ///< bv_tests + leaf_tests of this pass
    std::int64_t estimated_work = 0;   ///< total work of the previous pass (the root's estimate)
    /// Paper Fig. 2: (estimated_work - actual_work) / actual_work; 0 on the first pass.
    double estimate_error = 0.0;
    /// Same per node pair: sum |estimate - actual| / sum actual over the tracked node pairs
    /// (those that can hold work_threshold tests); 0 on the first pass.
    double node_estimate_error = 0.0;
    double seconds = 0.0;
};

/// Work per node pair of the collision tree from the previous traversal (paper sec. 5.2): the
/// number of tests in the pair's subtree, counted and back-propagated during the traversal itself
/// (the last child to finish adds its parent's total to the grandparent).  Only node pairs that can
/// hold work_threshold tests are kept: a pair below that has all its descendants below it too, so
/// no task decision ever needs them.  One WorkEstimate per traversed pair of hierarchies.
class WorkEstimate final {
public:
    /// Previous-pass work of node pair (a, b), 0 if it was not tracked or not reached.
    std::int64_t lookup(Index a, Index b) const;
    std::int64_t total() const { return m_total; }
    Index size() const { return static_cast<Index>(m_entries.size()); }
    bool empty() const { return m_entries.empty() && m_total == 0; }
    void clear() {
        m_entries.clear();
        m_total = 0;
    }
    /// Installs a pass's counts (key(a, b), work), any order; keeps them sorted by key.
    void replace(std::vector<std::pair<std::uint64_t, std::int64_t>> entries, std::int64_t total);
    static std::uint64_t key(Index a, Index b) {
        return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(a)) << 32) | static_cast<std::uint32_t>(b);
    }

private:
    std::vector<std::pair<std::uint64_t, std::int64_t>> m_entries;
    std::int64_t m_total = 0;
};

/// Called for every overlapping leaf pair: slot in [0, settings.threads) names the calling thread
/// (write per-slot outputs; no two concurrent calls share a slot).  Self traversals pass tri_a < tri_b.
using LeafVisitor = std::function<void(int slot, Index tri_a, Index tri_b)>;

/// BVH-vs-BVH traversal (paper sec. 3.2, 5.1) on explicit per-task stacks, parallel by OpenMP tasks.
/// Descends both nodes when both are inner.  Updates `estimate` with this pass's work.
template <int K>
TraversalStats traverse(const KDopBvh<K>& a, const KDopBvh<K>& b, const TraversalSettings& settings,
                        WorkEstimate& estimate, const LeafVisitor& visit);

/// Self traversal of one hierarchy: node (n, n) expands to (l, l), (r, r), (l, r); leaf pairs whose
/// triangles share a vertex are culled (adjacent triangles always touch).
template <int K>
TraversalStats traverse_self(const KDopBvh<K>& a, const TraversalSettings& settings, WorkEstimate& estimate,
                             const LeafVisitor& visit);

using TrianglePair = std::array<Index, 2>;

/// Overlapping leaf pairs (triangle of a, triangle of b), sorted lexicographically.
template <int K>
std::vector<TrianglePair> candidate_pairs(const KDopBvh<K>& a, const KDopBvh<K>& b, const TraversalSettings& settings,
                                          WorkEstimate& estimate, TraversalStats* stats = nullptr);

/// Overlapping non-adjacent leaf pairs of one hierarchy (f, g) with f < g, sorted lexicographically.
template <int K>
std::vector<TrianglePair> candidate_pairs_self(const KDopBvh<K>& a, const TraversalSettings& settings,
                                               WorkEstimate& estimate, TraversalStats* stats = nullptr);

}  // namespace muslin
