#pragma once
#include <vector>

#include "muslin/common/types.hpp"

namespace muslin {

/// Vertex `vertex` of one mesh against triangle `triangle` of the other (or the same) mesh.
/// Proximity passes fill distance (toi = 0); continuous passes fill toi in [0, 1] and the distance
/// at toi.  weights: barycentric weights of the triangle's closest point; normal: unit, from the
/// triangle towards the vertex (for CCD: the side the vertex came from).
struct VertexTriangleContact {
    Index vertex = -1;
    Index triangle = -1;
    double distance = 0.0;
    double toi = 0.0;
    Vec3 weights = Vec3::Zero();
    Vec3 normal = Vec3::UnitZ();
};

/// Edge `edge_a` against edge `edge_b` (ids into MeshPrimitives::edges()); weights (s, t) along
/// each edge from its lower to its higher vertex id; normal from edge_b towards edge_a.
struct EdgeEdgeContact {
    Index edge_a = -1;
    Index edge_b = -1;
    double distance = 0.0;
    double toi = 0.0;
    Vec2 weights = Vec2::Zero();
    Vec3 normal = Vec3::UnitZ();
};

/// Contacts of one detection pass, each list sorted by its index pair and free of duplicates, so a
/// pass's result is independent of thread count, strategy and task order.
struct ContactSet {
    std::vector<VertexTriangleContact> vt;  ///< vertex of the first mesh, triangle of the second
    std::vector<VertexTriangleContact> tv;  ///< vertex of the second mesh, triangle of the first (empty for self)
    std::vector<EdgeEdgeContact> ee;        ///< edge of the first, edge of the second (self: edge_a < edge_b)
};

/// Sorts each list of `contacts` by its index pair and drops repeated pairs (the first of equal
/// pairs stays: passes that find a pair twice compute identical values for it).
void sort_contacts(ContactSet& contacts);

/// Merges `more` into `into`, both as sort_contacts leaves them: the union, sorted by index pair,
/// without repeated pairs (into's copy stays).
void merge_sorted_contacts(ContactSet& into, const ContactSet& more);

}  // namespace muslin
