// Collider response, stage 3: the fail-safe for what the stopping impulses leave crossing (e.g.
// sliding across neighbouring faces of a curved surface, or numerically grazing the plane).
#include "muslin/collision/response/collider_response.hpp"
#include "muslin/common/timer.hpp"

namespace muslin {

void ContactResponse::apply_fail_safe(const MatX3& x0, MatX3& x1, MatX3& v1, double h, const Parallelism& par,
                                      CollisionStats& stats) {
    std::vector<Impact> impacts;
    // Part 1: remaining impacts are moved apart along the normal (at the end of the step) to the
    // CCD thickness, and lose any approaching normal velocity.  A cloth vertex goes in front of
    // the collider face's plane.
    detect_impacts(x0, x1, par, impacts, stats);
    if (impacts.empty()) return;
    {
        ScopedTimer t(stats.coll_response);
        std::vector<char> counted(x1.rows(), 0);
        for (const Impact& k : impacts) {
            const Collider& col = *m_colliders[k.collider];
            const double target = m_settings.ccd_thickness_fraction * col.contact_distance();
            Vec3 n = k.normal, anchor;
            if (k.kind == 0) {  // a face's plane: any of its points, its corner a
                const MatX3i& tri = col.primitives().triangles();
                const Vec3 a = col.x1().row(tri(k.other, 0)).transpose();
                const Vec3 b = col.x1().row(tri(k.other, 1)).transpose();
                const Vec3 c = col.x1().row(tri(k.other, 2)).transpose();
                Vec3 face = (b - a).cross(c - a);
                if (face.squaredNorm() > 0.0) n = (face.dot(k.normal) < 0.0 ? -1.0 : 1.0) * face.normalized();
                anchor = a;
            } else {
                anchor = collider_point(k, col.x1());
            }
            const double s = n.dot(cloth_point(k, x1) - anchor);
            if (s < target) spread_point_change(k, (target - s) * n, x1);
            const double vn = n.dot(cloth_point(k, v1) - collider_point_velocity(k, h));
            if (vn < 0.0) spread_point_change(k, -vn * n, v1);
            for (int q = 0; q < 3; ++q)
                if (k.cloth[q] >= 0 && !counted[k.cloth[q]]) {
                    counted[k.cloth[q]] = 1;
                    ++stats.failsafe_projected;
                }
        }
    }
    // Part 2: the cloth vertices of whatever still crosses are held where they started, carried by
    // the collider's motion (for static colliders exactly at x0, which was collision-free), repeated
    // until CCD finds nothing (holding a vertex can expose a neighbour).
    const auto& free = m_model.free_mask();
    for (int pass = 0; pass < 16; ++pass) {
        detect_impacts(x0, x1, par, impacts, stats);
        if (impacts.empty()) return;
        ScopedTimer t(stats.coll_response);
        bool changed = false;
        for (const Impact& k : impacts) {
            const Vec3 vc = collider_point_velocity(k, h);
            for (int q = 0; q < 3; ++q) {
                const Index i = k.cloth[q];
                if (i < 0 || !free[i]) continue;
                const Eigen::RowVector3d held = x0.row(i) + h * vc.transpose();
                if (x1.row(i) == held) continue;
                x1.row(i) = held;
                v1.row(i) = vc.transpose();
                ++stats.failsafe_frozen;
                changed = true;
            }
        }
        if (!changed) return;
    }
}

}  // namespace muslin
