#pragma once
#include <vector>

#include "muslin/collision/broad_phase/bvh.hpp"
#include "muslin/collision/narrow_phase/mesh_primitives.hpp"
#include "muslin/collision/broad_phase/traversal.hpp"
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

enum class DetectionMode {
    proximity,   ///< distance <= thickness_m at positions x0
    continuous,  ///< first contact within thickness_m over the step x0 -> x1 (ccd.hpp)
};

struct DetectionSettings {
    DetectionMode mode = DetectionMode::proximity;
    double thickness_m = 1e-3;
    TraversalSettings traversal;
    /// Which leaf tests run: vertices of the first mesh vs triangles of the second (vt), vertices
    /// of the second vs triangles of the first (tv; self passes fold these into vt) and edge pairs
    /// (ee).  A response that uses only some lists skips the cost of the others.
    bool vertex_triangle = true, triangle_vertex = true, edge_edge = true;
};

/// Cost of a detection pass (paper sec. 6.2: coll_handling and its parts; refit is timed by the
/// caller, who owns the refit).
struct DetectionStats {
    TraversalStats traversal;              ///< includes the leaf tests' time: they run inside the traversal tasks
    std::int64_t vertex_triangle_tests = 0;
    std::int64_t edge_edge_tests = 0;
    double sort_seconds = 0.0;             ///< merging and sorting the per-thread contact lists
};

/// Sorts each list of `contacts` by its index pair and drops repeated pairs (the first of equal
/// pairs stays: passes that find a pair twice compute identical values for it).
void sort_contacts(ContactSet& contacts);

/// One mesh as a detection pass sees it: its primitives, its hierarchy (refitted by the caller with
/// margin >= thickness_m / 2: statically at x0 for proximity, swept x0 -> x1 for continuous) and
/// positions #V x 3 (x1 is read only in continuous mode).
template <int K>
struct CollisionMeshView {
    const MeshPrimitives& primitives;
    const KDopBvh<K>& bvh;
    ConstRefX3 x0;
    ConstRefX3 x1;
};

/// Contacts between two meshes (e.g. cloth against collider).
template <int K>
ContactSet detect_contacts(const CollisionMeshView<K>& a, const CollisionMeshView<K>& b, const DetectionSettings& settings,
                           WorkEstimate& estimate, DetectionStats* stats = nullptr);

/// Contacts of a mesh with itself; primitives sharing a vertex are never tested, nor are triangle
/// pairs sharing a vertex (culled in the traversal).
template <int K>
ContactSet detect_self_contacts(const CollisionMeshView<K>& a, const DetectionSettings& settings, WorkEstimate& estimate,
                                DetectionStats* stats = nullptr);

/// The leaf tests of detect_self_contacts on given candidate triangle pairs (f < g sharing no
/// vertex, e.g. a traversal's candidate_pairs_self), in parallel over the list: for re-testing
/// a few pairs after a small change of the positions without a traversal.
template <int K>
ContactSet detect_self_contacts_in(const CollisionMeshView<K>& a, const std::vector<TrianglePair>& candidates,
                                   const DetectionSettings& settings, DetectionStats* stats = nullptr);

}  // namespace muslin
