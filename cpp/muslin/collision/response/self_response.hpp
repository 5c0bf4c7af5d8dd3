#pragma once
#include <algorithm>
#include <array>
#include <vector>

#include "muslin/collision/broad_phase/bvh.hpp"
#include "muslin/collision/broad_phase/shared_cloth_bvh.hpp"
#include "muslin/collision/broad_phase/traversal.hpp"
#include "muslin/collision/narrow_phase/detector.hpp"
#include "muslin/collision/narrow_phase/mesh_primitives.hpp"
#include "muslin/collision/response/collision_stats.hpp"
#include "muslin/collision/response/contact_coloring.hpp"
#include "muslin/collision/response/diagonal_term.hpp"
#include "muslin/collision/response/self_collision_settings.hpp"
#include "muslin/common/coupling_term.hpp"
#include "muslin/model/scene_model.hpp"

namespace muslin {

/// How the fail-safe moves a rigid impact zone holding a vertex in collider contact (and no pinned
/// vertex): held at x0, or sliding with its contact members' mean velocity.
enum class AnchoredZones { held, sliding };

/// Cloth-cloth response for all cloths of a scene (one hierarchy over all their triangles, so
/// contacts between different cloths are handled like self contacts), after Bridson, Fedkiw,
/// Anderson 2002 (BFA02) sec. 7.2-7.4.  The stages, with ContactResponse's names and signatures:
/// Every impulse of stages 1 and 2 carries Coulomb friction between the two cloths
/// (SceneModel::friction_between; frictionless unless both cloths have a friction of their own).
/// Contact distance per cloth (issue 14): a cloth may keep a smaller distance than the settings'
/// (ClothDesc::self_contact_distance_m); a pair keeps the mean of its two cloths' (pair_distance),
/// detection runs at the settings' (the largest) and drops the pairs beyond their own; the CCD
/// thickness stays ccd_thickness_fraction times the settings' distance.
///   1. detect_proximity (before the solve): proximity at x0 (vertex-triangle and edge-edge,
///      triangles sharing a vertex culled) within contact_distance_m plus the landing band, less
///      the pairs already that close at rest (self_rest_close.cpp).  add_penalty_terms
///      (self_penalty.cpp): each pair within the distance, or about to come within it, becomes a
///      contact spring, an approach damper and a Coulomb friction damper in the implicit step, like
///      the collider's (paper sec. 3.2), so resting contact is a force balance in the solve.
///      apply_repulsion (after the solve, before CCD): velocity impulses on the candidate motion
///      (BFA02 sec. 7.2): each pair's relative normal velocity within the distance is raised to
///      repulsion_rate * overlap / h.  As in BFA02 they act on the candidate velocities, not on v0.
///      With the springs on, the overlap a resting layer's springs hold (g h^2 / penalty_stiffness)
///      is theirs: only what lies deeper is repelled.
///   2. apply_impulses (after the solve, self_impulses.cpp): CCD x0 -> x1, inelastic stopping
///      impulses, re-detected impulse_iterations times.
///   3. apply_fail_safe (self_impact_zones.cpp): rigid impact zones (BFA02 sec. 7.4) iterated until
///      CCD finds nothing or zone_iterations pass, then every free vertex of a remaining impact is
///      frozen at x0, repeated until nothing is left (x0 was intersection-free, so the limit is too).
/// The springs couple four vertices (off-diagonal blocks outside the matrix's fixed pattern): the
/// solve's operator applies their Hessian exactly (CouplingTerms, linalg/stencil_couplings.hpp)
/// while the matrix, which the preconditioner is built from, carries a diagonal that dominates it
/// (self_penalty.cpp); forces and their product with v0 are exact and equal and opposite.  With
/// the impulses alone (self_contact_stiffness 0) a layer resting on another never came to rest:
/// docs/benchmarks.md, "Cloth-cloth contact springs in the step".
/// Impulses are applied as Gauss-Seidel over colors of the detector's sorted contacts (contacts of
/// one color share no free vertex and are applied in parallel; ContactColoring), and zones are built
/// and averaged in vertex order, so results do not depend on threads or task order.
/// An impulse j on a pair with weights w (relative velocity sum_i w_i v_i) changes v_i by
/// w_i j / m_i n; pinned vertices have 1 / m = 0 and are never moved.
class SelfContactResponse final {
public:
    /// `bvh`: the scene's one cloth hierarchy (shared with the collider response), kept by reference;
    /// its margins must be at least half of this response's proximity and CCD thicknesses.
    /// `landing_band_m`: proximity is detected this far beyond the contact distance, so that the
    /// contact springs (add_penalty_terms) catch a pair that one step's motion brings inside it.
    SelfContactResponse(const SceneModel& model, const SelfCollisionSettings& settings, SharedClothBvh& bvh,
                        double landing_band_m = 0.0);

    /// Proximity at x0 (before the solve) of the step of length h from velocities v0; the pairs are
    /// kept for apply_repulsion() and add_penalty_terms().
    void detect_proximity(const MatX3& x0, const MatX3& v0, double h, const Parallelism& par, CollisionStats& stats);
    /// Contact springs and dampers of the pairs found at x0 (self_penalty.cpp): terms on the implicit
    /// step's diagonal blocks, and each spring's coupling of its four vertices (rows: user vertices)
    /// for the solve's operator, whose lumped part is in those diagonal terms; none when
    /// penalty_stiffness is 0.
    void add_penalty_terms(const MatX3& v0, const Vec3& gravity, double h, std::vector<DiagonalTerm>& terms,
                           std::vector<CouplingTerm>& couplings, CollisionStats& stats) const;
    /// Whether add_penalty_terms has anything to add this step (springs on and pairs found).
    bool has_penalty_terms() const { return springs_on() && !m_proximity.empty(); }
    /// Repulsion impulses on the solved (candidate) motion x0 -> x1 for the pairs found at x0 (with
    /// the springs on, only for the overlap beyond a resting layer's sink under `gravity`).
    void apply_repulsion(const MatX3& x0, MatX3& x1, MatX3& v1, double h, const Vec3& gravity, const Parallelism& par,
                         CollisionStats& stats);
    /// Stopping impulses on the solved state; true when a CCD pass found nothing (x1 is then known
    /// to be crossing-free).
    bool apply_impulses(const MatX3& x0, MatX3& x1, MatX3& v1, double h, const Parallelism& par, CollisionStats& stats);
    /// `on_collider` (#V, may be null): vertices in contact with a collider this step.  A zone holding
    /// one is anchored (colliders are infinite mass too): a rigid rotation of the zone could carry
    /// it into the collider.  `held`: its free vertices stay at x0, like a zone holding a pinned
    /// vertex.  `sliding`: it translates with the mean velocity of its members on the collider (no
    /// approach to it after the collider response), so cloth sliding on a collider keeps sliding.
    void apply_fail_safe(const MatX3& x0, MatX3& x1, MatX3& v1, double h, const Parallelism& par, CollisionStats& stats,
                         const std::vector<char>* on_collider = nullptr, AnchoredZones anchored = AnchoredZones::held);

private:
    struct Stencil {
        std::array<Index, 4> vertex;
        std::array<double, 4> weight;
        Vec3 normal;    ///< unit; positive relative normal velocity separates
        double distance;
        double friction = 0.0;  ///< Coulomb coefficient of the two cloths (SceneModel::friction_between)
        double contact_distance = 0.0;  ///< the pair's cloth-cloth contact distance (pair_distance)
        /// Proximity only: the fraction of a contact spring the pair carries (add_penalty_terms).
        /// 0 for a vertex-triangle pair that is not the closest feature of its sheet, fading towards
        /// the ends of either edge for an edge-edge pair.
        double spring_share = 1.0;
        Index triangle = -1;  ///< the triangle of a vertex-triangle pair (-1: edge-edge)
    };
    bool springs_on() const { return m_settings.penalty_stiffness > 0.0; }
    /// Whether a barycentric or edge parameter lies strictly inside its feature (not on its boundary).
    static bool is_inside_feature(double w) { return w > 0.0 && w < 1.0; }
    /// Whether a pair's closest points lie inside both features (a triangle's interior, the
    /// interiors of both edges), not on a boundary where the normal tilts.
    static bool is_face_on(const Stencil& s);
    /// Sets each proximity pair's spring_share (one spring per surface sheet near a vertex).
    void assign_spring_shares(const MatX3& x0, std::vector<Stencil>& out, const Parallelism& par) const;
    /// Each cloth's contact distance: its own (ClothDesc::self_contact_distance_m) or the settings'.
    std::vector<double> m_cloth_distance;
    bool m_uniform_distance = true;  ///< every cloth at the settings' distance
    /// Contact distance of a pair of cloths: the mean of the two cloths' (a cloth with itself: its own).
    double pair_distance(Index vertex_a, Index vertex_b) const {
        const Index a = m_model.cloth_of_vertex(vertex_a), b = m_model.cloth_of_vertex(vertex_b);
        return a == b ? m_cloth_distance[a] : 0.5 * (m_cloth_distance[a] + m_cloth_distance[b]);
    }
    /// A median rest edge shorter than contact_distance_m / kMaxContactPerEdge is refused.
    static constexpr double kMaxContactPerEdge = 10.0;
    /// Throws std::invalid_argument when the mesh is far finer than the contact distance.
    void check_edge_lengths() const;
    /// Vertex-triangle and edge-edge pairs sharing no vertex that the traversal never tests (see
    /// m_culled_vt), in a fixed order.
    void find_culled_pairs();
    /// Pairs within contact_distance_m in the rest shape: neighbours, not contacts.
    void find_rest_close_pairs();
    void detect(const MatX3& x0, const MatX3& x1, bool continuous, const Parallelism& par, std::vector<Stencil>& out,
                CollisionStats& stats);
    ContactSet detect_incremental(const CollisionMeshView<Bvh::k>& view, const DetectionSettings& ds,
                                  DetectionStats& dstats) const;
    /// Applies the velocity changes `u` - (x1 - x0) / h to the free vertices' x1 and v1.
    void commit(const MatX3& x0, const MatX3& u, MatX3& x1, MatX3& v1, double h) const;
    /// Raises the stencil's relative normal velocity (of `u`) to at least `target`, with Coulomb
    /// friction (BFA02 sec. 7.2): the relative tangential velocity shrinks by at most the stencil's
    /// friction times the normal velocity change, never reversing; the velocity change of each
    /// participant is added to u.  False when nothing changed.
    bool push(const Stencil& s, double target, MatX3& u) const;
    /// push(stencils[c], targets[c], u) for every c, as Gauss-Seidel over colors of contacts that
    /// share no free vertex (ContactColoring): parallel within a color, the same bits for any
    /// thread count.
    void push_colored(const std::vector<const Stencil*>& stencils, const std::vector<double>& targets, MatX3& u,
                      const Parallelism& par, CollisionStats& stats);
    ContactColoring m_coloring;
    /// Sets each stencil's friction from its two sides' cloths (vertex 0: the vertex or first edge,
    /// vertex 3: the triangle or second edge).
    void assign_friction(std::vector<Stencil>& stencils) const;

    const SceneModel& m_model;
    SelfCollisionSettings m_settings;
    double m_landing_band = 0.0;  ///< proximity reaches this far beyond each pair's contact distance
    MeshPrimitives m_primitives;
    SharedClothBvh& m_shared_bvh;
    const Bvh& m_bvh;  ///< m_shared_bvh's tree
    std::vector<double> m_inverse_mass;  ///< 0 for pinned vertices
    std::vector<Stencil> m_proximity;    ///< this step's pairs within contact_distance_m at x0
    /// Vertex-triangle (vertex, triangle) and edge-edge (edge, edge) pairs that share no vertex but
    /// that the traversal never tests: every triangle pair holding them shares a vertex (e.g. a
    /// boundary vertex whose triangles all contain the neighbour a 2-ring triangle also holds).
    /// A fold within a 2-ring crosses exactly such pairs, so every pass tests them (detect_self_pairs).
    std::vector<std::array<Index, 2>> m_culled_vt, m_culled_ee;
    /// The culled pairs each stage tests (same order): proximity leaves out the rest-close ones,
    /// CCD the ones touching at rest (split once by find_rest_close_pairs).
    std::vector<std::array<Index, 2>> m_proximity_culled_vt, m_proximity_culled_ee, m_ccd_culled_vt, m_ccd_culled_ee;
    /// Pairs within contact_distance_m in the rest shape (sorted): neighbours, left out of the repulsion.
    std::vector<std::array<Index, 2>> m_rest_close_vt, m_rest_close_ee;
    bool rest_close_vt(Index v, Index f) const {
        return std::binary_search(m_rest_close_vt.begin(), m_rest_close_vt.end(), std::array<Index, 2>{v, f});
    }
    bool rest_close_ee(Index a, Index b) const {
        return std::binary_search(m_rest_close_ee.begin(), m_rest_close_ee.end(), std::array<Index, 2>{a, b});
    }
    /// Per triangle pair (f < g, sharing no vertex) its rest-close vertex-triangle and edge-edge
    /// pairs: proximity drops their contacts, so it leaves them out of the exact tests (half of a
    /// piled ribbon's proximity contacts were such in-plane neighbours, found and then dropped).
    FeaturePairMasks m_rest_neighbours;
    void find_rest_neighbours();
    /// The rest-close pairs within the CCD thickness at rest (sorted): touching features (an
    /// unwelded seam's duplicate vertices), left out of CCD too, so no stage sees them.
    std::vector<std::array<Index, 2>> m_rest_touching_vt, m_rest_touching_ee;
    bool rest_touching_vt(Index v, Index f) const {
        return std::binary_search(m_rest_touching_vt.begin(), m_rest_touching_vt.end(), std::array<Index, 2>{v, f});
    }
    bool rest_touching_ee(Index a, Index b) const {
        return std::binary_search(m_rest_touching_ee.begin(), m_rest_touching_ee.end(), std::array<Index, 2>{a, b});
    }
    /// How far beyond the contact distance an edge pair can matter over a step (DetectionSettings::
    /// vertex_reach): per vertex its fixed part (the band where pinned, set in the constructor; empty
    /// when every pair is tested to the band), and the step's velocities and 1.25 h for the rest.
    std::vector<double> m_approach_reach;
    MatX3 m_approach_velocities;
    double m_approach_time = 0.0;
    void set_approach_reach(const MatX3& v0, double h);
    WorkEstimate m_proximity_estimate, m_ccd_estimate;
    /// The CCD passes of one step (impulses, zones, freezing) move few vertices each.  A pass
    /// after the first in a step (same x0) re-tests only triangle pairs with a vertex whose x1
    /// changed since the previous pass, found by querying those triangles' volumes against the
    /// refitted tree, and keeps the previous pass's contacts among unchanged vertices (a leaf
    /// test depends only on its vertices' x0 and x1): the same contacts as a full traversal.
    bool m_ccd_valid = false;
    MatX3 m_ccd_x0, m_ccd_x1;  ///< positions the previous CCD pass tested
    ContactSet m_ccd_last;     ///< its traversal's contacts (culled pairs are re-tested every pass)
};

}  // namespace muslin
