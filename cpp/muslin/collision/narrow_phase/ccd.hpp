#pragma once
#include <array>
#include <optional>

#include "muslin/common/types.hpp"

namespace muslin {

/// Continuous collision detection over one step with linear motion x(t) = (1 - t) x0 + t x1,
/// t in [0, 1] (Provot 1997; Bridson, Fedkiw, Anderson 2002, the response the paper uses).
///
/// The four points of a vertex-triangle or edge-edge pair are coplanar at the real roots in [0, 1]
/// of the cubic  f(t) = (e1(t) x e2(t)) . w(t).  The earliest root at which the primitives are also
/// within thickness_m (proximity test at that instant) is the time of impact.  Motions that stay
/// coplanar throughout (f == 0 to rounding: parallel edges, sliding in a plane) have no isolated
/// roots; there the time of impact is the first time the distance reaches thickness_m, found by
/// conservative advancement (never steps past it: the distance changes no faster than the largest
/// relative vertex speed).

/// Vertex p against triangle abc: weights of the triangle's closest point at toi, the triangle's
/// unit normal at toi pointing to the side the vertex came from, and the distance at toi.
struct VertexTriangleImpact {
    double toi = 0.0;
    Vec3 weights = Vec3::Zero();
    Vec3 normal = Vec3::UnitZ();
    double distance = 0.0;
};

/// Edge p0p1 against edge q0q1: weights (s, t) of the closest points at toi, the unit normal at toi
/// pointing from edge q to the side edge p came from, and the distance at toi.
struct EdgeEdgeImpact {
    double toi = 0.0;
    Vec2 weights = Vec2::Zero();
    Vec3 normal = Vec3::UnitZ();
    double distance = 0.0;
};

std::optional<VertexTriangleImpact> vertex_triangle_ccd(const Vec3& p_0, const Vec3& a_0, const Vec3& b_0,
                                                        const Vec3& c_0, const Vec3& p_1, const Vec3& a_1,
                                                        const Vec3& b_1, const Vec3& c_1, double thickness_m);

std::optional<EdgeEdgeImpact> edge_edge_ccd(const Vec3& p0_0, const Vec3& p1_0, const Vec3& q0_0, const Vec3& q1_0,
                                            const Vec3& p0_1, const Vec3& p1_1, const Vec3& q0_1, const Vec3& q1_1,
                                            double thickness_m);

/// Candidate roots in [0, 1] of c[0] + c[1] t + c[2] t^2 + c[3] t^3, ascending; returns how many
/// (at most 5: three crossings plus two grazing critical points) were written to `roots`.  Sign changes are bracketed on the monotone pieces between
/// the critical points and bisected to full precision, so a vanishing leading coefficient (the cubic
/// degenerating to a quadratic, a line) needs no special case; endpoints that are exact zeros and
/// critical points with |f| <= tangent_tolerance (grazing, double roots) are roots too.
int cubic_roots_in_unit_interval(const std::array<double, 4>& c, double tangent_tolerance, std::array<double, 5>& roots);

namespace detail {
/// |f| below this times scale^3 is coplanar (a degenerate cubic, or a grazing root).
constexpr double kCoplanarTolerance = 1e-12;
/// Power-basis coefficients of f(t) = (e1(t) x e2(t)) . w(t) for e1 + t de1, e2 + t de2, w + t dw.
std::array<double, 4> coplanarity_cubic(const Vec3& e1, const Vec3& de1, const Vec3& e2, const Vec3& de2, const Vec3& w,
                                        const Vec3& dw);
/// The length the CCD tolerances scale with: the largest distance of a point from the first one at
/// either end of the step, or of a point's motion.
double motion_scale(const std::array<Vec3, 4>& x0, const std::array<Vec3, 4>& x1);
}  // namespace detail

}  // namespace muslin
