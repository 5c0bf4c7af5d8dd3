#pragma once
#include <array>

#include "muslin/common/types.hpp"

namespace muslin {

/// Closest points between a point and a triangle.  q = w[0] a + w[1] b + w[2] c is the closest
/// point on the triangle (w >= 0, sum 1), distance = |p - q| in metres, normal the unit vector from
/// q to p (the triangle's unit normal, towards p's side, when p lies on the triangle).  Degenerate
/// (zero-area) triangles are handled as their three edges.
struct PointTriangleProximity {
    double distance = 0.0;
    Vec3 weights = Vec3::Zero();
    Vec3 normal = Vec3::UnitZ();
};

/// Closest points between segments p0p1 and q0q1: pa = (1 - s) p0 + s p1, pb = (1 - t) q0 + t q1 with
/// weights = (s, t) in [0, 1]^2, distance = |pa - pb|, normal the unit vector from pb to pa (when
/// they touch: the segments' common normal, or any unit vector perpendicular to both when they are
/// parallel).  Parallel overlapping segments have a whole interval of closest pairs; the middle of
/// the overlap is returned, so the result is symmetric and stable under tiny rotations.
struct EdgeEdgeProximity {
    double distance = 0.0;
    Vec2 weights = Vec2::Zero();
    Vec3 normal = Vec3::UnitZ();
    bool parallel = false;
};

PointTriangleProximity point_triangle_proximity(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c);

EdgeEdgeProximity edge_edge_proximity(const Vec3& p0, const Vec3& p1, const Vec3& q0, const Vec3& q1);

/// Whether one of triangles a and b lies wholly beyond the other's plane, farther than gap_m from
/// it: then no point of the two is within gap_m of the other (each lies in its own plane), so no
/// vertex-triangle or edge-edge pair of theirs is.  The cheap whole-pair cull before a proximity
/// pass's feature tests: a cloth triangle above a collider's within the volumes' reach, but
/// tilted or lifted off it.  False for a degenerate (zero-area) triangle's plane.
bool triangles_beyond_planes(const std::array<Vec3, 3>& a, const std::array<Vec3, 3>& b, double gap_m);

namespace detail {
/// Any unit vector perpendicular to u (u need not be normalised; returns +z for u = 0).
Vec3 any_perpendicular(const Vec3& u);
}  // namespace detail

}  // namespace muslin
