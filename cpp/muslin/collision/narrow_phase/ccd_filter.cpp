#include "muslin/collision/narrow_phase/ccd_filter.hpp"

#include <algorithm>
#include <array>
#include <cmath>

#include "muslin/collision/narrow_phase/ccd.hpp"

namespace muslin {

namespace {

struct Box {
    Vec3 lo = Vec3::Constant(INFINITY), hi = Vec3::Constant(-INFINITY);
    void extend(const Vec3& p) {
        lo = lo.cwiseMin(p);
        hi = hi.cwiseMax(p);
    }
};

// Points [0, split) form one primitive and [split, 4) the other, at the step's start and end.
bool may_collide(const std::array<Vec3, 4>& x0, const std::array<Vec3, 4>& x1, int split, const Vec3& e1,
                 const Vec3& de1, const Vec3& e2, const Vec3& de2, const Vec3& w, const Vec3& dw, double thickness) {
    // Filter 1: the swept boxes.  The exact test reports a contact only within thickness plus
    // 1e-12 of the scale (its rounding allowance); the margins here cover that and our own rounding.
    Box a, b;
    for (int i = 0; i < 4; ++i) {
        Box& box = i < split ? a : b;
        box.extend(x0[i]);
        box.extend(x1[i]);
    }
    double gap = -INFINITY;  // the boxes' largest separation along an axis (negative: they overlap)
    for (int k = 0; k < 3; ++k) gap = std::max({gap, a.lo[k] - b.hi[k], b.lo[k] - a.hi[k]});
    const double reach = thickness * (1.0 + 1e-9);
    // The scale L is at most the diagonal of the box around all eight points: that bound rejects
    // most pairs before L's norms are taken, and a pair it keeps meets the test with L itself.
    const Vec3 diagonal = a.hi.cwiseMax(b.hi) - a.lo.cwiseMin(b.lo);
    if (gap > reach + 4e-12 * diagonal.norm() * (1.0 + 1e-12)) return false;
    const double L = detail::motion_scale(x0, x1);
    if (gap > reach + 4e-12 * L) return false;
    // Filter 2: the Bernstein coefficients of the coplanarity cubic over [0, 1].
    const std::array<double, 4> c = detail::coplanarity_cubic(e1, de1, e2, de2, w, dw);
    const double L3 = L * L * L;
    const double fmax = std::max({std::abs(c[0]), std::abs(c[1]), std::abs(c[2]), std::abs(c[3])});
    if (fmax <= detail::kCoplanarTolerance * L3) return true;  // coplanar throughout: the exact test advances
    const std::array<double, 4> bernstein{c[0], c[0] + c[1] / 3.0, c[0] + (2.0 * c[1] + c[2]) / 3.0,
                                          c[0] + c[1] + c[2] + c[3]};
    // The exact test counts |f| <= kCoplanarTolerance L^3 at a critical point as a grazing root;
    // beyond that, four times it covers the rounding of both evaluations (|c_i| <= ~6 L^3).
    const double margin = 4.0 * detail::kCoplanarTolerance * L3 + 1e-13 * fmax;
    const bool positive = std::all_of(bernstein.begin(), bernstein.end(), [&](double v) { return v > margin; });
    const bool negative = std::all_of(bernstein.begin(), bernstein.end(), [&](double v) { return v < -margin; });
    return !(positive || negative);
}

}  // namespace

bool vertex_triangle_may_collide(const Vec3& p_0, const Vec3& a_0, const Vec3& b_0, const Vec3& c_0, const Vec3& p_1,
                                 const Vec3& a_1, const Vec3& b_1, const Vec3& c_1, double thickness_m) {
    const Vec3 e1 = b_0 - a_0, e2 = c_0 - a_0, w = p_0 - a_0;
    return may_collide({p_0, a_0, b_0, c_0}, {p_1, a_1, b_1, c_1}, 1, e1, (b_1 - a_1) - e1, e2, (c_1 - a_1) - e2, w,
                       (p_1 - a_1) - w, thickness_m);
}

bool edge_edge_may_collide(const Vec3& p0_0, const Vec3& p1_0, const Vec3& q0_0, const Vec3& q1_0, const Vec3& p0_1,
                           const Vec3& p1_1, const Vec3& q0_1, const Vec3& q1_1, double thickness_m) {
    const Vec3 e1 = p1_0 - p0_0, e2 = q1_0 - q0_0, w = p0_0 - q0_0;
    return may_collide({p0_0, p1_0, q0_0, q1_0}, {p0_1, p1_1, q0_1, q1_1}, 2, e1, (p1_1 - p0_1) - e1, e2,
                       (q1_1 - q0_1) - e2, w, (p0_1 - q0_1) - w, thickness_m);
}

}  // namespace muslin
