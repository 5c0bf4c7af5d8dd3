// Collider response, stage 1: proximity at the step start -> penalty springs, normal dampers and
// Coulomb friction dampers on the cloth vertices' diagonal blocks of the implicit step (paper
// sec. 3.2; friction after BFA02 sec. 7.2, taken into the implicit solve).
#include <algorithm>
#include <cmath>
#include <tuple>

#include "muslin/collision/narrow_phase/closest_feature.hpp"
#include "muslin/collision/response/collider_response.hpp"
#include "muslin/common/timer.hpp"

namespace muslin {

namespace {

// One proximity contact as seen from the cloth vertex it acts on.  Collider-vertex-vs-cloth-triangle
// and edge-edge contacts are spread over the cloth triangle's corners / the cloth edge's ends
// (lumped: each gets `weight` of a vertex contact on its own diagonal block, so no off-diagonal
// blocks).
struct VertexContact {
    Index vertex;
    double distance;
    Index collider;
    int kind;     // 0: cloth vertex vs collider triangle, 1: collider vertex vs cloth triangle, 2: edge vs edge
    Index other;  // the collider triangle (kind 0), vertex (kind 1) or edge (kind 2)
    double weight;
    Vec3 normal;  // unit, from the collider towards the cloth vertex
    Vec3 collider_velocity;
    auto key() const { return std::make_tuple(vertex, kind != 0, distance, collider, kind, other); }
};

// Lumped contacts fade out where the closest point on the cloth reaches a cloth vertex (collider
// vertex vs cloth triangle) or an end of either edge (edge-edge): there the cloth vertex's own
// contact with the same collider point takes over, with the same distance and normal.
double fade_towards_ends(double s) { return std::min(1.0, std::min(s, 1.0 - s) / 0.2); }
double fade_towards_corners(const Vec3& w) { return std::min(1.0, 2.0 * (1.0 - w.maxCoeff())); }

// The normal force a contact exerts over this step, spring and damper at the step's end velocity
// (implicit Euler of a lone point of mass m under gravity).  Friction's bound takes the larger of it
// and the force at x0: the step's force is the larger where gravity presses a point deeper into its
// layer (a sheet laid on an incline sinks over its first steps; bounded by the x0 force alone it slid
// 1.39 mm with mu = 1.2 tan(angle) at 1/72 s steps), the x0 force on a landing, where the spring
// stops the approach within the step (bounded by the step's force alone, the landing grip halved
// and the paper dress landed at 1/72 s with 80% yarn strain).  At rest the two agree.
double step_normal_force(double m, double vn, double gravity_n, double overlap, double stiffness, double damping,
                         double h) {
    const double vn_end = (m * vn + h * (stiffness * overlap + m * gravity_n)) / (m + h * h * stiffness + h * damping);
    return std::max(0.0, stiffness * (overlap - h * vn_end) - damping * vn_end);
}

}  // namespace

void ContactResponse::detect_proximity(const MatX3& x0, const Parallelism& par, CollisionStats& stats) {
    {
        ScopedTimer t(stats.coll_refit);
        stats.cloth_refits += m_cloth_bvh.refit_static(x0, par);
    }
    for (Index c = 0; c < num_colliders(); ++c) {
        const Collider& col = *m_colliders[c];
        ContactSet cs = detect(c, x0, x0, DetectionMode::proximity, col.contact_distance(), m_proximity_estimate[c],
                               par, stats);
        FeaturePairs& pairs = m_proximity_pairs[c];
        pairs.vt.clear();
        pairs.tv.clear();
        pairs.ee.clear();
        for (const VertexTriangleContact& k : cs.vt) pairs.vt.push_back({k.vertex, k.triangle});
        for (const VertexTriangleContact& k : cs.tv) pairs.tv.push_back({k.vertex, k.triangle});
        for (const EdgeEdgeContact& k : cs.ee) pairs.ee.push_back({k.edge_a, k.edge_b});
        // One contact per surface sheet near each point (closest_feature.hpp), for cloth vertices
        // against the collider and collider vertices against the cloth: what makes the springs
        // continuous across collider vertices and edges.
        ScopedTimer t(stats.coll_traversal);
        const std::int64_t before = static_cast<std::int64_t>(cs.vt.size() + cs.tv.size());
        auto vt_far = [&](const VertexTriangleContact& k) {
            return !is_closest_feature(col.primitives(), col.x0(), k.triangle, k.weights, x0.row(k.vertex).transpose(),
                                       k.distance);
        };
        auto tv_far = [&](const VertexTriangleContact& k) {
            return !is_closest_feature(m_cloth_primitives, x0, k.triangle, k.weights, col.x0().row(k.vertex).transpose(),
                                       k.distance);
        };
        cs.vt.erase(std::remove_if(cs.vt.begin(), cs.vt.end(), vt_far), cs.vt.end());
        cs.tv.erase(std::remove_if(cs.tv.begin(), cs.tv.end(), tv_far), cs.tv.end());
        stats.filtered_pairs += before - static_cast<std::int64_t>(cs.vt.size() + cs.tv.size());
        m_proximity[c] = std::move(cs);
    }
    m_proximity_x0 = x0;
}

void ContactResponse::add_penalty_terms(const MatX3& v0, const Vec3& gravity, double h, std::vector<DiagonalTerm>& terms,
                                        CollisionStats& stats) {
    ScopedTimer t(stats.coll_response);
    std::vector<VertexContact> contacts;
    std::vector<Vec3> normals;
    std::vector<double> weights;
    const MatX3i& cloth_tris = m_cloth_primitives.triangles();
    for (Index c = 0; c < num_colliders(); ++c) {
        const Collider& col = *m_colliders[c];
        const ContactSet& cs = m_proximity[c];
        for (const VertexTriangleContact& k : cs.vt) {
            const Vec3 vel = col.velocity(k.triangle, k.weights, h);
            if (col.pushes_to_front(0, k.triangle, k.normal)) {
                contacts.push_back({k.vertex, k.distance, c, 0, k.triangle, 1.0, k.normal, vel});
            } else {
                // Behind a one-sided face: pushed out to its front, the depth behind it counting as
                // overlap (signed distance -distance).
                const Vec3 front = col.front_normal(k.triangle);
                if (front.squaredNorm() > 0.0) contacts.push_back({k.vertex, -k.distance, c, 0, k.triangle, 1.0, front, vel});
            }
        }
        // Collider corners (k.vertex: collider vertex; k.normal points from the cloth triangle to
        // it), each against the cloth triangles closest to it, closest first, weighed like a cloth
        // vertex's contacts (a fold may bring two layers within reach).
        for (size_t begin = 0; begin < cs.tv.size();) {
            size_t end = begin;
            while (end < cs.tv.size() && cs.tv[end].vertex == cs.tv[begin].vertex) ++end;
            std::vector<const VertexTriangleContact*> group;
            for (size_t q = begin; q < end; ++q) group.push_back(&cs.tv[q]);
            std::sort(group.begin(), group.end(), [](const VertexTriangleContact* a, const VertexTriangleContact* b) {
                return std::tie(a->distance, a->triangle) < std::tie(b->distance, b->triangle);
            });
            normals.clear();
            for (const VertexTriangleContact* k : group) normals.push_back(k->normal);
            weigh_by_distinct_normals(normals, weights);
            for (size_t q = 0; q < group.size(); ++q) {
                const VertexTriangleContact& k = *group[q];
                if (!col.pushes_to_front(1, k.vertex, -k.normal)) continue;  // behind a one-sided surface
                const double fade = weights[q] * fade_towards_corners(k.weights);
                const Vec3 vel = col.velocity_of_vertex(k.vertex, h);
                for (int corner = 0; corner < 3; ++corner)
                    if (fade * k.weights[corner] > 1e-6)
                        contacts.push_back({cloth_tris(k.triangle, corner), k.distance, c, 1, k.vertex,
                                            fade * k.weights[corner], -k.normal, vel});
            }
            begin = end;
        }
        // Cloth edge vs collider edge (a garment over a sharp collider edge): spread over the cloth
        // edge's two vertices like the collider-vertex contacts, so cloth edges keep the contact
        // distance from collider edges as vertices do from faces (without it they slide to within
        // the CCD thickness and the stopping impulses, not the springs, hold the cloth up).
        const auto& cloth_edges = m_cloth_primitives.edges();
        const auto& collider_edges = col.primitives().edges();
        for (const EdgeEdgeContact& k : cs.ee) {
            if (!col.is_sharp_edge(k.edge_b)) continue;  // a smooth edge's faces hold the cloth already
            if (!col.pushes_to_front(2, k.edge_b, k.normal)) continue;  // behind a one-sided surface
            const auto& e = cloth_edges[k.edge_a];
            const auto& ce = collider_edges[k.edge_b];
            const double s = k.weights[0], u = k.weights[1];
            const double fade = fade_towards_ends(s) * fade_towards_ends(u);
            const Vec3 vel = (1.0 - u) * col.velocity_of_vertex(ce[0], h) + u * col.velocity_of_vertex(ce[1], h);
            const double w[2] = {1.0 - s, s};
            for (int end = 0; end < 2; ++end)
                if (fade * w[end] > 1e-6) contacts.push_back({e[end], k.distance, c, 2, k.edge_b, fade * w[end], k.normal, vel});
        }
    }

    std::sort(contacts.begin(), contacts.end(), [](const VertexContact& a, const VertexContact& b) { return a.key() < b.key(); });
    const VecX& mass = m_model.vertex_mass();
    const auto& free = m_model.free_mask();
    const Mat3 I = Mat3::Identity();
    for (size_t begin = 0; begin < contacts.size();) {
        const Index i = contacts[begin].vertex;
        size_t end = begin;
        while (end < contacts.size() && contacts[end].vertex == i) ++end;
        if (!free[i]) {
            begin = end;
            continue;
        }
        DiagonalTerm term;
        term.vertex = i;
        // The vertex's own contacts (kind 0, first in key order, closest first) are weighed by
        // distinct normals; lumped shares of corner and edge contacts add to them as they are.
        normals.clear();
        for (size_t q = begin; q < end && contacts[q].kind == 0; ++q) normals.push_back(contacts[q].normal);
        weigh_by_distinct_normals(normals, weights);
        const double m = mass[i];
        for (size_t q = begin; q < end; ++q) {
            VertexContact k = contacts[q];
            if (k.kind == 0) k.weight = weights[q - begin];
            if (!(k.weight > 0.0)) continue;
            const Vec3& n = k.normal;
            const Collider& col = *m_colliders[k.collider];
            const double overlap = std::max(0.0, col.contact_distance() - k.distance);
            const Mat3 nn = n * n.transpose();
            const Vec3 v_rel = v0.row(i).transpose() - k.collider_velocity;
            const double vn = n.dot(v_rel);
            // Spring f = k (distance - d) n, linearized implicitly: A += h^2 k nn^T, b += h (f - h k nn^T v).
            const double stiffness = k.weight * m_settings.penalty_stiffness * m / (h * h);
            term.block += (h * h * stiffness) * nn;
            term.rhs += h * (stiffness * overlap - h * stiffness * vn) * n;
            // Inelastic approach: a normal damper c = m / h takes out about half the approach
            // velocity in this step (the CCD pass stops whatever still reaches the surface).
            const double damping = vn < 0.0 ? k.weight * m / h : 0.0;
            if (vn < 0.0) {
                term.block += (h * damping) * nn;
                term.rhs -= h * damping * vn * n;
            }
            const double normal_force = std::max(stiffness * overlap - damping * vn,
                                                 step_normal_force(k.weight * m, vn, gravity.dot(n), overlap, stiffness, damping, h));
            // Coulomb friction as tangential damping c_t (I - nn^T) (BFA02 sec. 7.2, taken into the
            // implicit step).  With u the trial tangential velocity (v0 plus a step of gravity), a
            // lone vertex of mass m ends the step at v_t = m u / (m + h c_t).  Sticking (stopping it
            // needs at most mu Fn): c_t = stick_damping m / h.  Sliding: c_t such that the friction
            // force c_t |v_t| is exactly mu Fn, i.e. v_t = u - h mu Fn / m.
            const double mu = m_model.friction_with(i, col.friction());
            if (mu > 0.0 && normal_force > 0.0) {
                const Vec3 vt = v_rel - vn * n;
                const Vec3 trial = vt + h * (gravity - gravity.dot(n) * n);
                const double mw = k.weight * m, limit = mu * normal_force;
                const double cap = k.weight * m_settings.stick_damping * m / h;
                const double excess = mw * trial.norm() - h * limit;
                const double ct = excess <= 0.0 ? cap : std::min(cap, mw * limit / excess);
                term.block += (h * ct) * (I - nn);
                term.rhs -= h * ct * vt;
            }
            ++stats.contacts;
        }
        terms.push_back(term);
        begin = end;
    }
}

}  // namespace muslin
