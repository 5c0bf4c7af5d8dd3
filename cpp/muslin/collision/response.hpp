#pragma once
#include <array>
#include <memory>
#include <vector>

#include "muslin/collision/collider.hpp"
#include "muslin/collision/detector.hpp"
#include "muslin/collision/traversal.hpp"
#include "muslin/sim/implicit_euler.hpp"

namespace muslin {

/// Controls of the cloth-vs-collider response (Bridson, Fedkiw, Anderson 2002, adapted to one
/// linearized implicit step per substep as in the paper, sec. 3.2).
struct CollisionSettings {
    /// Penalty spring per proximity contact: k = penalty_stiffness * m / h^2 (m the vertex mass, h the
    /// step).  A vertex resting under its own weight sinks g h^2 / penalty_stiffness into the
    /// thickness layer (17 um at 10 and h = 1/240 s); draped cloth concentrates the weight of its
    /// hanging parts on a few contacts, which 1 was measured to be too soft for (a 0.6 m cotton
    /// sheet over a 0.2 m sphere sank through 5 mm of thickness to 0.02 mm from the surface).
    double penalty_stiffness = 10.0;
    /// Cap of the tangential friction damping while sticking, in units of m / h: a vertex held by
    /// static friction creeps at (tangential acceleration) * h / stick_damping.
    double stick_damping = 1000.0;
    /// Geometric (CCD) thickness as a fraction of each collider's thickness_m: impacts are plane
    /// crossings within this distance of a collider triangle.
    double ccd_thickness_fraction = 0.1;
    /// Passes of stopping impulses, each re-running CCD on the corrected motion, before the fail-safe.
    int impulse_iterations = 4;
    /// Split strategy, seed and work threshold of the BVH traversals (paper sec. 5; threads are
    /// the simulator's).  Results do not depend on them, only the time does.
    TraversalSettings traversal;

    void validate() const;
};

/// Cost and outcome of one step's collision handling (paper sec. 6.2: coll_handling and its parts).
struct CollisionStats {
    double refit = 0.0, traversal = 0.0, response = 0.0;
    int contacts = 0;           ///< proximity contacts taken into the implicit step
    int impacts = 0;            ///< CCD impacts found after the solve (first pass)
    int impulse_passes = 0;     ///< CCD passes that found impacts and applied impulses
    int projected = 0;          ///< fail-safe: vertices projected back in front of a collider face
    int frozen = 0;             ///< fail-safe: vertices held at their start position (moved with the collider)
    int self_contacts = 0;      ///< cloth-cloth proximity pairs repelled before the solve
    int self_impacts = 0;       ///< cloth-cloth CCD impacts after the solve (first pass)
    int impact_zones = 0;       ///< rigid impact zones of the fail-safe (last zone pass)
    int self_frozen = 0;        ///< cloth-cloth fail-safe: vertices held at x0
    /// Traversal work of the step's passes: BV and leaf tests, OpenMP tasks, and for the full
    /// traversals that had a previous pass's estimate, the estimated and actual work (paper Fig. 2).
    std::int64_t bv_tests = 0, leaf_tests = 0, tasks = 0, estimated_work = 0, estimated_actual = 0;
    double total() const { return refit + traversal + response; }
    /// Adds one detection pass's time and work.
    void add(const DetectionStats& d) {
        traversal += d.traversal.seconds + d.sort_seconds;
        bv_tests += d.traversal.bv_tests;
        leaf_tests += d.traversal.leaf_tests;
        tasks += d.traversal.tasks;
        if (d.traversal.estimated_work > 0) {
            estimated_work += d.traversal.estimated_work;
            estimated_actual += d.traversal.actual_work;
        }
    }
};

/// Cloth-vs-collider response for one scene: the cloth hierarchy over all cloths' triangles, the
/// colliders, and the two per-step phases.
///   1. penalty_terms (before the solve): proximity at x0, cloth vertex vs collider triangle,
///      collider vertex vs cloth triangle and cloth edge vs collider edge, within the collider's
///      thickness.  Each contact becomes a
///      spring along its normal, a damper on approaching normal velocity and a Coulomb-limited
///      tangential damper, all on the cloth vertex's diagonal block (k n n^T, c (I - n n^T): the
///      matrix stays SPD and its pattern is unchanged).
///   2. resolve_impacts (after the solve): CCD of x0 -> x1 (cloth vertex vs collider triangle,
///      collider vertex vs cloth triangle, cloth edge vs collider edge), inelastic stopping impulses
///      with friction, repeated on the corrected motion; then the fail-safe (see response.cpp).
/// Contacts are merged and applied per vertex in sorted order, so results do not depend on the
/// thread count or on task order.
class ContactResponse final {
public:
    ContactResponse(const SceneModel& model, const std::vector<ColliderDesc>& colliders, const CollisionSettings& settings);

    bool empty() const { return m_colliders.empty(); }
    Index num_colliders() const { return static_cast<Index>(m_colliders.size()); }
    Collider& collider(Index i);
    const Collider& collider(Index i) const { return *m_colliders.at(i); }

    /// Positions colliders for the step covering [w0, w1] of the current frame and refits them.
    void begin_step(double w0, double w1, const Parallelism& par, CollisionStats& stats);
    void end_frame();

    /// Proximity at (x0, v0) (user order) -> one term per touched free vertex, sorted by vertex.
    /// gravity (m/s^2) predicts the tangential velocity that friction decides sticking on.
    void penalty_terms(const MatX3& x0, const MatX3& v0, const Vec3& gravity, double h, const Parallelism& par,
                       std::vector<DiagonalTerm>& terms, CollisionStats& stats);
    /// Corrects the solved end-of-step state (x1, v1) so no free cloth vertex crosses a collider.
    void resolve_impacts(const MatX3& x0, MatX3& x1, MatX3& v1, double h, const Parallelism& par, CollisionStats& stats);

private:
    /// A CCD impact of a cloth point with a collider point (BFA02 sec. 7.1, the collider has
    /// infinite mass).  kind 0: cloth vertex vs collider triangle; 1: collider vertex vs cloth
    /// triangle; 2: cloth edge vs collider edge.  The cloth point is sum_i weight[i] x[cloth[i]]
    /// (unused slots: vertex -1, weight 0); normal: unit, the direction the cloth point must move to
    /// separate.
    struct Impact {
        int kind;
        Index collider, other;  ///< the collider triangle / vertex / edge
        std::array<Index, 3> cloth;
        std::array<double, 3> weight;
        Vec3 collider_weights;  ///< kind 0: barycentric on the collider triangle; 2: (u, -, -) along the edge
        Vec3 normal;
    };
    /// Cloth (hierarchy as last refitted, positions x0 -> x1) against collider c; adds the pass's
    /// time and work to stats.
    ContactSet detect(Index c, const MatX3& x0, const MatX3& x1, DetectionMode mode, double thickness,
                      WorkEstimate& estimate, const Parallelism& par, CollisionStats& stats) const;
    /// Velocity of the impact's collider point over the step of length h.
    Vec3 collider_point_velocity(const Impact& k, double h) const;
    /// Adds to the rows of `values` (velocities or positions) of the impact's free cloth vertices
    /// changes d_i = (w_i / m_i) / sum_j (w_j^2 / m_j) * change, so that the cloth point changes by
    /// sum w_i d_i = change (BFA02's weighting); false if every vertex is pinned.
    bool spread_point_change(const Impact& k, const Vec3& change, MatX3& values) const;
    void detect_impacts(const MatX3& x0, const MatX3& x1, const Parallelism& par, std::vector<Impact>& out,
                        CollisionStats& stats);

    const SceneModel& m_model;
    CollisionSettings m_settings;
    MeshPrimitives m_cloth_primitives;
    Bvh m_cloth_bvh;
    std::vector<std::unique_ptr<Collider>> m_colliders;
    std::vector<WorkEstimate> m_proximity_estimate, m_ccd_estimate;  ///< one per collider
};

}  // namespace muslin
