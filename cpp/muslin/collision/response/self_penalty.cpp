// Cloth-cloth response, stage 1 inside the solve: each proximity pair found at x0 becomes a contact
// spring, an approach damper and a Coulomb friction damper in the implicit step, the cloth-cloth
// counterpart of the collider's penalty terms (collider_penalty.cpp; paper sec. 3.2, friction
// after BFA02 sec. 7.2).
#include <algorithm>
#include <cmath>
#include <tuple>

#include "muslin/collision/narrow_phase/closest_feature.hpp"
#include "muslin/collision/response/self_response.hpp"
#include "muslin/common/timer.hpp"

namespace muslin {

namespace {
// Cap of the friction damping while sticking, in units of m* / h (the collider's default stick_damping).
constexpr double kStickDamping = 1000.0;
}  // namespace

bool SelfContactResponse::is_face_on(const Stencil& s) {
    if (s.triangle >= 0)
        return is_inside_feature(-s.weight[1]) && is_inside_feature(-s.weight[2]) && is_inside_feature(-s.weight[3]);
    return is_inside_feature(s.weight[1]) && is_inside_feature(-s.weight[3]);  // edge-edge: s and u
}

void SelfContactResponse::assign_spring_shares(const MatX3& x0, std::vector<Stencil>& out, const Parallelism& par) const {
    // One spring per surface sheet near each vertex (closest_feature.hpp): the triangles beside
    // the closest one reach the vertex through their boundary with tilted normals, and an
    // edge-edge pair whose closest point nears an edge end hands over to that end's own
    // vertex-triangle pair (the collider's springs do the same, collider_penalty.cpp).
    // A closest point on an edge or corner of the sheet is reached through each of its
    // triangles: the vertex's pairs with the same normal count once (weigh_by_distinct_normals,
    // closest first), else a vertex over a mesh vertex had six springs and one a step later.
    // Each pair's share, then each vertex's, is its own: both loops run on the team.
    auto end_fade = [](double s) { return std::min(1.0, std::min(s, 1.0 - s) / 0.2); };
    // The closest-feature tests on the team, over the vertex-triangle pairs alone (they are all
    // the work, and come first in the list: an even split of the whole list left one thread idle).
    std::vector<size_t> vertex_triangle;
    for (size_t k = 0; k < out.size(); ++k) {
        Stencil& s = out[k];
        if (s.triangle >= 0) vertex_triangle.push_back(k);
        else s.spring_share = end_fade(s.weight[1]) * end_fade(-s.weight[3]);
    }
    parallel_for(static_cast<Index>(vertex_triangle.size()), par, [&](Index first, Index last) {
        for (Index j = first; j < last; ++j) {
            Stencil& s = out[vertex_triangle[j]];
            const Vec3 w(-s.weight[1], -s.weight[2], -s.weight[3]);
            s.spring_share = is_closest_feature(m_primitives, x0, s.triangle, w, x0.row(s.vertex[0]).transpose(), s.distance)
                                 ? 1.0 : 0.0;
        }
    });
    size_t kept = 0;  // the closest ones, in list order
    for (size_t j = 0; j < vertex_triangle.size(); ++j)
        if (out[vertex_triangle[j]].spring_share > 0.0) vertex_triangle[kept++] = vertex_triangle[j];
    vertex_triangle.resize(kept);
    std::sort(vertex_triangle.begin(), vertex_triangle.end(), [&](size_t a, size_t b) {
        return std::tie(out[a].vertex[0], out[a].distance, out[a].triangle) <
               std::tie(out[b].vertex[0], out[b].distance, out[b].triangle);
    });
    std::vector<size_t> group_begin;  // each vertex's run of vertex_triangle
    for (size_t q = 0; q < vertex_triangle.size(); ++q)
        if (q == 0 || out[vertex_triangle[q]].vertex[0] != out[vertex_triangle[q - 1]].vertex[0]) group_begin.push_back(q);
    group_begin.push_back(vertex_triangle.size());
    parallel_for(static_cast<Index>(group_begin.size()) - 1, par, [&](Index first, Index last) {
        std::vector<Vec3> normals;
        std::vector<double> weights;
        for (Index g = first; g < last; ++g) {
            normals.clear();
            for (size_t q = group_begin[g]; q < group_begin[g + 1]; ++q) normals.push_back(out[vertex_triangle[q]].normal);
            weigh_by_distinct_normals(normals, weights);
            for (size_t q = group_begin[g]; q < group_begin[g + 1]; ++q) out[vertex_triangle[q]].spring_share = weights[q - group_begin[g]];
        }
    });
}

void SelfContactResponse::add_penalty_terms(const MatX3& v0, const Vec3& gravity, double h,
                                            std::vector<DiagonalTerm>& terms, std::vector<CouplingTerm>& couplings,
                                            CollisionStats& stats) const {
    if (!has_penalty_terms()) return;
    ScopedTimer t(stats.coll_response);
    // A pair's gap g = n . sum_q w_q x_q (the stencil's weights: +1 / +(1-s) for the first side,
    // minus the barycentric weights for the second) and its energy k / 2 (d - g)^2 within the
    // contact distance d: the force on participant q is k (d - g) w_q n, equal and opposite on the
    // two sides.  The spring, in units of the pair's effective mass m* = 1 / sum_q w_q^2 / m_q (the
    // impulse's), does what the collider's does for a vertex: a layer resting under its own weight
    // sinks g h^2 / penalty_stiffness into the distance.
    // Its Hessian k (w w^T) (x) n n^T (and the approach damper's, alike) couples the four vertices,
    // outside the matrix's fixed pattern: the solve's operator applies it exactly (`couplings`),
    // and the matrix carries a diagonal D that dominates it (Gershgorin: k |w_q| sum_r |w_r| n n^T
    // on vertex q, sums over free participants) for the preconditioner, which the operator takes
    // out again.  A diagonal alone resists the motion the pair's sides share (the Hessian does not:
    // sum_q w_q = 0): two layers in contact falling together fell at a third of g.
    // First pass: the pairs that get a spring, with what the terms need; then per vertex in contact
    // (`slot_of`: the sorted free vertices of those pairs) what the friction's normal force estimate
    // needs (see below).  Storage scales with the contacts, not the mesh.
    struct Active {
        const Stencil* stencil;
        double m_eff, lever, vn, trial_vn, stop_force;
        Vec3 relative, fall;
    };
    std::vector<Active> active;
    for (const Stencil& s : m_proximity) {
        if (!(s.spring_share > 0.0)) continue;
        const double overlap = s.contact_distance - s.distance;
        double inverse = 0.0, lever = 0.0;
        Vec3 relative = Vec3::Zero(), fall = Vec3::Zero();
        for (int q = 0; q < 4; ++q) {
            const double im = m_inverse_mass[s.vertex[q]];
            inverse += s.weight[q] * s.weight[q] * im;
            if (im > 0.0) lever += std::abs(s.weight[q]), fall += s.weight[q] * gravity;
            relative += s.weight[q] * v0.row(s.vertex[q]).transpose();
        }
        if (!(inverse > 0.0)) continue;
        const Vec3& n = s.normal;
        const double vn = n.dot(relative), trial_vn = vn + h * n.dot(fall);
        // A pair in the landing band (outside the distance) gets its spring when the step, v0 plus a
        // step of gravity on the free side, would take it inside: the spring, linear in the step's
        // motion, then stops it at the distance instead of letting it fall g h^2 into it unchecked
        // and be thrown back out (the bounce that kept a layer on a layer moving at 0.1 m/s).
        // Only a pair whose closest points lie inside both features, where the gap is linear in the
        // motion along n: through a feature's boundary the normal tilts and the distance curves away
        // (a vertex sliding under a sheet's free edge would be predicted to hit it).
        if (!(overlap > 0.0) && !(is_face_on(s) && s.distance + h * trial_vn < s.contact_distance)) continue;
        const double m_eff = s.spring_share / inverse;
        // What stops the pair's trial approach in one step, were it alone.
        const double stop_force = std::max(0.0, -m_eff * trial_vn / h);
        active.push_back({&s, m_eff, lever, vn, trial_vn, stop_force, relative, fall});
    }
    // Their free vertices in increasing order (`vertices`) and each one's place in it (`slot`; a
    // dense table: sorting and searching the list instead cost half of this function).
    std::vector<Index> slot(m_inverse_mass.size(), -1), vertices;
    for (const Active& a : active)
        for (Index i : a.stencil->vertex)
            if (m_inverse_mass[i] > 0.0) slot[i] = 0;
    for (size_t i = 0; i < slot.size(); ++i)
        if (slot[i] == 0) {
            slot[i] = static_cast<Index>(vertices.size());
            vertices.push_back(static_cast<Index>(i));
        }
    auto slot_of = [&](Index i) { return slot[i]; };
    std::vector<double> stop_sum(vertices.size(), 0.0), stop_need(vertices.size(), 0.0);
    for (const Active& a : active)
        for (int q = 0; q < 4; ++q) {
            const Index i = a.stencil->vertex[q];
            if (m_inverse_mass[i] == 0.0) continue;
            const auto k = slot_of(i);
            stop_sum[k] += std::abs(a.stencil->weight[q]) * a.stop_force;
            stop_need[k] = std::max(stop_need[k], std::max(0.0, -a.trial_vn) / (h * m_inverse_mass[i]));
        }
    std::vector<Mat3> block(vertices.size(), Mat3::Zero());
    std::vector<Vec3> rhs(vertices.size(), Vec3::Zero());
    const Mat3 I = Mat3::Identity();
    for (const Active& a : active) {
        const Stencil& s = *a.stencil;
        const double overlap = s.contact_distance - s.distance, m_eff = a.m_eff, vn = a.vn;
        const Vec3& n = s.normal;
        const Mat3 nn = n * n.transpose();
        const double stiffness = m_settings.penalty_stiffness * m_eff / (h * h);
        // f_q = w_q F n with F the stencil's normal force; the implicit Euler rows get
        // h (f_q - h K_q v0) with K v0 the exact product k w_q n vn.
        double normal_force = stiffness * overlap;
        double rhs_normal = h * (stiffness * overlap - h * stiffness * vn);
        double normal_diagonal = h * h * stiffness;
        if (vn < 0.0 && overlap > 0.0) {
            // Inelastic approach: a damper c = m* / h on the relative normal velocity.
            const double damping = m_eff / h;
            rhs_normal -= h * damping * vn;
            normal_diagonal += h * damping;
            normal_force -= damping * vn;
        }
        // Coulomb friction as a damper on the relative tangential velocity, sized like the
        // collider's (collider_penalty.cpp) with the pair's effective mass.  The normal force it is
        // bounded by: the spring and damper at x0 (real forces: several pairs on a vertex add up),
        // or, where more, the pair's part in stopping its vertices' trial approach in one step (a
        // layer held at the distance by the springs' implicit part has no overlap at x0 but bears
        // its weight).  Each pair's stop_force would stop its vertices alone; the several pairs on a
        // vertex share its load, so each takes the fraction of it that makes their stop forces sum
        // to what stops the vertex, and of the mass it holds against sliding the same fraction (so
        // that pairs sharing a vertex stick together where the vertex alone would, and Coulomb's
        // bound holds for their sum).
        double tangential_diagonal = 0.0;
        Vec3 rhs_tangential = Vec3::Zero();
        double fraction = 0.0;
        if (s.friction > 0.0) {
            for (int q = 0; q < 4; ++q) {
                const Index i = s.vertex[q];
                if (m_inverse_mass[i] == 0.0) continue;
                const auto k = slot_of(i);
                if (stop_sum[k] > 0.0) fraction += std::abs(s.weight[q]) * std::min(1.0, stop_need[k] / stop_sum[k]);
            }
            fraction /= a.lever;
            normal_force = std::max(normal_force, fraction * a.stop_force);
        }
        if (s.friction > 0.0 && normal_force > 0.0 && fraction > 0.0) {
            // The trial slip: v0 and a step of gravity on the free side (a layer on a pinned slope);
            // gravity pulls two free sides alike.
            const Vec3 vt = a.relative - vn * n;
            const Vec3 trial = vt + h * (a.fall - n.dot(a.fall) * n);
            const double held_mass = fraction * m_eff, limit = s.friction * normal_force;
            const double cap = kStickDamping * held_mass / h;
            const double excess = held_mass * trial.norm() - h * limit;
            const double ct = excess <= 0.0 ? cap : std::min(cap, held_mass * limit / excess);
            tangential_diagonal = h * ct;
            rhs_tangential = -h * ct * vt;
        }
        // The friction damper stays a diagonal, which also resists the motion the sides share:
        // its sticking cap (1000 m* / h) in the operator would leave the preconditioner, which
        // sees only the diagonal, far from it.
        CouplingTerm coupling{s.vertex, s.weight, n, normal_diagonal, {}};
        for (int q = 0; q < 4; ++q) {
            const Index i = s.vertex[q];
            if (m_inverse_mass[i] == 0.0 || s.weight[q] == 0.0) continue;
            const double w = s.weight[q], lumped = std::abs(w) * a.lever;
            coupling.lumped[q] = lumped;
            const auto k = slot_of(i);
            block[k] += (lumped * normal_diagonal) * nn;
            rhs[k] += (w * rhs_normal) * n;
            if (tangential_diagonal > 0.0) {
                block[k] += (lumped * tangential_diagonal) * (I - nn);
                rhs[k] += w * rhs_tangential;
            }
        }
        couplings.push_back(coupling);
    }
    for (size_t k = 0; k < vertices.size(); ++k) terms.push_back({vertices[k], block[k], rhs[k]});
}

}  // namespace muslin
