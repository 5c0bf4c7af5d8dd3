// Collider response, stage 2: CCD of the solved motion and inelastic stopping impulses with friction
// (BFA02 sec. 7.1, infinite-mass collider), re-detected on the corrected motion.
#include <algorithm>
#include <cmath>

#include "muslin/collision/response/collider_response.hpp"
#include "muslin/common/timer.hpp"

namespace muslin {

bool ContactResponse::apply_impulses(const MatX3& x0, MatX3& x1, MatX3& v1, double h, const Parallelism& par,
                                     CollisionStats& stats) {
    std::vector<Impact> impacts;
    auto update_positions = [&](const Impact& k) {
        for (int q = 0; q < 3; ++q)
            if (k.cloth[q] >= 0) x1.row(k.cloth[q]) = x0.row(k.cloth[q]) + h * v1.row(k.cloth[q]);
    };
    for (int pass = 0; pass < m_settings.impulse_iterations; ++pass) {
        detect_impacts(x0, x1, par, impacts, stats);
        if (pass == 0) stats.ccd_impacts = static_cast<int>(impacts.size());
        if (impacts.empty()) return true;
        ++stats.impulse_passes;
        ScopedTimer t(stats.coll_response);
        // Remove the cloth point's approaching normal velocity relative to the collider point;
        // friction takes min(1, mu |dv_n| / |v_t|) of the tangential velocity.  Impacts are applied
        // one at a time in sorted order (Gauss-Seidel), so the result is fixed whatever the threads.
        for (const Impact& k : impacts) {
            const Collider& col = *m_colliders[k.collider];
            const Vec3 v_rel = cloth_point(k, v1) - collider_point_velocity(k, h);
            const double vn = k.normal.dot(v_rel);
            if (!(vn < 0.0)) continue;
            Vec3 dv = -vn * k.normal;
            const Vec3 vt = v_rel - vn * k.normal;
            const double speed = vt.norm();
            double mu = 0.0;  // the cloth point's friction: its vertices' by weight
            for (int q = 0; q < 3; ++q)
                if (k.cloth[q] >= 0) mu += k.weight[q] * m_model.friction_with(k.cloth[q], col.friction());
            if (speed > 0.0) dv -= std::min(1.0, mu * (-vn) / speed) * vt;
            if (spread_point_change(k, dv, v1)) update_positions(k);
        }
    }
    return false;
}

}  // namespace muslin
