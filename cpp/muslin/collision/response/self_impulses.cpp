// Cloth-cloth response: repulsion of the pairs close at x0 (BFA02 sec. 7.2) and CCD stopping
// impulses (sec. 7.3), both velocity impulses on the step's motion with Coulomb friction (sec. 7.2).
#include <algorithm>
#include <cmath>

#include "muslin/collision/response/self_response.hpp"
#include "muslin/common/timer.hpp"

namespace muslin {

bool SelfContactResponse::push(const Stencil& s, double target, MatX3& u) const {
    double inverse = 0.0;
    Vec3 relative = Vec3::Zero();
    for (int q = 0; q < 4; ++q) {
        inverse += s.weight[q] * s.weight[q] * m_inverse_mass[s.vertex[q]];
        relative += s.weight[q] * u.row(s.vertex[q]).transpose();
    }
    const double vn = s.normal.dot(relative);
    if (!(vn < target) || !(inverse > 0.0)) return false;
    const double normal_change = target - vn;
    const double j = normal_change / inverse;
    // Friction: a tangential impulse changes the relative tangential velocity by
    // -min(mu * normal_change, |v_T|) along v_T (the same weights and masses as the normal one), so
    // sliding slows by at most mu times the normal velocity change and sticking never reverses it.
    // The change of each participant is its share w_q / m_q / inverse of that; a vertex with a large
    // share (a triangle corner near the contact) would be carried past the other side, so the
    // reduction is also capped where the largest share moves its vertex by |v_T|.
    Vec3 tangential_impulse = Vec3::Zero();
    bool with_friction = false;
    if (s.friction > 0.0) {
        const Vec3 tangential = relative - vn * s.normal;
        const double speed = tangential.norm();
        if (speed > 0.0) {
            double largest_share = 1.0;
            for (int q = 0; q < 4; ++q)
                largest_share = std::max(largest_share, std::abs(s.weight[q]) * m_inverse_mass[s.vertex[q]] / inverse);
            const double reduction = std::min(s.friction * normal_change, speed / largest_share);
            tangential_impulse = (-reduction / (speed * inverse)) * tangential;
            with_friction = true;
        }
    }
    for (int q = 0; q < 4; ++q) {
        const Index i = s.vertex[q];
        if (m_inverse_mass[i] == 0.0) continue;  // never moved: other contacts of its color may read it
        Vec3 dv = (s.weight[q] * m_inverse_mass[i] * j) * s.normal;
        if (with_friction) dv += (s.weight[q] * m_inverse_mass[i]) * tangential_impulse;
        u.row(i) += dv.transpose();
    }
    return true;
}

void SelfContactResponse::assign_friction(std::vector<Stencil>& stencils) const {
    if (!m_model.has_cloth_friction()) return;
    for (Stencil& s : stencils)
        s.friction = m_model.friction_between(m_model.cloth_of_vertex(s.vertex[0]), m_model.cloth_of_vertex(s.vertex[3]));
}

void SelfContactResponse::commit(const MatX3& x0, const MatX3& u, MatX3& x1, MatX3& v1, double h) const {
    for (Index i = 0; i < u.rows(); ++i) {
        if (m_inverse_mass[i] == 0.0) continue;
        const Vec3 dv = u.row(i).transpose() - (x1.row(i) - x0.row(i)).transpose() / h;
        if (dv.isZero(0.0)) continue;
        v1.row(i) += dv.transpose();
        x1.row(i) = x0.row(i) + h * u.row(i);
    }
}

void SelfContactResponse::push_colored(const std::vector<const Stencil*>& stencils, const std::vector<double>& targets,
                                       MatX3& u, const Parallelism& par, CollisionStats& stats) {
    m_coloring.build(static_cast<Index>(u.rows()), static_cast<Index>(stencils.size()), [&](Index c) {
        ContactColoring::Vertices moved{-1, -1, -1, -1};
        for (int q = 0; q < 4; ++q)
            if (m_inverse_mass[stencils[c]->vertex[q]] > 0.0) moved[q] = stencils[c]->vertex[q];
        return moved;
    });
    m_coloring.for_each(par, [&](Index c) { push(*stencils[c], targets[c], u); }, stats);
}

void SelfContactResponse::apply_repulsion(const MatX3& x0, MatX3& x1, MatX3& v1, double h, const Vec3& gravity,
                                          const Parallelism& par, CollisionStats& stats) {
    if (m_proximity.empty()) return;
    ScopedTimer t(stats.coll_response);
    // With the contact springs on, a layer resting on a layer sinks into the distance until its
    // springs carry its weight: at most g h^2 / penalty_stiffness for a vertex on one spring
    // (self_penalty.cpp).  The repulsion leaves that depth to the springs and pushes only what lies
    // deeper (a fast approach, a layer pressed in): pushing it out too, it fought the springs every
    // step, and a layer on a layer never came to rest (1.85 mm/s, 0.06 without the fight;
    // docs/benchmarks.md).
    const double resting_sink = springs_on() ? gravity.norm() * h * h / m_settings.penalty_stiffness : 0.0;
    std::vector<const Stencil*> pushed;
    std::vector<double> targets;
    for (const Stencil& s : m_proximity) {
        if (s.distance > s.contact_distance) continue;  // in the landing band: the springs' business
        const double overlap = s.contact_distance - resting_sink - s.distance;
        if (resting_sink > 0.0 && !(overlap > 0.0)) continue;
        pushed.push_back(&s);
        targets.push_back(m_settings.repulsion_rate * overlap / h);
    }
    MatX3 u = (x1 - x0) / h;
    push_colored(pushed, targets, u, par, stats);
    commit(x0, u, x1, v1, h);
}

bool SelfContactResponse::apply_impulses(const MatX3& x0, MatX3& x1, MatX3& v1, double h, const Parallelism& par,
                                         CollisionStats& stats) {
    std::vector<Stencil> impacts;
    for (int pass = 0; pass < m_settings.impulse_iterations; ++pass) {
        detect(x0, x1, true, par, impacts, stats);
        if (pass == 0) stats.self_impacts = static_cast<int>(impacts.size());
        if (impacts.empty()) return true;
        ScopedTimer t(stats.coll_response);
        // Impulses act on the step's motion u = (x1 - x0) / h (what the CCD saw); the same velocity
        // change goes into v1.
        MatX3 u = (x1 - x0) / h;
        std::vector<const Stencil*> pushed;
        for (const Stencil& s : impacts) pushed.push_back(&s);
        push_colored(pushed, std::vector<double>(pushed.size(), 0.0), u, par, stats);
        commit(x0, u, x1, v1, h);
    }
    return false;
}

}  // namespace muslin
