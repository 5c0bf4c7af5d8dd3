#include "muslin/collision/untangle/intersection_finder.hpp"

#include <algorithm>

#include "muslin/collision/broad_phase/traversal.hpp"
#include "muslin/collision/broad_phase/work_estimate.hpp"
#include "muslin/collision/untangle/triangle_intersection.hpp"

namespace muslin {

Index Intersections::num_self() const {
    return static_cast<Index>(std::count_if(pairs.begin(), pairs.end(), [](const IntersectingPair& p) {
        return p.collider < 0;
    }));
}

IntersectionFinder::IntersectionFinder(ConstRefX3 cloth_vertices, const MatX3i& cloth_triangles,
                                       const std::vector<UntangleObstacle>& obstacles)
    : m_triangles(cloth_triangles), m_obstacles(obstacles), m_cloth_bvh(cloth_vertices, cloth_triangles) {
    m_obstacle_bvhs.reserve(obstacles.size());
    for (const auto& o : m_obstacles) m_obstacle_bvhs.emplace_back(o.vertices, o.triangles);
}

namespace {

std::array<Vec3, 3> corners(ConstRefX3 x, const MatX3i& t, Index f) {
    return {x.row(t(f, 0)).transpose(), x.row(t(f, 1)).transpose(), x.row(t(f, 2)).transpose()};
}

// Narrow phase of one candidate list: the tests run in parallel, each writing its own slot, and
// the hits are collected in candidate order, so the result is the same for any thread count.
void narrow_phase(const std::vector<TrianglePair>& candidates, ConstRefX3 xa, const MatX3i& ta, ConstRefX3 xb,
                  const MatX3i& tb, Index collider, const Parallelism& par, Intersections& out) {
    std::vector<TriangleIntersection> hits(candidates.size());
    parallel_for(static_cast<Index>(candidates.size()), par, [&](Index begin, Index end) {
        for (Index i = begin; i < end; ++i) {
            const auto& c = candidates[i];
            hits[i] = intersect_triangles(corners(xa, ta, c[0]), corners(xb, tb, c[1]));
        }
    }, 64);
    for (size_t i = 0; i < candidates.size(); ++i) {
        const TriangleIntersection& h = hits[i];
        if (h.count == 0) continue;
        const Index f = candidates[i][0], g = candidates[i][1];
        Index pair = -1;
        if (h.proper > 0) {
            pair = static_cast<Index>(out.pairs.size());
            out.pairs.push_back({f, g, collider});
        }
        for (int k = 0; k < h.count; ++k) {
            const LocalCrossing& lc = h.crossings[k];
            EdgeCrossing e;
            const MatX3i& te = lc.side == 0 ? ta : tb;
            const Index fe = lc.side == 0 ? f : g;
            e.v0 = te(fe, lc.edge);
            e.v1 = te(fe, (lc.edge + 1) % 3);
            e.triangle = lc.side == 0 ? g : f;
            e.edge_triangle = fe;
            e.proper = lc.proper;
            e.collider = collider;
            // Side 0 is always the cloth; side 1 is the cloth too for self pairs.
            e.cloth_edge = lc.side == 0 || collider < 0;
            e.pair = pair;
            e.point = lc.point;
            out.crossings.push_back(e);
        }
    }
}

}  // namespace

Intersections IntersectionFinder::find(ConstRefX3 x, bool self_collision, const Parallelism& par) {
    Intersections out;
    m_cloth_bvh.refit(x, 0.0, par);
    TraversalSettings settings;
    settings.threads = par.threads;
    if (self_collision) {
        WorkEstimate estimate;
        const auto candidates = candidate_pairs_self(m_cloth_bvh, settings, estimate);
        narrow_phase(candidates, x, m_triangles, x, m_triangles, -1, par, out);
    }
    for (size_t i = 0; i < m_obstacles.size(); ++i) {
        WorkEstimate estimate;
        const auto candidates = candidate_pairs(m_cloth_bvh, m_obstacle_bvhs[i], settings, estimate);
        narrow_phase(candidates, x, m_triangles, m_obstacles[i].vertices, m_obstacles[i].triangles,
                     static_cast<Index>(i), par, out);
    }
    return out;
}

}  // namespace muslin
