#pragma once
#include <array>
#include <vector>

#include "muslin/collision/broad_phase/bvh.hpp"
#include "muslin/collision/broad_phase/traversal_settings.hpp"
#include "muslin/common/parallel.hpp"
#include "muslin/common/types.hpp"

namespace muslin {

/// A triangle pair of a cloth that intersects itself (collider == -1, other = a cloth triangle
/// sharing no vertex with `cloth`, cloth < other) or collider `collider` (other = its triangle).
struct IntersectingPair {
    Index cloth = -1;
    Index other = -1;
    Index collider = -1;
    bool operator==(const IntersectingPair& o) const {
        return cloth == o.cloth && other == o.other && collider == o.collider;
    }
};

/// One proper edge-triangle crossing: the edge (v0, v1) passes through triangle `triangle` at
/// `point`.  cloth_edge: the edge is the cloth's (the triangle is a cloth triangle when collider ==
/// -1, else collider `collider`'s); otherwise the edge is collider `collider`'s and the triangle the
/// cloth's.  edge_triangle: the triangle (of the same mesh as the edge) whose edge it is.  proper:
/// a proper crossing (edge_crosses_triangle); otherwise one through the triangle's boundary
/// (edge_meets_triangle), listed for cutting the cloth apart only.  pair: index of the intersecting
/// pair it belongs to, -1 for a boundary crossing of a pair that does not intersect.
struct EdgeCrossing {
    Index v0 = -1, v1 = -1;
    Index triangle = -1;
    Index edge_triangle = -1;
    Index collider = -1;
    bool cloth_edge = true;
    bool proper = true;
    Index pair = -1;
    Vec3 point = Vec3::Zero();
};

/// Every intersecting pair of one state (self pairs first, then collider pairs by collider index,
/// each block sorted) and the crossings that make them (in pair order).  The contour of Volino and
/// Magnenat-Thalmann 2006 is the union of the pairs' segments, whose endpoints are the crossings.
struct Intersections {
    std::vector<IntersectingPair> pairs;
    std::vector<EdgeCrossing> crossings;
    Index num_self() const;
    Index num_collider() const { return static_cast<Index>(pairs.size()) - num_self(); }
    bool empty() const { return pairs.empty(); }
};

/// A static triangle mesh the cloth must not intersect (positions fixed while untangling).
struct UntangleObstacle {
    MatX3 vertices;
    MatX3i triangles;
};

/// Finds the intersecting triangle pairs of a cloth, with itself and with static obstacles, by the
/// k-DOP hierarchies (broad phase) and the float proper-crossing test (narrow phase).  The obstacle
/// hierarchies are built once; the cloth's is refitted on each call.  Output order does not
/// depend on the thread count.
class IntersectionFinder final {
public:
    IntersectionFinder(ConstRefX3 cloth_vertices, const MatX3i& cloth_triangles,
                       const std::vector<UntangleObstacle>& obstacles);

    Intersections find(ConstRefX3 x, bool self_collision, const Parallelism& par);

    const MatX3i& cloth_triangles() const { return m_triangles; }
    const std::vector<UntangleObstacle>& obstacles() const { return m_obstacles; }
    const Bvh& obstacle_bvh(Index i) const { return m_obstacle_bvhs[i]; }

private:
    MatX3i m_triangles;
    std::vector<UntangleObstacle> m_obstacles;
    Bvh m_cloth_bvh;
    std::vector<Bvh> m_obstacle_bvhs;
};

}  // namespace muslin
