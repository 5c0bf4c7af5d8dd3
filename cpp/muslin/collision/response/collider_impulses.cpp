// Collider response, stage 2: CCD of the solved motion and stopping impulses with friction (BFA02
// sec. 7.1, infinite-mass collider) that end the approach at the contact distance, re-detected on
// the corrected motion.
#include <algorithm>
#include <cmath>

#include "muslin/collision/response/collider_response.hpp"
#include "muslin/common/timer.hpp"

namespace muslin {

bool ContactResponse::apply_impulses(const MatX3& x0, MatX3& x1, MatX3& v1, double h, const Parallelism& par,
                                     CollisionStats& stats) {
    std::vector<Impact> impacts;
    const auto& free = m_model.free_mask();
    auto update_positions = [&](const Impact& k) {
        for (int q = 0; q < 3; ++q)
            if (k.cloth[q] >= 0 && free[k.cloth[q]]) x1.row(k.cloth[q]) = x0.row(k.cloth[q]) + h * v1.row(k.cloth[q]);
    };
    for (int pass = 0; pass < m_settings.impulse_iterations; ++pass) {
        detect_impacts(x0, x1, par, impacts, stats);
        if (pass == 0) stats.ccd_impacts = static_cast<int>(impacts.size());
        if (impacts.empty()) return true;
        ++stats.impulse_passes;
        ScopedTimer t(stats.coll_response);
        // The cloth point approaches the collider point to the contact distance and stops there: its
        // relative normal velocity is raised to -(s0 - contact distance) / h, s0 its separation at
        // x0 (to 0 once it is that close).  Stopping it dead instead (BFA02's inelastic impulse)
        // leaves it where the step began: a ribbon falling 17 mm per step onto a plane had its
        // lowest rows held 6-17 mm up while the next row, not yet at the plane, fell past them
        // (126% stretch in one step), and a sheet hovered, fell again and bounced off the penalty
        // layer.  Ending at the contact distance puts the point where the next step's penalty
        // spring is at rest (deeper, its force on a few millimetres grips the cloth by friction: a
        // sewn skirt's seams stalled 6 mm open) and, at the default ccd_thickness_fraction, ten CCD
        // thicknesses out of re-detection.
        // Friction takes min(1, mu |dv_n| / |v_t|) of the tangential velocity.  Impacts are
        // applied one at a time in sorted order (Gauss-Seidel), as colors of impacts sharing no
        // free vertex (ContactColoring) that keep each vertex's impacts in that order: the result
        // is the serial sweep's, whatever the threads.  The order matters: with each vertex's
        // impacts reordered (greedy colors) the paper dress needed 3.3 CCD passes per step
        // instead of 0.17 and the fail-safe froze 8 vertices per step.
        m_coloring.build(static_cast<Index>(x1.rows()), static_cast<Index>(impacts.size()), [&](Index c) {
            ContactColoring::Vertices moved{-1, -1, -1, -1};
            for (int q = 0; q < 3; ++q)
                if (impacts[c].cloth[q] >= 0 && free[impacts[c].cloth[q]]) moved[q] = impacts[c].cloth[q];
            return moved;
        }, ContactColoring::Order::kept);
        m_coloring.for_each(par, [&](Index c) {
            const Impact& k = impacts[c];
            const Collider& col = *m_colliders[k.collider];
            const Vec3 v_rel = cloth_point(k, v1) - collider_point_velocity(k, h);
            const double vn = k.normal.dot(v_rel);
            const double s0 = k.normal.dot(cloth_point(k, x0) - collider_point(k, col.x0()));
            const double allowed = -std::max(0.0, s0 - col.contact_distance()) / h;
            if (!(vn < allowed)) return;
            Vec3 dv = (allowed - vn) * k.normal;
            const Vec3 vt = v_rel - vn * k.normal;
            const double speed = vt.norm();
            double mu = 0.0;  // the cloth point's friction: its vertices' by weight
            for (int q = 0; q < 3; ++q)
                if (k.cloth[q] >= 0) mu += k.weight[q] * m_model.friction_with(k.cloth[q], col.friction());
            if (speed > 0.0) dv -= std::min(1.0, mu * (allowed - vn) / speed) * vt;
            if (spread_point_change(k, dv, v1)) update_positions(k);
        }, stats);
    }
    return false;
}

}  // namespace muslin
