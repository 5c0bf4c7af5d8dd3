#include "muslin/collision/broad_phase/bvh.hpp"

#include "muslin/common/timer.hpp"

#include <algorithm>
#include <cstdint>
#include <stdexcept>
#include <string>

namespace muslin {

namespace {

// Triangles sharing an edge (two corners) with each triangle, as CSR lists, found through each
// vertex's triangles (no sort: the build's own cost is a few passes over the triangles).
struct EdgeNeighbours {
    std::vector<Index> offsets, list;

    EdgeNeighbours(const MatX3i& tris, Index num_vertices) {
        const Index nf = static_cast<Index>(tris.rows());
        std::vector<Index> first(static_cast<size_t>(num_vertices) + 1, 0), of_vertex(3 * static_cast<size_t>(nf));
        for (Index f = 0; f < nf; ++f)
            for (int k = 0; k < 3; ++k) ++first[tris(f, k) + 1];
        for (Index v = 0; v < num_vertices; ++v) first[v + 1] += first[v];
        std::vector<Index> fill(first.begin(), first.end() - 1);
        for (Index f = 0; f < nf; ++f)
            for (int k = 0; k < 3; ++k) of_vertex[fill[tris(f, k)]++] = f;
        offsets.assign(static_cast<size_t>(nf) + 1, 0);
        list.reserve(3 * static_cast<size_t>(nf));
        for (Index f = 0; f < nf; ++f) {
            for (int k = 0; k < 3; ++k) {
                const Index a = tris(f, k), b = tris(f, (k + 1) % 3);
                for (Index i = first[a]; i < first[a + 1]; ++i) {
                    const Index g = of_vertex[i];
                    if (g != f && (tris(g, 0) == b || tris(g, 1) == b || tris(g, 2) == b)) list.push_back(g);
                }
            }
            offsets[f + 1] = static_cast<Index>(list.size());
        }
    }
};

template <int K>
struct Builder {
    using Node = typename KDopBvh<K>::Node;
    const std::vector<std::array<double, K / 2>>& centroid_proj;
    std::vector<Node>& nodes;
    std::vector<std::vector<Index>>& inner_by_depth;
    std::vector<Index>& leaf_of;
    const EdgeNeighbours& neighbours;
    // Per triangle, the side it was last put on: each split draws two fresh values (left, right),
    // so marks of other nodes never match and nothing needs clearing.
    std::vector<std::int64_t>& side;
    std::vector<std::int64_t>& part;   // per triangle: label of its last flood (labels only grow)
    std::vector<Index>& queue;
    std::int64_t next_label = 0, next_side = 0;

    // Labels (fresh label) the edge-connected part of side `which` that holds `seed`, returns its size.
    Index flood(Index seed, std::int64_t which, std::int64_t label) {
        queue.assign(1, seed);
        part[seed] = label;
        for (size_t head = 0; head < queue.size(); ++head)
            for (Index i = neighbours.offsets[queue[head]]; i < neighbours.offsets[queue[head] + 1]; ++i) {
                const Index g = neighbours.list[i];
                if (side[g] == which && part[g] != label) {
                    part[g] = label;
                    queue.push_back(g);
                }
            }
        return static_cast<Index>(queue.size());
    }

    // True if the triangles of [begin, end) are edge-connected.
    bool is_connected(const Index* begin, const Index* end) {
        const std::int64_t all = next_side++;
        for (const Index* f = begin; f != end; ++f) side[*f] = all;
        return flood(*begin, all, next_label++) == static_cast<Index>(end - begin);
    }

    // Keeps the largest edge-connected part of side `which` (count triangles) there and hands the
    // others to the other side; returns how many moved.
    Index move_islands(const Index* begin, const Index* end, std::int64_t which, std::int64_t other, Index count) {
        const std::int64_t base = next_label;
        std::int64_t best = -1;
        Index best_size = 0, seen = 0;
        for (const Index* f = begin; f != end && seen < count; ++f)
            if (side[*f] == which && part[*f] < base) {
                const Index size = flood(*f, which, next_label);
                if (size > best_size) best_size = size, best = next_label;
                ++next_label;
                seen += size;
            }
        if (best_size == count) return 0;
        for (const Index* f = begin; f != end; ++f)
            if (side[*f] == which && part[*f] != best) side[*f] = other;
        return count - best_size;
    }

    // A median split cuts a connected region along a staircase of triangles that leaves islands
    // on each side; islands are not disks, which the curvature cull needs (curvature_cull.hpp).
    // When [begin, end) is connected, each side's islands move across: an island of the left side
    // touches the right (the region is connected), and an island of the right then touches the
    // left's remaining part, so both sides end connected, which the children then know without a
    // flood.  Kept only if neither side falls below a quarter, which bounds the depth by log_{4/3}
    // of the triangle count; otherwise the median stays and the children find out themselves.
    Index* connected_split(Index* begin, Index* mid, Index* end, bool& children_connected) {
        const Index n = static_cast<Index>(end - begin);
        const std::int64_t left_side = next_side++, right_side = next_side++;
        for (Index* f = begin; f != end; ++f) side[*f] = f < mid ? left_side : right_side;
        Index left = static_cast<Index>(mid - begin);
        const Index moved_right = move_islands(begin, end, left_side, right_side, left);
        left -= moved_right;
        const Index moved_left = move_islands(begin, end, right_side, left_side, n - left);
        left += moved_left;
        Index* split = mid;
        children_connected = 4 * left >= n && 4 * (n - left) >= n;
        if (children_connected && moved_right + moved_left > 0) {
            std::stable_partition(begin, end, [&](Index f) { return side[f] == left_side; });
            split = begin + left;
        }
        return split;
    }

    // Preorder: a node is appended before its subtrees, so children always follow parents and
    // the bottom-up refit can sweep depth groups from deepest to shallowest.  `connected`: the
    // caller knows [begin, end) is edge-connected (else it is tested here).
    Index build(Index* begin, Index* end, int depth, bool connected) {
        const Index id = static_cast<Index>(nodes.size());
        nodes.emplace_back();
        nodes[id].num_leaves = static_cast<Index>(end - begin);
        if (end - begin == 1) {
            nodes[id].triangle = *begin;
            leaf_of[*begin] = id;
            return id;
        }
        if (static_cast<int>(inner_by_depth.size()) <= depth) inner_by_depth.resize(depth + 1);
        inner_by_depth[depth].push_back(id);

        constexpr auto len = KDop<K>::axis_lengths();
        int axis = 0;
        double widest = -1.0;
        for (int a = 0; a < K / 2; ++a) {
            double lo = centroid_proj[*begin][a], hi = lo;
            for (const Index* f = begin; f != end; ++f) {
                lo = std::min(lo, centroid_proj[*f][a]);
                hi = std::max(hi, centroid_proj[*f][a]);
            }
            const double extent = (hi - lo) / len[a];
            if (extent > widest) {
                widest = extent;
                axis = a;
            }
        }
        Index* mid = begin + (end - begin) / 2;
        // Ties broken by triangle index so the tree is a function of the input alone.
        std::nth_element(begin, mid, end, [&](Index f, Index g) {
            const double pf = centroid_proj[f][axis], pg = centroid_proj[g][axis];
            return pf < pg || (pf == pg && f < g);
        });
        if (!connected) connected = is_connected(begin, end);
        bool children_connected = false;
        if (connected) mid = connected_split(begin, mid, end, children_connected);
        const Index left = build(begin, mid, depth + 1, children_connected);
        const Index right = build(mid, end, depth + 1, children_connected);
        nodes[id].left = left;
        nodes[id].right = right;
        return id;
    }
};

}  // namespace

template <int K>
KDopBvh<K>::KDopBvh(ConstRefX3 x, const MatX3i& triangles) : m_num_vertices(static_cast<Index>(x.rows())), m_triangles(triangles) {
    const Index nf = static_cast<Index>(triangles.rows());
    if (nf == 0) throw std::invalid_argument("KDopBvh: the mesh has no triangles; pass a #F x 3 array with #F >= 1.");
    if (m_num_vertices == 0) throw std::invalid_argument("KDopBvh: no vertices; pass a #V x 3 position array.");
    for (Index f = 0; f < nf; ++f)
        for (int c = 0; c < 3; ++c)
            if (triangles(f, c) < 0 || triangles(f, c) >= m_num_vertices)
                throw std::invalid_argument("KDopBvh: triangle " + std::to_string(f) + " refers to vertex " +
                                            std::to_string(triangles(f, c)) + " but there are only " +
                                            std::to_string(m_num_vertices) + " vertices.");

    std::vector<std::array<double, K / 2>> centroid_proj(nf);
    for (Index f = 0; f < nf; ++f) {
        const Vec3 c = (x.row(triangles(f, 0)) + x.row(triangles(f, 1)) + x.row(triangles(f, 2))).transpose() / 3.0;
        centroid_proj[f] = KDop<K>::project(c);
    }
    std::vector<Index> order(nf);
    for (Index f = 0; f < nf; ++f) order[f] = f;
    m_nodes.reserve(2 * static_cast<size_t>(nf) - 1);
    m_leaf_of.assign(nf, -1);
    const EdgeNeighbours neighbours(triangles, m_num_vertices);
    std::vector<std::int64_t> side(nf, -1);
    std::vector<std::int64_t> part(nf, -1);
    std::vector<Index> queue;
    Builder<K> builder{centroid_proj, m_nodes, m_inner_by_depth, m_leaf_of, neighbours, side, part, queue};
    builder.build(order.data(), order.data() + nf, 0, false);
    // Refit work units: the subtrees at depth kRefitDepth (or shallower leaves), each a contiguous
    // preorder range, and the few nodes above them.
    for (Index d = 0; d < static_cast<Index>(m_inner_by_depth.size()) && d < kRefitDepth; ++d)
        m_refit_top.insert(m_refit_top.end(), m_inner_by_depth[d].begin(), m_inner_by_depth[d].end());
    std::vector<std::pair<Index, Index>> stack{{0, 0}};  // (node, depth)
    while (!stack.empty()) {
        const auto [n, d] = stack.back();
        stack.pop_back();
        if (d == kRefitDepth || m_nodes[n].is_leaf()) {
            m_refit_subtrees.push_back(n);
        } else {
            stack.push_back({m_nodes[n].right, d + 1});
            stack.push_back({m_nodes[n].left, d + 1});
        }
    }
    m_volumes.resize(m_nodes.size());
    refit(x, x, 0.0);
}

template <int K>
void KDopBvh<K>::check_positions(ConstRefX3 x, const char* name) const {
    if (x.rows() != m_num_vertices)
        throw std::invalid_argument(std::string("KDopBvh::refit: ") + name + " has " + std::to_string(x.rows()) +
                                    " rows but the hierarchy was built for " + std::to_string(m_num_vertices) +
                                    " vertices; build a new KDopBvh when the topology changes.");
}

template <int K>
void KDopBvh<K>::refit(ConstRefX3 x, double margin_m, const Parallelism& par) {
    refit(x, x, margin_m, par);
}

template <int K>
void KDopBvh<K>::refit(ConstRefX3 x0, ConstRefX3 x1, double margin_m, const Parallelism& par) {
    m_refit_seconds = 0.0;
    ScopedTimer timer(m_refit_seconds);
    check_positions(x0, "x0");
    check_positions(x1, "x1");
    if (!(margin_m >= 0.0)) throw std::invalid_argument("KDopBvh::refit: margin_m must be >= 0.");
    m_margin = margin_m;
    // One product per axis, stored: every leaf subtracts the same rounded value, in double before
    // its outward rounding to float (and the numpy reference in the tests can reproduce it bit for bit).
    std::array<double, K / 2> grow;
    constexpr auto len = KDop<K>::axis_lengths();
    for (int a = 0; a < K / 2; ++a) grow[a] = margin_m * len[a];

    auto refit_node = [&](Index id) {
        const Node& n = m_nodes[id];
        Volume& v = m_volumes[id];
        if (n.is_leaf()) {
            // Min and max are exact, so these are the six corner positions' exact bounds, grown in
            // double and rounded outwards to the stored float once.
            const VertexBounds& a = m_vertex_volumes[m_triangles(n.triangle, 0)];
            const VertexBounds& b = m_vertex_volumes[m_triangles(n.triangle, 1)];
            const VertexBounds& c = m_vertex_volumes[m_triangles(n.triangle, 2)];
            std::array<double, K / 2> lo, hi;
            for (int i = 0; i < K / 2; ++i) {
                lo[i] = std::min(a.lo[i], std::min(b.lo[i], c.lo[i]));
                hi[i] = std::max(a.hi[i], std::max(b.hi[i], c.hi[i]));
            }
            v.assign_inflated(lo, hi, grow);
        } else {
            Volume merged = m_volumes[n.left];
            merged.extend(m_volumes[n.right]);
            v = merged;
        }
    };
    m_vertex_volumes.resize(static_cast<size_t>(m_num_vertices));
    parallel_for(m_num_vertices, refit_team(par), [&](Index i0, Index i1) {
        for (Index i = i0; i < i1; ++i) {
            const auto p = Volume::project(Vec3(x0.row(i).transpose()));
            const auto q = Volume::project(Vec3(x1.row(i).transpose()));
            VertexBounds& v = m_vertex_volumes[i];
            for (int a = 0; a < K / 2; ++a) {
                v.lo[a] = std::min(p[a], q[a]);
                v.hi[a] = std::max(p[a], q[a]);
            }
        }
    });
    // Subtrees on the team (one parallel region instead of one per tree level, which did not scale:
    // the levels near the top are too small to split), then the top levels serially.
    for_each_node_bottom_up(par, refit_node);
}

template class KDopBvh<18>;
template class KDopBvh<26>;

}  // namespace muslin
