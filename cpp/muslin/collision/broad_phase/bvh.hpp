#pragma once
#include <algorithm>
#include <vector>

#include "muslin/collision/broad_phase/kdop.hpp"
#include "muslin/common/parallel.hpp"
#include "muslin/common/types.hpp"

namespace muslin {

/// Bounding volume hierarchy of k-DOPs over the triangles of one mesh (paper sec. 3.2).
///
/// The tree (which triangles sit under which node) is built top-down once per topology, by median
/// splits of triangle centroids along the widest of the K/2 directions; where the node's triangles
/// are edge-connected, each side's islands then go to the other side, so that nodes stay connected
/// regions (disks, which the self-collision curvature cull can judge; curvature_cull.hpp).  The bounding volumes are
/// refitted bottom-up every step, swept over the step's linear motion x0 -> x1: a leaf holds the
/// k-DOP of its triangle's six corner positions (three at x0, three at x1), which contains the
/// whole moving triangle, grown by `margin_m` in every direction.  Two leaves of hierarchies with
/// margins m_a and m_b can then only fail to overlap if their triangles stay farther apart than
/// m_a + m_b throughout the step.
///
/// Layout: nodes in depth-first preorder, root 0, every child after its parent; binary, one triangle
/// per leaf, 2 #F - 1 nodes.
///
/// Choice of K: measured, see the note on `Bvh` below.
template <int K>
class KDopBvh final {
public:
    static constexpr int k = K;
    using Volume = KDop<K>;

    struct Node {
        Index left = -1;       ///< first child, -1 for a leaf
        Index right = -1;      ///< second child, -1 for a leaf
        Index triangle = -1;   ///< the leaf's triangle, -1 for an inner node
        Index num_leaves = 0;  ///< triangles below this node
        bool is_leaf() const { return left < 0; }
    };

    /// Builds the tree for `triangles` (#F x 3 indices into x, #F >= 1) using positions x (#V x 3)
    /// for the split, then refits statically at x with margin 0.
    /// Throws std::invalid_argument for an empty mesh or out-of-range indices.
    KDopBvh(ConstRefX3 x, const MatX3i& triangles);

    /// Static refit: every leaf bounds its triangle at x, grown by margin_m.
    void refit(ConstRefX3 x, double margin_m, const Parallelism& par = {});
    /// Swept refit over the step x0 -> x1 (both #V x 3), grown by margin_m.
    void refit(ConstRefX3 x0, ConstRefX3 x1, double margin_m, const Parallelism& par = {});

    Index num_nodes() const { return static_cast<Index>(m_nodes.size()); }
    Index num_triangles() const { return static_cast<Index>(m_triangles.rows()); }
    Index num_vertices() const { return m_num_vertices; }
    const Node& node(Index i) const { return m_nodes[i]; }
    const Volume& volume(Index i) const { return m_volumes[i]; }
    const std::vector<Node>& nodes() const { return m_nodes; }
    const std::vector<Volume>& volumes() const { return m_volumes; }
    const MatX3i& triangles() const { return m_triangles; }
    /// The leaf node holding triangle f.
    Index leaf_of(Index f) const { return m_leaf_of[f]; }
    double margin() const { return m_margin; }
    /// Calls visit(triangle) for every leaf whose volume overlaps `box` (a query of one volume
    /// against the tree, e.g. a leaf's own volume to find its candidate partners).
    template <class Visit>
    void for_each_overlap(const Volume& box, Visit&& visit) const {
        Index stack[128];  // a side keeps at least a quarter: depth <= log_{4/3} #F, far below
        int top = 0;
        stack[top++] = 0;
        while (top > 0) {
            const Index n = stack[--top];
            if (!m_volumes[n].overlaps(box)) continue;
            const Node& node = m_nodes[n];
            if (node.is_leaf()) {
                visit(node.triangle);
            } else {
                stack[top++] = node.right;
                stack[top++] = node.left;
            }
        }
    }
    /// Calls visit(node) for every node, children before parents: the subtrees below depth
    /// kRefitDepth on the team (one subtree at a time per thread), then the nodes above them.  The
    /// refit's walk, for any per-node data built bottom-up (curvature_cull.hpp's normal boxes).
    /// Below ~1,000 triangles per thread a team costs more than it saves, so fewer threads run.
    template <class Visit>
    void for_each_node_bottom_up(const Parallelism& par, Visit&& visit) const {
        parallel_for(static_cast<Index>(m_refit_subtrees.size()), refit_team(par), [&](Index s0, Index s1) {
            for (Index s = s0; s < s1; ++s) {
                // A subtree is the contiguous preorder range [root, root + 2 leaves - 1), children
                // after their parents: walked backwards, every node finds its children done.
                const Index root = m_refit_subtrees[s];
                for (Index id = root + 2 * m_nodes[root].num_leaves - 2; id >= root; --id) visit(id);
            }
        }, 1);
        for (auto it = m_refit_top.rbegin(); it != m_refit_top.rend(); ++it) visit(*it);
    }
    /// Wall time of the last refit (paper sec. 6.2: the refit part of coll_handling).
    double last_refit_seconds() const { return m_refit_seconds; }

private:
    void check_positions(ConstRefX3 x, const char* name) const;
    Parallelism refit_team(const Parallelism& par) const {
        return Parallelism{std::max(1, std::min<int>(par.threads, static_cast<int>(num_triangles() / 1024)))};
    }

    Index m_num_vertices;
    MatX3i m_triangles;
    std::vector<Node> m_nodes;
    std::vector<Volume> m_volumes;
    std::vector<Index> m_leaf_of;
    /// Inner nodes grouped by depth, deepest group last: a group only reads volumes of the next.
    std::vector<std::vector<Index>> m_inner_by_depth;
    /// Refit units: roots of the subtrees at depth kRefitDepth (64 for a balanced tree) or of
    /// shallower leaves, and the inner nodes above them in depth order.
    static constexpr Index kRefitDepth = 6;
    std::vector<Index> m_refit_subtrees, m_refit_top;
    /// Per vertex, its swept positions' exact (double) projection bounds (a refit's scratch): a
    /// vertex is shared by about six triangles, so the leaves take these instead of projecting each
    /// corner again, and round once, after growing by the margin.
    struct VertexBounds {
        std::array<double, K / 2> lo, hi;
    };
    std::vector<VertexBounds> m_vertex_volumes;
    double m_margin = 0.0;
    double m_refit_seconds = 0.0;
};

/// The hierarchy the engine uses: K = 18 ties K = 26 in time (benchmarks/bench_kdop.py; numbers in
/// docs/benchmarks.md) and takes 72 instead of 104 bytes per (float) volume.  KDopBvh<26> stays
/// instantiated for that benchmark.
using Bvh = KDopBvh<18>;

}  // namespace muslin
