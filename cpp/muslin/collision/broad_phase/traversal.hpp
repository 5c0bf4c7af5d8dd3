#pragma once
#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "muslin/collision/broad_phase/bvh.hpp"
#include "muslin/collision/broad_phase/traversal_settings.hpp"
#include "muslin/collision/broad_phase/work_estimate.hpp"
#include "muslin/common/types.hpp"

namespace muslin {

/// Outcome and cost of one traversal.  Counts do not depend on strategy or thread count.
struct TraversalStats {
    std::int64_t bv_tests = 0;         ///< k-DOP overlap tests
    std::int64_t leaf_tests = 0;       ///< overlapping leaf pairs handed to the leaf visitor
    std::int64_t culled_adjacent = 0;  ///< overlapping self leaf pairs skipped for sharing a vertex
    std::int64_t culled_regions = 0;   ///< self node pairs skipped whole: (n, n), or (a, b) by the union of a and b
    std::int64_t cull_work = 0;        ///< work of the region cull's verdicts (RegionCull)
    std::int64_t tasks = 0;            ///< OpenMP tasks created (depends on strategy and threads)
    std::int64_t actual_work = 0;      ///< bv_tests + leaf_tests + cull_work of this pass
    std::int64_t estimated_work = 0;   ///< total work of the previous pass (the root's estimate)
    /// Paper Fig. 2: (estimated_work - actual_work) / actual_work; 0 on the first pass.
    double estimate_error = 0.0;
    /// Same per node pair: sum |estimate - actual| / sum actual over the tracked node pairs
    /// (those that can hold work_threshold tests); 0 on the first pass.
    double node_estimate_error = 0.0;
    double seconds = 0.0;
};

/// Called for every overlapping leaf pair: slot in [0, settings.threads) names the calling thread
/// (write per-slot outputs; no two concurrent calls share a slot).  Self traversals pass tri_a < tri_b.
using LeafVisitor = std::function<void(int slot, Index tri_a, Index tri_b)>;

/// A RegionCull's verdict on a self pair of two distinct nodes whose volumes overlap.
enum class PairCull : std::uint8_t {
    test,        ///< descend as usual, asking again about the child pairs
    skip,        ///< the two regions together cannot touch themselves: the pair is skipped whole
    test_below,  ///< descend, and no pair below it can be skipped either: stop asking
};

/// For self traversals (e.g. CurvatureCull::culling): `node` is true if the region under a node
/// cannot touch itself, so its self pair (n, n) is skipped whole; `pair` judges two
/// distinct overlapping inner nodes, the union of their regions.  Called concurrently from the
/// traversal's threads; both must be pure functions of their nodes, and either may be empty.
/// Each adds what its verdict cost to `work`, in the traversal's unit (about one BV test): the
/// work estimate counts it, so that a self traversal whose time goes into its cull (a dress's:
/// 3,000 tests and 2.7 ms) is still split into tasks.
struct RegionCull {
    std::function<bool(Index node, std::int64_t& work)> node;
    std::function<PairCull(Index a, Index b, std::int64_t& work)> pair;
};

/// BVH-vs-BVH traversal (paper sec. 3.2, 5.1) on explicit per-task stacks, parallel by OpenMP tasks.
/// Descends both nodes when both are inner.  Updates `estimate` with this pass's work.
template <int K>
TraversalStats traverse(const KDopBvh<K>& a, const KDopBvh<K>& b, const TraversalSettings& settings,
                        WorkEstimate& estimate, const LeafVisitor& visit);

/// Self traversal of one hierarchy: node (n, n) expands to (l, l), (r, r), (l, r); leaf pairs whose
/// triangles share a vertex are culled (adjacent triangles always touch), and so is every node
/// pair that `cull` (if given) says cannot touch itself: (n, n) by cull->node, overlapping (a, b)
/// of inner nodes by cull->pair.
template <int K>
TraversalStats traverse_self(const KDopBvh<K>& a, const TraversalSettings& settings, WorkEstimate& estimate,
                             const LeafVisitor& visit, const RegionCull* cull = nullptr);

using TrianglePair = std::array<Index, 2>;

/// Overlapping leaf pairs (triangle of a, triangle of b), sorted lexicographically.
template <int K>
std::vector<TrianglePair> candidate_pairs(const KDopBvh<K>& a, const KDopBvh<K>& b, const TraversalSettings& settings,
                                          WorkEstimate& estimate, TraversalStats* stats = nullptr);

/// Overlapping non-adjacent leaf pairs of one hierarchy (f, g) with f < g, sorted lexicographically.
template <int K>
std::vector<TrianglePair> candidate_pairs_self(const KDopBvh<K>& a, const TraversalSettings& settings,
                                               WorkEstimate& estimate, TraversalStats* stats = nullptr,
                                               const RegionCull* cull = nullptr);

}  // namespace muslin
