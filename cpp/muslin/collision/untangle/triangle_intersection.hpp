#pragma once
#include <array>

#include "muslin/common/types.hpp"

namespace muslin {

/// Sign (-1, 0, +1) of orient3d(a, b, c, d) = det[a - d, b - d, c - d], evaluated in double with a
/// forward error bound (Shewchuk's filter, the bound of muslin.intersections): 0 when rounding cannot
/// certify the sign.  Used so that touching and coplanar configurations never count as crossings.
int orientation_sign(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d);

/// True when segment p-q *properly crosses* triangle abc: p and q strictly on opposite sides of its
/// plane and the crossing strictly inside it -- the rule of the exact checker muslin.intersections,
/// here with float signs (a sign rounding cannot certify counts as "not strictly").
bool edge_crosses_triangle(const Vec3& p, const Vec3& q, const Vec3& a, const Vec3& b, const Vec3& c);

/// The closed version, used to cut the cloth apart along a contour: p and q strictly on opposite
/// sides, the crossing inside the triangle or on its boundary.  Meshes built on aligned grids cross
/// each other along edges (every proper crossing of such a contour is degenerate); this still sees
/// where the surfaces pass through each other.
bool edge_meets_triangle(const Vec3& p, const Vec3& q, const Vec3& a, const Vec3& b, const Vec3& c);

/// Where the line p-q meets the plane of abc (p, q on opposite sides of it).
Vec3 edge_plane_point(const Vec3& p, const Vec3& q, const Vec3& a, const Vec3& b, const Vec3& c);

/// One proper crossing inside a triangle pair (T0, T1): edge `edge` (corners edge, edge + 1 mod 3) of
/// triangle `side` passes through the other triangle at `point`.
struct LocalCrossing {
    int side = 0;
    int edge = 0;
    bool proper = true;  ///< false: edge_meets_triangle only (through the other's boundary)
    Vec3 point = Vec3::Zero();
};

/// The proper edge-triangle crossings of a triangle pair; two in general position, the endpoints of
/// the pair's intersection segment (a piece of the intersection contour, Volino and
/// Magnenat-Thalmann 2006), then any crossings through the other triangle's boundary.
/// proper == 0: the triangles do not intersect (by the exact checker's rule).
struct TriangleIntersection {
    int count = 0;   ///< crossings listed
    int proper = 0;  ///< of which proper; these come first
    std::array<LocalCrossing, 6> crossings;
};

/// t0, t1: the corners of the two triangles.
TriangleIntersection intersect_triangles(const std::array<Vec3, 3>& t0, const std::array<Vec3, 3>& t1);

/// Gradient of w . P with respect to the five points, where P = edge_plane_point(p, q, a, b, c):
/// grad[0..4] for p, q, a, b, c.  Derivation: P = p + s (q - p), s = D(p) / (D(p) - D(q)) with
/// D(y) = ((b - a) x (c - a)) . (y - a).
void crossing_point_gradient(const Vec3& p, const Vec3& q, const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& w,
                             std::array<Vec3, 5>& grad);

/// Length of the intersection segment of a triangle pair with exactly two crossings, and its gradient
/// with respect to the six corners (grad[0..2]: t0's, grad[3..5]: t1's).  This is the pair's share of
/// the intersection contour length that intersection contour minimization descends (Volino and
/// Magnenat-Thalmann 2006, sec. 3).  Returns false (grad zero) for any other crossing count.
bool contour_segment_gradient(const std::array<Vec3, 3>& t0, const std::array<Vec3, 3>& t1, double& length,
                              std::array<Vec3, 6>& grad);

}  // namespace muslin
