#include "muslin/collision/narrow_phase/ccd.hpp"

#include <algorithm>
#include <cmath>

#include "muslin/collision/narrow_phase/proximity.hpp"

namespace muslin {

namespace {

inline double horner(const std::array<double, 4>& c, double t) { return c[0] + t * (c[1] + t * (c[2] + t * c[3])); }

// Bisection on a bracket [lo, hi] with f(lo) and f(hi) of opposite signs: ~60 halvings reach
// adjacent doubles, and unlike Newton it cannot leave the bracket when the cubic is nearly flat.
double bisect(const std::array<double, 4>& c, double lo, double hi, double flo) {
    for (int it = 0; it < 200; ++it) {
        const double mid = 0.5 * (lo + hi);
        if (mid <= lo || mid >= hi) break;
        const double fm = horner(c, mid);
        if (fm == 0.0) return mid;
        if ((fm < 0.0) == (flo < 0.0)) {
            lo = mid;
            flo = fm;
        } else {
            hi = mid;
        }
    }
    return lo;  // the earlier end: never reports a crossing later than it is
}

inline Vec3 lerp(const Vec3& x0, const Vec3& x1, double t) { return t == 1.0 ? x1 : Vec3(x0 + t * (x1 - x0)); }

using detail::coplanarity_cubic;

struct Points {
    std::array<Vec3, 4> x0, x1;
    int split;  // points [0, split) are one primitive, [split, 4) the other
    Vec3 at(int i, double t) const { return lerp(x0[i], x1[i], t); }
    // Bound on how fast the distance between the primitives can change: every point of either is a
    // convex combination of its corners, so relative motion is bounded by the corners' pairs.
    double max_relative_motion() const {
        double m = 0.0;
        for (int i = 0; i < split; ++i)
            for (int j = split; j < 4; ++j) m = std::max(m, ((x1[i] - x0[i]) - (x1[j] - x0[j])).norm());
        return m;
    }
    double scale() const { return detail::motion_scale(x0, x1); }
};

// Earliest t in [0, 1] with distance(t) <= thickness for motions without isolated coplanar times.
template <class Distance>
std::optional<double> advance_to_contact(const Points& pts, double thickness, const Distance& distance) {
    const double speed = pts.max_relative_motion();
    const double slack = 1e-12 * std::max(pts.scale(), thickness);
    double t = 0.0;
    for (int it = 0; it < 500; ++it) {
        const double d = distance(t);
        if (d <= thickness + slack) return t;
        if (speed == 0.0 || t >= 1.0) return std::nullopt;
        t = std::min(1.0, t + (d - thickness) / speed);
    }
    return std::nullopt;  // creeping towards thickness without reaching it within the step
}

}  // namespace

namespace detail {
std::array<double, 4> coplanarity_cubic(const Vec3& e1, const Vec3& de1, const Vec3& e2, const Vec3& de2, const Vec3& w,
                                        const Vec3& dw) {
    const Vec3 A = e1.cross(e2);
    const Vec3 B = e1.cross(de2) + de1.cross(e2);
    const Vec3 C = de1.cross(de2);
    return {A.dot(w), A.dot(dw) + B.dot(w), B.dot(dw) + C.dot(w), C.dot(dw)};
}

double motion_scale(const std::array<Vec3, 4>& x0, const std::array<Vec3, 4>& x1) {
    // One square root: sqrt is correctly rounded and monotone, so sqrt(max) equals max(sqrt) exactly.
    double s2 = 0.0;
    for (int i = 1; i < 4; ++i) s2 = std::max({s2, (x0[i] - x0[0]).squaredNorm(), (x1[i] - x1[0]).squaredNorm()});
    for (int i = 0; i < 4; ++i) s2 = std::max(s2, (x1[i] - x0[i]).squaredNorm());
    return std::sqrt(s2);
}
}  // namespace detail

int cubic_roots_in_unit_interval(const std::array<double, 4>& c, double tangent_tolerance, std::array<double, 5>& roots) {
    // Split [0, 1] at the critical points (roots of f' = c1 + 2 c2 t + 3 c3 t^2).
    std::array<double, 4> cuts{0.0, 0.0, 0.0, 0.0};
    int ncuts = 0;
    cuts[ncuts++] = 0.0;
    const double qa = 3.0 * c[3], qb = 2.0 * c[2], qc = c[1];
    double crit[2];
    int ncrit = 0;
    if (qa != 0.0) {
        const double disc = qb * qb - 4.0 * qa * qc;
        if (disc >= 0.0) {
            // Cancellation-free pair of roots (Numerical Recipes 5.6).
            const double q = -0.5 * (qb + std::copysign(std::sqrt(disc), qb));
            if (q != 0.0) {
                crit[ncrit++] = q / qa;
                crit[ncrit++] = qc / q;
            } else {
                crit[ncrit++] = 0.0;  // qb = qc = 0: f' = qa t^2
            }
        }
    } else if (qb != 0.0) {
        crit[ncrit++] = -qc / qb;
    }
    std::sort(crit, crit + ncrit);
    for (int i = 0; i < ncrit; ++i)
        if (crit[i] > 0.0 && crit[i] < 1.0) cuts[ncuts++] = crit[i];
    cuts[ncuts++] = 1.0;

    int n = 0;
    auto add = [&](double t) {
        if (n == 0 || t > roots[n - 1]) roots[n++] = t;
    };
    double flo = horner(c, cuts[0]);
    if (flo == 0.0) add(0.0);
    for (int i = 0; i + 1 < ncuts; ++i) {
        const double lo = cuts[i], hi = cuts[i + 1];
        const double fhi = horner(c, hi);
        if (flo != 0.0 && fhi != 0.0 && ((flo < 0.0) != (fhi < 0.0))) {
            add(bisect(c, lo, hi, flo));
        } else if (fhi == 0.0 || (hi < 1.0 && std::abs(fhi) <= tangent_tolerance)) {
            add(hi);  // exact zero at a cut, or a critical point grazing zero
        }
        flo = fhi;
    }
    return n;
}

std::optional<VertexTriangleImpact> vertex_triangle_ccd(const Vec3& p_0, const Vec3& a_0, const Vec3& b_0,
                                                        const Vec3& c_0, const Vec3& p_1, const Vec3& a_1,
                                                        const Vec3& b_1, const Vec3& c_1, double thickness_m) {
    const Points pts{{p_0, a_0, b_0, c_0}, {p_1, a_1, b_1, c_1}, 1};
    auto proximity_at = [&](double t) { return point_triangle_proximity(pts.at(0, t), pts.at(1, t), pts.at(2, t), pts.at(3, t)); };
    const Vec3 e1 = b_0 - a_0, e2 = c_0 - a_0, w = p_0 - a_0;
    const Vec3 de1 = (b_1 - a_1) - e1, de2 = (c_1 - a_1) - e2, dw = (p_1 - a_1) - w;
    const std::array<double, 4> f = coplanarity_cubic(e1, de1, e2, de2, w, dw);
    const double L = pts.scale(), L3 = L * L * L;
    const double fmax = std::max({std::abs(f[0]), std::abs(f[1]), std::abs(f[2]), std::abs(f[3])});

    std::optional<VertexTriangleImpact> hit;
    auto make = [&](double t) {
        const PointTriangleProximity pr = proximity_at(t);
        VertexTriangleImpact r{t, pr.weights, pr.normal, pr.distance};
        const Vec3 n = (pts.at(2, t) - pts.at(1, t)).cross(pts.at(3, t) - pts.at(1, t));
        if (n.squaredNorm() > 1e-24 * L3 * L && !(fmax <= detail::kCoplanarTolerance * L3)) {
            // Orient to the vertex's side before the step, or against its approach if it started in-plane.
            double side = f[0];
            if (std::abs(side) <= detail::kCoplanarTolerance * L3) {
                const Vec3 v_rel = (p_1 - p_0) - (pr.weights[0] * (a_1 - a_0) + pr.weights[1] * (b_1 - b_0) +
                                                  pr.weights[2] * (c_1 - c_0));
                side = -n.dot(v_rel);
            }
            r.normal = (side < 0.0 ? -1.0 : 1.0) * n.normalized();
        }
        return r;
    };
    if (fmax <= detail::kCoplanarTolerance * L3) {
        if (auto t = advance_to_contact(pts, thickness_m, [&](double s) { return proximity_at(s).distance; })) hit = make(*t);
        return hit;
    }
    // The proximity test at a root allows rounding (1e-12 of the scene scale), so a vertex that
    // ends exactly on a face is a contact even with zero thickness.
    std::array<double, 5> roots;
    const int n = cubic_roots_in_unit_interval(f, detail::kCoplanarTolerance * L3, roots);
    for (int i = 0; i < n && !hit; ++i)
        if (proximity_at(roots[i]).distance <= thickness_m + 1e-12 * L) hit = make(roots[i]);
    return hit;
}

std::optional<EdgeEdgeImpact> edge_edge_ccd(const Vec3& p0_0, const Vec3& p1_0, const Vec3& q0_0, const Vec3& q1_0,
                                            const Vec3& p0_1, const Vec3& p1_1, const Vec3& q0_1, const Vec3& q1_1,
                                            double thickness_m) {
    const Points pts{{p0_0, p1_0, q0_0, q1_0}, {p0_1, p1_1, q0_1, q1_1}, 2};
    auto proximity_at = [&](double t) { return edge_edge_proximity(pts.at(0, t), pts.at(1, t), pts.at(2, t), pts.at(3, t)); };
    const Vec3 e1 = p1_0 - p0_0, e2 = q1_0 - q0_0, w = p0_0 - q0_0;
    const Vec3 de1 = (p1_1 - p0_1) - e1, de2 = (q1_1 - q0_1) - e2, dw = (p0_1 - q0_1) - w;
    const std::array<double, 4> f = coplanarity_cubic(e1, de1, e2, de2, w, dw);
    const double L = pts.scale(), L3 = L * L * L;
    const double fmax = std::max({std::abs(f[0]), std::abs(f[1]), std::abs(f[2]), std::abs(f[3])});

    std::optional<EdgeEdgeImpact> hit;
    auto make = [&](double t) {
        const EdgeEdgeProximity pr = proximity_at(t);
        EdgeEdgeImpact r{t, pr.weights, pr.normal, pr.distance};
        const Vec3 n = (pts.at(1, t) - pts.at(0, t)).cross(pts.at(3, t) - pts.at(2, t));
        if (!pr.parallel && n.squaredNorm() > 1e-24 * L3 * L && !(fmax <= detail::kCoplanarTolerance * L3)) {
            double side = f[0];
            if (std::abs(side) <= detail::kCoplanarTolerance * L3) {
                const double s = pr.weights[0], u = pr.weights[1];
                const Vec3 v_rel = ((1 - s) * (p0_1 - p0_0) + s * (p1_1 - p1_0)) - ((1 - u) * (q0_1 - q0_0) + u * (q1_1 - q1_0));
                side = -n.dot(v_rel);
            }
            r.normal = (side < 0.0 ? -1.0 : 1.0) * n.normalized();
        } else if (pr.distance <= 1e-12 * std::max(L, 1e-300)) {
            // Touching parallel edges: the direction they approached from, taken at the step's start.
            r.normal = edge_edge_proximity(p0_0, p1_0, q0_0, q1_0).normal;
        }
        return r;
    };
    if (fmax <= detail::kCoplanarTolerance * L3) {
        if (auto t = advance_to_contact(pts, thickness_m, [&](double s) { return proximity_at(s).distance; })) hit = make(*t);
        return hit;
    }
    std::array<double, 5> roots;
    const int n = cubic_roots_in_unit_interval(f, detail::kCoplanarTolerance * L3, roots);
    for (int i = 0; i < n && !hit; ++i)
        if (proximity_at(roots[i]).distance <= thickness_m + 1e-12 * L) hit = make(roots[i]);
    return hit;
}

}  // namespace muslin
