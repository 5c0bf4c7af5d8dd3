#pragma once
#include <array>
#include <memory>
#include <vector>

#include "muslin/collision/broad_phase/bvh.hpp"
#include "muslin/collision/broad_phase/shared_cloth_bvh.hpp"
#include "muslin/collision/collider.hpp"
#include "muslin/collision/narrow_phase/detector.hpp"
#include "muslin/collision/narrow_phase/mesh_primitives.hpp"
#include "muslin/collision/response/collision_settings.hpp"
#include "muslin/collision/response/collision_stats.hpp"
#include "muslin/collision/response/contact_coloring.hpp"
#include "muslin/collision/response/diagonal_term.hpp"
#include "muslin/model/scene_model.hpp"

namespace muslin {

/// Cloth-vs-collider response for one scene: the cloth hierarchy over all cloths' triangles, the
/// colliders, and the per-step stages (Bridson, Fedkiw, Anderson 2002, BFA02, adapted to the
/// paper's one linearized implicit step per substep, sec. 3.2).  Each stage lives in its own file:
///   1. detect_proximity + add_penalty_terms (before the solve, collider_penalty.cpp): proximity
///      at x0 (cloth vertex vs collider triangle, collider vertex vs cloth triangle, cloth edge vs
///      collider edge) within the collider's contact distance; each contact becomes a spring along
///      its normal, a damper on approaching normal velocity and a Coulomb-limited tangential
///      damper, all on the cloth vertex's diagonal block (k n n^T, c (I - n n^T): the matrix stays
///      SPD and its pattern is unchanged).
///   2. apply_impulses (after the solve, collider_impulses.cpp): CCD of x0 -> x1, stopping
///      impulses with friction that let the cloth approach to the contact distance and no further,
///      repeated on the corrected motion.
///   3. apply_fail_safe (collider_fail_safe.cpp): projection out of the collider, then holding.
/// Contacts are merged and applied per vertex in sorted order, so results do not depend on the
/// thread count or on task order.  SelfContactResponse has the same stages and signatures.
class ContactResponse final {
public:
    /// `cloth_bvh`: the scene's one cloth hierarchy (shared with the cloth-cloth response), kept by reference.
    ContactResponse(const SceneModel& model, const std::vector<ColliderDesc>& colliders, const CollisionSettings& settings,
                    SharedClothBvh& cloth_bvh);

    bool empty() const { return m_colliders.empty(); }
    Index num_colliders() const { return static_cast<Index>(m_colliders.size()); }
    Collider& collider(Index i);
    const Collider& collider(Index i) const { return *m_colliders.at(i); }

    /// Positions colliders for the step covering [w0, w1] of the current frame and refits them.
    void begin_step(double w0, double w1, const Parallelism& par, CollisionStats& stats);
    void end_frame();

    /// Proximity at x0 (user order), kept for add_penalty_terms.
    void detect_proximity(const MatX3& x0, const Parallelism& par, CollisionStats& stats);
    /// Appends one term per touched free vertex, sorted by vertex, for the contacts found at (x0, v0).
    /// gravity (m/s^2) predicts the tangential velocity that friction decides sticking on.
    void add_penalty_terms(const MatX3& v0, const Vec3& gravity, double h, std::vector<DiagonalTerm>& terms,
                           CollisionStats& stats);
    /// Stopping impulses on the solved state (x1, v1); true when a CCD pass found no impact (x1 is
    /// then known to be crossing-free and the fail-safe has nothing to do).
    bool apply_impulses(const MatX3& x0, MatX3& x1, MatX3& v1, double h, const Parallelism& par, CollisionStats& stats);
    /// Moves whatever still crosses a collider out of it, so no free cloth vertex crosses one.
    void apply_fail_safe(const MatX3& x0, MatX3& x1, MatX3& v1, double h, const Parallelism& par, CollisionStats& stats);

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
    /// Cloth (hierarchy as last refitted, positions x0 -> x1) against collider c, by a traversal or,
    /// given `only`, on those feature pairs alone; adds the pass's time and work to stats.
    ContactSet detect(Index c, const MatX3& x0, const MatX3& x1, DetectionMode mode, double thickness,
                      WorkEstimate& estimate, const Parallelism& par, CollisionStats& stats,
                      const FeaturePairs* only = nullptr) const;
    /// CCD of x0 -> x1 against every collider: the impacts on free cloth vertices, sorted.
    void detect_impacts(const MatX3& x0, const MatX3& x1, const Parallelism& par, std::vector<Impact>& out,
                        CollisionStats& stats);
    /// The impact's cloth point in `values` (positions or velocities).
    static Vec3 cloth_point(const Impact& k, const MatX3& values) {
        Vec3 p = Vec3::Zero();
        for (int q = 0; q < 3; ++q)
            if (k.cloth[q] >= 0) p += k.weight[q] * values.row(k.cloth[q]).transpose();
        return p;
    }
    /// Velocity of the impact's collider point over the step of length h.
    Vec3 collider_point_velocity(const Impact& k, double h) const;
    /// The impact's collider point at the collider's positions `x` (its x0() or x1()).
    Vec3 collider_point(const Impact& k, const MatX3& x) const;
    /// Adds to the rows of `values` (velocities or positions) of the impact's free cloth vertices
    /// changes d_i = (w_i / m_i) / sum_j (w_j^2 / m_j) * change, so that the cloth point changes by
    /// sum w_i d_i = change (BFA02's weighting); false if every vertex is pinned.
    bool spread_point_change(const Impact& k, const Vec3& change, MatX3& values) const;

    const SceneModel& m_model;
    CollisionSettings m_settings;
    MeshPrimitives m_cloth_primitives;
    SharedClothBvh& m_cloth_bvh;
    std::vector<std::unique_ptr<Collider>> m_colliders;
    std::vector<WorkEstimate> m_proximity_estimate, m_ccd_estimate;  ///< one per collider
    std::vector<ContactSet> m_proximity;                             ///< this step's, one per collider
    /// Every pair the step's proximity pass found within each collider's contact distance (before
    /// the closest-feature choice), at cloth positions m_proximity_x0: a CCD pass whose motion
    /// cannot reach farther tests only these (detect_impacts).
    std::vector<FeaturePairs> m_proximity_pairs;
    MatX3 m_proximity_x0;
    ContactColoring m_coloring;  ///< apply_impulses' independent sets of impacts
};

}  // namespace muslin
