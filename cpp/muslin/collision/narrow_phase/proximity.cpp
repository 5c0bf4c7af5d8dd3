#include "muslin/collision/narrow_phase/proximity.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace muslin {

namespace detail {
Vec3 any_perpendicular(const Vec3& u) {
    if (u.squaredNorm() == 0.0) return Vec3::UnitZ();
    // Cross with the axis least aligned with u: never near-parallel.
    Vec3 axis = Vec3::Zero();
    int i;
    u.cwiseAbs().minCoeff(&i);
    axis[i] = 1.0;
    return u.cross(axis).normalized();
}
}  // namespace detail

namespace {

inline double clamp01(double x) { return x < 0.0 ? 0.0 : (x > 1.0 ? 1.0 : x); }

// Closest point on segment ab to p, as the weight of b.
inline double segment_weight(const Vec3& p, const Vec3& a, const Vec3& b) {
    const Vec3 ab = b - a;
    const double l2 = ab.squaredNorm();
    return l2 > 0.0 ? clamp01((p - a).dot(ab) / l2) : 0.0;
}

}  // namespace

PointTriangleProximity point_triangle_proximity(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
    PointTriangleProximity r;
    const Vec3 ab = b - a, ac = c - a, ap = p - a;
    const Vec3 n = ab.cross(ac);
    const double n2 = n.squaredNorm();
    // Zero or near-zero area: the barycentric solve below would divide by ~0.  The closest point of
    // a needle/degenerate triangle lies on one of its edges.
    if (!(n2 > 1e-24 * ab.squaredNorm() * ac.squaredNorm()) || n2 == 0.0) {
        const Vec3* v[3] = {&a, &b, &c};
        double best = std::numeric_limits<double>::infinity();
        for (int e = 0; e < 3; ++e) {
            const int i = e, j = (e + 1) % 3;
            const double s = segment_weight(p, *v[i], *v[j]);
            const double d = (p - ((1.0 - s) * *v[i] + s * *v[j])).norm();
            if (d < best) {
                best = d;
                r.weights = Vec3::Zero();
                r.weights[i] = 1.0 - s;
                r.weights[j] = s;
            }
        }
        r.distance = best;
    } else {
        // Ericson, Real-Time Collision Detection, sec. 5.1.5: Voronoi regions of vertices, edges, face.
        const double d1 = ab.dot(ap), d2 = ac.dot(ap);
        const Vec3 bp = p - b;
        const double d3 = ab.dot(bp), d4 = ac.dot(bp);
        const Vec3 cp = p - c;
        const double d5 = ab.dot(cp), d6 = ac.dot(cp);
        const double vc = d1 * d4 - d3 * d2, vb = d5 * d2 - d1 * d6, va = d3 * d6 - d5 * d4;
        if (d1 <= 0.0 && d2 <= 0.0) {
            r.weights = Vec3(1, 0, 0);
        } else if (d3 >= 0.0 && d4 <= d3) {
            r.weights = Vec3(0, 1, 0);
        } else if (d6 >= 0.0 && d5 <= d6) {
            r.weights = Vec3(0, 0, 1);
        } else if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) {
            const double v = d1 / (d1 - d3);
            r.weights = Vec3(1.0 - v, v, 0.0);
        } else if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) {
            const double w = d2 / (d2 - d6);
            r.weights = Vec3(1.0 - w, 0.0, w);
        } else if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {
            const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
            r.weights = Vec3(0.0, 1.0 - w, w);
        } else {
            const double denom = 1.0 / (va + vb + vc);
            const double v = vb * denom, w = vc * denom;
            r.weights = Vec3(1.0 - v - w, v, w);
        }
    }
    const Vec3 q = r.weights[0] * a + r.weights[1] * b + r.weights[2] * c;
    const Vec3 d = p - q;
    if (r.distance == 0.0) r.distance = d.norm();
    const double scale = std::max({ab.norm(), ac.norm(), ap.norm()});
    if (r.distance > 1e-12 * scale) {
        r.normal = d / r.distance;
    } else if (n2 > 0.0) {
        r.normal = n / std::sqrt(n2);
    } else {
        r.normal = detail::any_perpendicular(ab.squaredNorm() > ac.squaredNorm() ? ab : ac);
    }
    return r;
}

EdgeEdgeProximity edge_edge_proximity(const Vec3& p0, const Vec3& p1, const Vec3& q0, const Vec3& q1) {
    // Ericson sec. 5.1.9, with the parallel case resolved to the middle of the overlap.
    EdgeEdgeProximity r;
    const Vec3 d1 = p1 - p0, d2 = q1 - q0, w = p0 - q0;
    const double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(w);
    double s = 0.0, t = 0.0;
    if (a == 0.0 && e == 0.0) {
        r.parallel = true;
    } else if (a == 0.0) {
        t = clamp01(f / e);
        r.parallel = true;
    } else {
        const double c = d1.dot(w);
        if (e == 0.0) {
            s = clamp01(-c / a);
            r.parallel = true;
        } else {
            const double b = d1.dot(d2);
            const double denom = a * e - b * b;  // = |d1 x d2|^2 >= 0
            if (denom > 1e-14 * a * e) {
                s = clamp01((b * f - c * e) / denom);
            } else {
                r.parallel = true;
                // Interval of q0q1 projected onto p0p1's parameter; closest pairs span its overlap.
                const double s_q0 = -c / a, s_q1 = (b - c) / a;
                const double lo = std::max(0.0, std::min(s_q0, s_q1)), hi = std::min(1.0, std::max(s_q0, s_q1));
                s = lo <= hi ? 0.5 * (lo + hi) : (std::max(s_q0, s_q1) < 0.0 ? 0.0 : 1.0);
            }
            t = (b * s + f) / e;
            if (t < 0.0) {
                t = 0.0;
                s = clamp01(-c / a);
            } else if (t > 1.0) {
                t = 1.0;
                s = clamp01((b - c) / a);
            }
        }
    }
    r.weights = Vec2(s, t);
    const Vec3 pa = p0 + s * d1, pb = q0 + t * d2;
    const Vec3 gap = pa - pb;
    r.distance = gap.norm();
    const double scale = std::max({std::sqrt(a), std::sqrt(e), w.norm()});
    if (r.distance > 1e-12 * scale) {
        r.normal = gap / r.distance;
    } else {
        const Vec3 n = d1.cross(d2);
        r.normal = (!r.parallel && n.squaredNorm() > 0.0) ? Vec3(n.normalized()) : detail::any_perpendicular(a > 0.0 ? d1 : d2);
    }
    return r;
}

namespace {
// Corners of `a` all farther than gap_m on one side of b's plane.  The plane is trusted only where
// the sine of b's angle at its first corner exceeds 1e-4 (the computed normal is then within ~1e-11
// rad), and the cull asks 1e-7 relative beyond the gap, so rounding never culls a pair the exact
// tests would find.
bool beyond_plane_of(const std::array<Vec3, 3>& a, const std::array<Vec3, 3>& b, double gap_m) {
    const Vec3 e1 = b[1] - b[0], e2 = b[2] - b[0];
    const Vec3 n = e1.cross(e2);
    const double area2 = n.norm();
    if (!(area2 > 1e-4 * e1.norm() * e2.norm())) return false;
    const double reach = gap_m * (1.0 + 1e-7) * area2;
    const double s0 = n.dot(a[0] - b[0]), s1 = n.dot(a[1] - b[0]), s2 = n.dot(a[2] - b[0]);
    return std::min({s0, s1, s2}) > reach || std::max({s0, s1, s2}) < -reach;
}
}  // namespace

bool triangles_beyond_planes(const std::array<Vec3, 3>& a, const std::array<Vec3, 3>& b, double gap_m) {
    return beyond_plane_of(a, b, gap_m) || beyond_plane_of(b, a, gap_m);
}

}  // namespace muslin
