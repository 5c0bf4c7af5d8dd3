#include "muslin/collision/untangle/triangle_intersection.hpp"

#include <cmath>

namespace muslin {

namespace {
// |fl(det) - det| <= kOrientError * permanent, as in muslin.intersections (Shewchuk's orient3d
// bound is 7.8e-16; the margin only turns more near-degenerate signs into "uncertain").
constexpr double kOrientError = 1e-14;
constexpr double kTiny = 1e-280;
}  // namespace

int orientation_sign(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
    const Vec3 ad = a - d, bd = b - d, cd = c - d;
    const double m0 = bd[1] * cd[2] - bd[2] * cd[1];
    const double m1 = bd[2] * cd[0] - bd[0] * cd[2];
    const double m2 = bd[0] * cd[1] - bd[1] * cd[0];
    const double det = ad[0] * m0 + ad[1] * m1 + ad[2] * m2;
    const double perm = std::abs(ad[0]) * (std::abs(bd[1] * cd[2]) + std::abs(bd[2] * cd[1])) +
                        std::abs(ad[1]) * (std::abs(bd[2] * cd[0]) + std::abs(bd[0] * cd[2])) +
                        std::abs(ad[2]) * (std::abs(bd[0] * cd[1]) + std::abs(bd[1] * cd[0]));
    const double err = kOrientError * perm;
    if (std::abs(det) <= err || err < kTiny) return 0;
    return det > 0 ? 1 : -1;
}

namespace {

/// Whether segment pq passes through triangle abc: p and q strictly on opposite sides of its
/// plane, and the line pq inside the triangle (strictly, or also on its boundary: `boundary`).
bool segment_through_triangle(const Vec3& p, const Vec3& q, const Vec3& a, const Vec3& b, const Vec3& c,
                              bool boundary) {
    if (orientation_sign(a, b, c, p) * orientation_sign(a, b, c, q) >= 0) return false;
    const int s1 = orientation_sign(p, q, a, b);
    const int s2 = orientation_sign(p, q, b, c);
    const int s3 = orientation_sign(p, q, c, a);
    if (boundary) return (s1 >= 0 && s2 >= 0 && s3 >= 0) || (s1 <= 0 && s2 <= 0 && s3 <= 0);
    return (s1 > 0 && s2 > 0 && s3 > 0) || (s1 < 0 && s2 < 0 && s3 < 0);
}

}  // namespace

bool edge_crosses_triangle(const Vec3& p, const Vec3& q, const Vec3& a, const Vec3& b, const Vec3& c) {
    return segment_through_triangle(p, q, a, b, c, false);
}

bool edge_meets_triangle(const Vec3& p, const Vec3& q, const Vec3& a, const Vec3& b, const Vec3& c) {
    return segment_through_triangle(p, q, a, b, c, true);
}

Vec3 edge_plane_point(const Vec3& p, const Vec3& q, const Vec3& a, const Vec3& b, const Vec3& c) {
    const Vec3 n = (b - a).cross(c - a);
    const double dp = n.dot(p - a), dq = n.dot(q - a);
    const double s = dp / (dp - dq);
    return p + s * (q - p);
}

TriangleIntersection intersect_triangles(const std::array<Vec3, 3>& t0, const std::array<Vec3, 3>& t1) {
    TriangleIntersection out;
    const std::array<const std::array<Vec3, 3>*, 2> tri{&t0, &t1};
    std::array<char, 6> proper{}, meets{};
    for (int side = 0; side < 2; ++side)
        for (int k = 0; k < 3; ++k) {
            const auto& e = *tri[side];
            const auto& t = *tri[1 - side];
            proper[3 * side + k] = edge_crosses_triangle(e[k], e[(k + 1) % 3], t[0], t[1], t[2]);
            meets[3 * side + k] = proper[3 * side + k] || edge_meets_triangle(e[k], e[(k + 1) % 3], t[0], t[1], t[2]);
        }
    for (int pass = 0; pass < 2; ++pass)  // proper crossings first
        for (int side = 0; side < 2; ++side)
            for (int k = 0; k < 3; ++k) {
                if (pass == 0 ? !proper[3 * side + k] : (proper[3 * side + k] || !meets[3 * side + k])) continue;
                const auto& e = *tri[side];
                const auto& t = *tri[1 - side];
                LocalCrossing& c = out.crossings[out.count++];
                c.side = side;
                c.edge = k;
                c.proper = pass == 0;
                c.point = edge_plane_point(e[k], e[(k + 1) % 3], t[0], t[1], t[2]);
                if (pass == 0) ++out.proper;
            }
    return out;
}

void crossing_point_gradient(const Vec3& p, const Vec3& q, const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& w,
                             std::array<Vec3, 5>& grad) {
    const Vec3 n = (b - a).cross(c - a);
    const Vec3 wp = p - a, wq = q - a;
    const double dp = n.dot(wp), dq = n.dot(wq);
    const double denom = dp - dq;
    const double s = dp / denom;
    // ds = (-dq dD(p) + dp dD(q)) / (dp - dq)^2; D(y) is orient3d-like, so its gradients are cross
    // products: dD/dy = n, dD/db = (c - a) x (y - a), dD/dc = (y - a) x (b - a), dD/da = -(the rest).
    const double cp = -dq / (denom * denom), cq = dp / (denom * denom);
    const Vec3 dDp_b = (c - a).cross(wp), dDp_c = wp.cross(b - a);
    const Vec3 dDq_b = (c - a).cross(wq), dDq_c = wq.cross(b - a);
    const Vec3 ds_p = cp * n, ds_q = cq * n;
    const Vec3 ds_b = cp * dDp_b + cq * dDq_b;
    const Vec3 ds_c = cp * dDp_c + cq * dDq_c;
    const Vec3 ds_a = -(ds_p + ds_q + ds_b + ds_c);  // s is invariant under a common translation
    const double wd = w.dot(q - p);
    grad[0] = (1.0 - s) * w + wd * ds_p;
    grad[1] = s * w + wd * ds_q;
    grad[2] = wd * ds_a;
    grad[3] = wd * ds_b;
    grad[4] = wd * ds_c;
}

bool contour_segment_gradient(const std::array<Vec3, 3>& t0, const std::array<Vec3, 3>& t1, double& length,
                              std::array<Vec3, 6>& grad) {
    for (auto& g : grad) g.setZero();
    length = 0.0;
    const TriangleIntersection hit = intersect_triangles(t0, t1);
    if (hit.proper != 2) return false;
    const Vec3 d = hit.crossings[0].point - hit.crossings[1].point;
    length = d.norm();
    if (!(length > 0.0)) return false;
    const Vec3 u = d / length;
    for (int i = 0; i < 2; ++i) {
        const LocalCrossing& c = hit.crossings[i];
        const int edge_tri = c.side, face_tri = 1 - c.side;
        const auto& e = edge_tri == 0 ? t0 : t1;
        const auto& t = face_tri == 0 ? t0 : t1;
        std::array<Vec3, 5> g;
        crossing_point_gradient(e[c.edge], e[(c.edge + 1) % 3], t[0], t[1], t[2], i == 0 ? u : Vec3(-u), g);
        grad[3 * edge_tri + c.edge] += g[0];
        grad[3 * edge_tri + (c.edge + 1) % 3] += g[1];
        for (int k = 0; k < 3; ++k) grad[3 * face_tri + k] += g[2 + k];
    }
    return true;
}

}  // namespace muslin
