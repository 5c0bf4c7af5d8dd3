#pragma once
#include <string>
#include <vector>

#include "muslin/collision/broad_phase/bvh.hpp"
#include "muslin/collision/narrow_phase/mesh_primitives.hpp"
#include "muslin/common/types.hpp"

namespace muslin {

/// A kinematic obstacle the cloth collides with (paper sec. 3.2; response after Bridson, Fedkiw,
/// Anderson 2002).  vertices: #V x 3 metres; triangles: #F x 3 indices into vertices (any soup, no
/// manifoldness needed).  contact_distance_m: distance kept between cloth vertices and the
/// collider's surface; friction: Coulomb coefficient mu between cloth and collider.
/// one_sided: only the front of each triangle (its winding's normal, (b - a) x (c - a)) repels
/// cloth: a cloth vertex within the contact distance behind a face is pushed out to its front, and
/// cloth crossing from behind passes (an open avatar mesh: cloth that got inside comes out).
struct ColliderDesc {
    MatX3 vertices;
    MatX3i triangles;
    double contact_distance_m = 0.005;
    double friction = 0.3;
    std::string name = "collider";
    bool one_sided = false;

    /// Throws std::invalid_argument naming the collider (`index` in the scene) and the fix.  The
    /// one check of a collider: Collider's constructor runs it with the collider's scene index.
    void validate(Index index) const;
};

/// One collider at run time: its primitives and hierarchy (built once) and its positions at the
/// start (x0) and end (x1) of the current step.  Static colliders keep x0 == x1 and are refitted
/// once; moving ones get new end positions through set_target() and are refitted per step.
class Collider final {
public:
    Collider(const ColliderDesc& desc, Index index);

    const std::string& name() const { return m_name; }
    double contact_distance() const { return m_contact_distance; }
    double friction() const { return m_friction; }
    bool one_sided() const { return m_one_sided; }
    /// Whether `normal` (the direction cloth is pushed) points to the front at a collider feature:
    /// kind 0 triangle, 1 vertex, 2 edge (the sum of its triangles' normals at x0).  Always true
    /// for a two-sided collider.
    bool pushes_to_front(int kind, Index feature, const Vec3& normal) const;
    /// Unit normal of triangle f's front at x0 (zero for a collapsed triangle).
    Vec3 front_normal(Index f) const;
    const MeshPrimitives& primitives() const { return m_primitives; }
    const Bvh& bvh() const { return m_bvh; }
    const MatX3& x0() const { return m_x0; }
    const MatX3& x1() const { return m_x1; }
    Index num_vertices() const { return static_cast<Index>(m_x0.rows()); }
    /// The largest displacement of a vertex over the current step, x0 -> x1 (0 at rest).
    double step_motion() const { return m_step_motion; }

    /// Positions at the end of the current frame (#V x 3); steps interpolate towards them linearly.
    void set_frame_target(const MatX3& x_end);
    /// Moves the step window to [frame start + w0, frame start + w1] of the frame's motion (w in
    /// [0, 1]) and refits the swept hierarchy with margin `margin_m` if anything moved or the margin
    /// changed.  Returns true if it refitted.
    bool begin_step(double w0, double w1, double margin_m, const Parallelism& par);
    /// Makes the end of the frame the new start (call after the frame's last step).
    void end_frame();
    /// Puts the collider at rest at `x` (#V x 3) at a frame boundary, as end_frame() leaves it
    /// (restoring a checkpoint).
    void restart_at(const MatX3& x);
    /// Velocity of the surface point with barycentric `weights` on triangle f over the step of
    /// length h (zero for a static collider).
    Vec3 velocity(Index f, const Vec3& weights, double h) const;
    /// Velocity of collider vertex v over the step of length h.
    Vec3 velocity_of_vertex(Index v, double h) const;
    /// True if edge `edge` (of primitives()) is a feature cloth can hang on, at x0: it bounds the
    /// surface or its two faces meet at more than ~10 degrees.  Across smoother edges the faces' own
    /// contacts keep cloth vertices at the contact distance, and an extra edge contact (its normal
    /// tilted towards the edge) only adds friction: a sheet on a two-triangle incline stopped
    /// sliding on the diagonal.
    bool is_sharp_edge(Index edge) const;
    /// True if edge `edge`'s two faces meet (at x0) convex as seen from point p, by any angle:
    /// where a cloth edge can cross the collider with both its vertices outside, because at first
    /// contact a segment's interior touches a polyhedron at a convex edge or vertex.  Coplanar
    /// faces make no such edge; unknown orientation (inconsistent winding) counts as convex.
    bool is_convex_edge_towards(Index edge, const Vec3& p) const;
    /// True if vertex v is a corner cloth can catch on as seen from point p: an edge of v bounds the
    /// surface, is sharp, or is convex towards p.  Elsewhere (a flat or concave neighbourhood) a
    /// cloth face first meets the surface at one of its own vertices or edges.
    bool is_convex_vertex_towards(Index v, const Vec3& p) const;

private:
    /// Area-weighted normal of triangle f at x0 (not normalized).
    Vec3 face_normal(Index f) const;

    std::string m_name;
    double m_contact_distance, m_friction;
    bool m_one_sided;
    MeshPrimitives m_primitives;
    Bvh m_bvh;
    MatX3 m_frame_start, m_frame_end;  ///< positions at the start and end of the current frame
    MatX3 m_x0, m_x1;                  ///< positions at the start and end of the current step
    bool m_moving = false;
    double m_step_motion = 0.0;
    double m_refit_margin = -1.0;
};

}  // namespace muslin
