#pragma once
#include <array>
#include <vector>

#include "muslin/collision/broad_phase/bvh.hpp"
#include "muslin/collision/broad_phase/curvature_cull.hpp"
#include "muslin/collision/narrow_phase/contacts.hpp"
#include "muslin/collision/narrow_phase/mesh_primitives.hpp"
#include "muslin/collision/narrow_phase/feature_pair_masks.hpp"
#include "muslin/collision/broad_phase/traversal.hpp"
#include "muslin/common/types.hpp"

namespace muslin {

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
    /// Self passes only: normal cones and contours of the hierarchy's nodes (refitted for the same
    /// positions), so regions that cannot touch themselves are skipped (curvature_cull.hpp), with
    /// thickness_m as the contour clearance.  Null: every overlapping pair is tested.
    const CurvatureCull* curvature = nullptr;
    /// Self passes only: feature pairs of triangle pairs (f < g) left out of the exact tests, because
    /// the caller would drop their contacts anyway (e.g. rest neighbours).  Null: none.
    const FeaturePairMasks* skipped_pairs = nullptr;
    /// Proximity only, self passes: how far an edge-edge pair can matter, from its vertices'
    /// velocities (e.g. how far they can approach each other over the coming step).  An edge pair
    /// is reported only within min(thickness_m, reach_base_m + reach_time_s * the largest relative
    /// speed |v_i - v_j| of a vertex of one edge and one of the other + the largest vertex_reach of
    /// its vertices); a leaf pair whose triangles' boxes lie farther apart than that bound for
    /// their six vertices tests no edge pair.  Vertex-triangle pairs are all reported to
    /// thickness_m: a vertex's nearer pairs shade its farther ones (the response's spring shares).
    /// Null: thickness_m for every pair.
    const std::vector<double>* vertex_reach = nullptr;
    const MatX3* reach_velocities = nullptr;  ///< #V x 3, with vertex_reach
    double reach_base_m = 0.0, reach_time_s = 0.0;
};

/// Cost of a detection pass (paper sec. 6.2: coll_handling and its parts; refit is timed by the
/// caller, who owns the refit).
struct DetectionStats {
    TraversalStats traversal;              ///< includes the leaf tests' time: they run inside the traversal tasks
    std::int64_t vertex_triangle_tests = 0;
    std::int64_t edge_edge_tests = 0;
    std::int64_t filtered_tests = 0;       ///< of those, CCD pairs the conservative filters rejected (ccd_filter.hpp)
    double sort_seconds = 0.0;             ///< merging and sorting the per-thread contact lists
    std::int64_t skipped_pairs = 0;        ///< leaf pairs some of whose feature pairs settings.skipped_pairs left out
    std::int64_t separated_pairs = 0;      ///< proximity leaf pairs culled whole: one triangle beyond the other's plane (triangles_beyond_planes)
};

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

/// Feature pairs of two meshes a and b: (vertex of a, triangle of b), (vertex of b, triangle of a),
/// (edge of a, edge of b), as ContactSet's vt, tv and ee.
struct FeaturePairs {
    std::vector<std::array<Index, 2>> vt, tv, ee;
};

/// The leaf tests of given feature pairs of two meshes, as the traversal's leaf tests run them
/// (proximity at x0, or the CCD filter then CCD over x0 -> x1), in fixed blocks over
/// settings.traversal.threads, without a traversal.  Each list's contacts keep the pairs' order
/// (sorted pairs give sorted lists, as a traversal's).
template <int K>
ContactSet detect_pairs(const CollisionMeshView<K>& a, const CollisionMeshView<K>& b, const FeaturePairs& pairs,
                        const DetectionSettings& settings, DetectionStats* stats = nullptr);

/// The leaf tests of given (vertex, triangle) and (edge, edge) pairs of one mesh, as the traversal's
/// leaf tests run them (proximity at x0, or the CCD filter then CCD over x0 -> x1), in fixed blocks
/// over settings.traversal.threads: for pairs no traversal reaches (SelfContactResponse's 2-ring
/// pairs).  The contacts keep the pairs' order (vertex-triangle in vt, edge-edge in ee), not sorted.
template <int K>
ContactSet detect_self_pairs(const CollisionMeshView<K>& a, const std::vector<std::array<Index, 2>>& vertex_triangle,
                             const std::vector<std::array<Index, 2>>& edge_edge, const DetectionSettings& settings);

}  // namespace muslin
