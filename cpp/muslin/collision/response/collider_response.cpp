#include "muslin/collision/response/collider_response.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <tuple>

#include "muslin/common/timer.hpp"

namespace muslin {

ContactResponse::ContactResponse(const SceneModel& model, const std::vector<ColliderDesc>& colliders,
                                 const CollisionSettings& settings, SharedClothBvh& cloth_bvh)
    : m_model(model), m_settings(settings), m_cloth_primitives(model.topology().triangles()), m_cloth_bvh(cloth_bvh) {
    m_settings.validate();
    for (size_t c = 0; c < colliders.size(); ++c)
        m_colliders.push_back(std::make_unique<Collider>(colliders[c], static_cast<Index>(c)));
    m_proximity_estimate.resize(colliders.size());
    m_ccd_estimate.resize(colliders.size());
    m_proximity.resize(colliders.size());
    m_proximity_pairs.resize(colliders.size());
}

Collider& ContactResponse::collider(Index i) {
    if (i < 0 || i >= num_colliders())
        throw std::invalid_argument("collider index " + std::to_string(i) + " out of range: the scene has " +
                                    std::to_string(num_colliders()) + " colliders");
    return *m_colliders[i];
}

void ContactResponse::begin_step(double w0, double w1, const Parallelism& par, CollisionStats& stats) {
    ScopedTimer t(stats.coll_refit);
    // Margin = the collider's contact distance less the shared cloth tree's proximity margin: the
    // two together cover proximity at x0 and the thinner CCD pass over the swept step with one
    // refit, and the collider pass sees no more candidate pairs than with a cloth tree of its own.
    for (auto& c : m_colliders)
        c->begin_step(w0, w1, std::max(0.0, c->contact_distance() - m_cloth_bvh.proximity_margin()), par);
}

void ContactResponse::end_frame() {
    for (auto& c : m_colliders) c->end_frame();
}

ContactSet ContactResponse::detect(Index c, const MatX3& x0, const MatX3& x1, DetectionMode mode, double thickness,
                                   WorkEstimate& estimate, const Parallelism& par, CollisionStats& stats,
                                   const FeaturePairs* only) const {
    const Collider& col = *m_colliders[c];
    DetectionSettings ds;
    ds.mode = mode;
    ds.thickness_m = thickness;
    ds.traversal = m_settings.traversal;
    ds.traversal.threads = par.threads;
    DetectionStats dstats;
    const CollisionMeshView<Bvh::k> cloth{m_cloth_primitives, m_cloth_bvh.bvh(), x0, x1};
    const CollisionMeshView<Bvh::k> collider{col.primitives(), col.bvh(), col.x0(), col.x1()};
    ContactSet cs = only ? detect_pairs<Bvh::k>(cloth, collider, *only, ds, &dstats)
                         : detect_contacts<Bvh::k>(cloth, collider, ds, estimate, &dstats);
    stats.add(dstats);
    if (!m_model.every_cloth_sees_every_collider()) {
        // Cloths whose collision collection leaves collider c out pass through it: their contacts
        // are dropped (every cloth primitive lies in one cloth, named by any of its vertices).
        const MatX3i& tris = m_cloth_primitives.triangles();
        const auto& edges = m_cloth_primitives.edges();
        auto unseen = [&](Index vertex) { return !m_model.vertex_sees_collider(vertex, c); };
        cs.vt.erase(std::remove_if(cs.vt.begin(), cs.vt.end(), [&](const auto& k) { return unseen(k.vertex); }), cs.vt.end());
        cs.tv.erase(std::remove_if(cs.tv.begin(), cs.tv.end(), [&](const auto& k) { return unseen(tris(k.triangle, 0)); }),
                    cs.tv.end());
        cs.ee.erase(std::remove_if(cs.ee.begin(), cs.ee.end(), [&](const auto& k) { return unseen(edges[k.edge_a][0]); }),
                    cs.ee.end());
    }
    return cs;
}

Vec3 ContactResponse::collider_point_velocity(const Impact& k, double h) const {
    const Collider& col = *m_colliders[k.collider];
    if (k.kind == 0) return col.velocity(k.other, k.collider_weights, h);
    if (k.kind == 1) return col.velocity_of_vertex(k.other, h);
    const auto& e = col.primitives().edges()[k.other];
    const double u = k.collider_weights[0];
    return (1.0 - u) * col.velocity_of_vertex(e[0], h) + u * col.velocity_of_vertex(e[1], h);
}

Vec3 ContactResponse::collider_point(const Impact& k, const MatX3& x) const {
    const Collider& col = *m_colliders[k.collider];
    if (k.kind == 0) {
        const MatX3i& tri = col.primitives().triangles();
        Vec3 p = Vec3::Zero();
        for (int q = 0; q < 3; ++q) p += k.collider_weights[q] * x.row(tri(k.other, q)).transpose();
        return p;
    }
    if (k.kind == 1) return x.row(k.other).transpose();
    const auto& e = col.primitives().edges()[k.other];
    const double u = k.collider_weights[0];
    return (1.0 - u) * x.row(e[0]).transpose() + u * x.row(e[1]).transpose();
}

bool ContactResponse::spread_point_change(const Impact& k, const Vec3& target_change, MatX3& values) const {
    const VecX& mass = m_model.vertex_mass();
    const auto& free = m_model.free_mask();
    double inverse = 0.0;
    for (int q = 0; q < 3; ++q)
        if (k.cloth[q] >= 0 && free[k.cloth[q]]) inverse += k.weight[q] * k.weight[q] / mass[k.cloth[q]];
    if (!(inverse > 0.0)) return false;
    for (int q = 0; q < 3; ++q)
        if (k.cloth[q] >= 0 && free[k.cloth[q]])
            values.row(k.cloth[q]) += (k.weight[q] / mass[k.cloth[q]] / inverse) * target_change.transpose();
    return true;
}

void ContactResponse::detect_impacts(const MatX3& x0, const MatX3& x1, const Parallelism& par, std::vector<Impact>& out,
                                     CollisionStats& stats) {
    out.clear();
    {
        ScopedTimer t(stats.coll_refit);
        stats.cloth_refits += m_cloth_bvh.refit_swept(x0, x1, par);
    }
    const auto& free = m_model.free_mask();
    const MatX3i& cloth_tris = m_cloth_primitives.triangles();
    const auto& cloth_edges = m_cloth_primitives.edges();
    auto any_free = [&](const std::array<Index, 3>& v) {
        return (v[0] >= 0 && free[v[0]]) || (v[1] >= 0 && free[v[1]]) || (v[2] >= 0 && free[v[2]]);
    };
    // A pair that CCD finds comes within the CCD thickness during the step; a feature pair's distance
    // moves by at most the largest displacement of each side's vertices, so at x0 it was within the
    // thickness plus both sides' largest motion.  Where that is inside the contact distance, the pair
    // is one the step's proximity pass found, and CCD tests only those (the same contacts as a
    // traversal, without its k-DOP tests: most steps of a draped garment).
    const bool same_start = m_proximity_x0.rows() == x0.rows() && m_proximity_x0 == x0;
    const double cloth_motion = same_start && x0.rows() > 0 ? (x1 - x0).rowwise().norm().maxCoeff() : INFINITY;
    for (Index c = 0; c < num_colliders(); ++c) {
        const Collider& col = *m_colliders[c];
        const double thickness = m_settings.ccd_thickness_fraction * col.contact_distance();
        const double reach = thickness + cloth_motion + col.step_motion();
        const bool from_proximity = m_settings.ccd_from_proximity && reach < (1.0 - 1e-9) * col.contact_distance();
        stats.ccd_from_proximity += from_proximity;
        const ContactSet cs = detect(c, x0, x1, DetectionMode::continuous, thickness, m_ccd_estimate[c], par, stats,
                                     from_proximity ? &m_proximity_pairs[c] : nullptr);
        // A one-sided collider stops only cloth coming from its front (the impact would push it back
        // out the front); cloth crossing from behind passes.
        for (const VertexTriangleContact& k : cs.vt)
            if (free[k.vertex] && col.pushes_to_front(0, k.triangle, k.normal))
                out.push_back({0, c, k.triangle, {k.vertex, -1, -1}, {1.0, 0.0, 0.0}, k.weights, k.normal});
        for (const VertexTriangleContact& k : cs.tv) {
            // k.normal points from the cloth triangle towards the collider vertex: the cloth moves against it.
            // As for edges below: where the surface around the collider vertex is flat or concave,
            // a cloth face crossing it takes a cloth vertex through a face (or an edge across a
            // sharp or convex edge) first, and the face's own normal would stop the cloth along
            // itself: where a falling ribbon bent onto a plane, the plane's interior vertices stopped
            // its upright faces across its fall (485% yarn strain in the step).
            const std::array<Index, 3> v{cloth_tris(k.triangle, 0), cloth_tris(k.triangle, 1), cloth_tris(k.triangle, 2)};
            if (!any_free(v) || !col.pushes_to_front(1, k.vertex, -k.normal)) continue;
            Vec3 cloth_at_start = Vec3::Zero();
            for (int q = 0; q < 3; ++q) cloth_at_start += k.weights[q] * x0.row(v[q]).transpose();
            if (col.is_convex_vertex_towards(k.vertex, cloth_at_start))
                out.push_back({1, c, k.vertex, v, {k.weights[0], k.weights[1], k.weights[2]}, Vec3::Zero(), -k.normal});
        }
        for (const EdgeEdgeContact& k : cs.ee) {
            // edge_a: cloth edge, edge_b: collider edge; k.normal points from edge_b towards edge_a.
            // Across a flat or concave collider edge a crossing takes a cloth vertex through a face,
            // which the vertex-face impacts stop; there, edge impacts only duplicate them with
            // normals tilted off the surface, and the fail-safe then holds far more vertices than
            // cross.  A convex one, however smooth, can cut through a cloth edge between its
            // vertices (a sheet with 1 cm edges on the mannequin's chin).
            const auto& e = cloth_edges[k.edge_a];
            const double s = k.weights[0];
            const Vec3 cloth_at_start = (1.0 - s) * x0.row(e[0]).transpose() + s * x0.row(e[1]).transpose();
            if (!col.is_sharp_edge(k.edge_b) && !col.is_convex_edge_towards(k.edge_b, cloth_at_start)) continue;
            if (!col.pushes_to_front(2, k.edge_b, k.normal)) continue;
            const std::array<Index, 3> v{e[0], e[1], -1};
            if (any_free(v)) out.push_back({2, c, k.edge_b, v, {1.0 - s, s, 0.0}, Vec3(k.weights[1], 0.0, 0.0), k.normal});
        }
    }
    stats.impacts += static_cast<std::int64_t>(out.size());
    // Per collider each list is sorted; order all by (cloth vertices, kind, collider, other).
    std::sort(out.begin(), out.end(), [](const Impact& a, const Impact& b) {
        return std::tie(a.cloth, a.kind, a.collider, a.other) < std::tie(b.cloth, b.kind, b.collider, b.other);
    });
}

}  // namespace muslin
