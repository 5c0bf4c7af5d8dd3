#include "muslin/collision/response.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <tuple>

#include "muslin/collision/detector.hpp"
#include "muslin/common/timer.hpp"

namespace muslin {

namespace {

// One proximity contact as seen from the cloth vertex it acts on.  Collider-vertex-vs-cloth-triangle
// contacts are spread over the triangle's corners with their barycentric weights (lumped: each
// corner gets weight w of a vertex contact on its own diagonal block, so no off-diagonal blocks).
struct VertexContact {
    Index vertex;
    double distance;
    Index collider;
    int kind;     // 0: cloth vertex vs collider triangle, 1: collider vertex vs cloth triangle, 2: edge vs edge
    Index other;  // the collider triangle (kind 0), vertex (kind 1) or edge (kind 2)
    double weight;
    Vec3 normal;  // unit, from the collider towards the cloth vertex
    Vec3 collider_velocity;
    auto key() const { return std::make_tuple(vertex, distance, collider, kind, other); }
};

// Normals closer than this (cos ~8 degrees) are the same contact seen through neighbouring
// triangles of one surface (a vertex above an edge or a corner of a tessellated sphere): only the
// closest counts, or the force would double wherever two faces meet.
constexpr double kSameNormal = 0.99;

// A collider edge is a feature cloth can hang on when it bounds the surface or its two faces meet
// at more than ~10 degrees.  Across smoother edges the faces' own contacts keep cloth vertices at the
// thickness, and an extra edge contact (its normal tilted towards the edge) only adds friction: a
// sheet on a two-triangle incline stopped sliding on the diagonal.
bool sharp_edge(const Collider& col, Index edge) {
    const auto [begin, end] = col.primitives().triangles_of_edge(edge);
    if (end - begin != 2) return true;
    const MatX3i& t = col.primitives().triangles();
    auto normal = [&](Index f) {
        const Vec3 a = col.x0().row(t(f, 0)).transpose();
        return Vec3((col.x0().row(t(f, 1)).transpose() - a).cross(col.x0().row(t(f, 2)).transpose() - a));
    };
    const Vec3 n0 = normal(begin[0]), n1 = normal(begin[1]);
    return n0.dot(n1) < 0.985 * n0.norm() * n1.norm();
}

}  // namespace

void CollisionSettings::validate() const {
    auto fail = [](const std::string& what) { throw std::invalid_argument(what); };
    if (!(std::isfinite(penalty_stiffness) && penalty_stiffness > 0.0 && penalty_stiffness <= 1e6))
        fail("collision penalty_stiffness must be in (0, 1e6] (units of m / h^2, e.g. 1); got " + std::to_string(penalty_stiffness));
    if (!(std::isfinite(stick_damping) && stick_damping > 0.0 && stick_damping <= 1e9))
        fail("collision stick_damping must be in (0, 1e9] (units of m / h, e.g. 1000); got " + std::to_string(stick_damping));
    if (!(ccd_thickness_fraction > 0.0 && ccd_thickness_fraction <= 1.0))
        fail("collision ccd_thickness_fraction must be in (0, 1] (e.g. 0.1); got " + std::to_string(ccd_thickness_fraction));
    if (impulse_iterations < 1 || impulse_iterations > 1000)
        fail("collision impulse_iterations must be in [1, 1000] (e.g. 4); got " + std::to_string(impulse_iterations));
}

ContactResponse::ContactResponse(const SceneModel& model, const std::vector<ColliderDesc>& colliders,
                                 const CollisionSettings& settings)
    : m_model(model),
      m_settings(settings),
      m_cloth_primitives(model.topology().triangles()),
      m_cloth_bvh(model.rest(), model.topology().triangles()) {
    m_settings.validate();
    for (size_t c = 0; c < colliders.size(); ++c)
        m_colliders.push_back(std::make_unique<Collider>(colliders[c], static_cast<Index>(c)));
    m_proximity_estimate.resize(colliders.size());
    m_ccd_estimate.resize(colliders.size());
}

Collider& ContactResponse::collider(Index i) {
    if (i < 0 || i >= num_colliders())
        throw std::invalid_argument("collider index " + std::to_string(i) + " out of range: the scene has " +
                                    std::to_string(num_colliders()) + " colliders");
    return *m_colliders[i];
}

void ContactResponse::begin_step(double w0, double w1, const Parallelism& par, CollisionStats& stats) {
    ScopedTimer t(stats.refit);
    // Margin = the collider's thickness: covers proximity at x0 (cloth refitted with margin 0) and
    // the thinner CCD pass over the swept step with one refit.
    for (auto& c : m_colliders) c->begin_step(w0, w1, c->thickness(), par);
}

void ContactResponse::end_frame() {
    for (auto& c : m_colliders) c->end_frame();
}

void ContactResponse::penalty_terms(const MatX3& x0, const MatX3& v0, const Vec3& gravity, double h, const Parallelism& par,
                                    std::vector<DiagonalTerm>& terms, CollisionStats& stats) {
    terms.clear();
    {
        ScopedTimer t(stats.refit);
        m_cloth_bvh.refit(x0, 0.0, par);
    }
    std::vector<VertexContact> contacts;
    const MatX3i& cloth_tris = m_cloth_primitives.triangles();
    for (Index c = 0; c < num_colliders(); ++c) {
        const Collider& col = *m_colliders[c];
        const ContactSet cs = detect(c, x0, x0, DetectionMode::proximity, col.thickness(), m_proximity_estimate[c], par, stats);
        ScopedTimer t(stats.response);
        for (const VertexTriangleContact& k : cs.vt)
            contacts.push_back({k.vertex, k.distance, c, 0, k.triangle, 1.0, k.normal, col.velocity(k.triangle, k.weights, h)});
        for (const VertexTriangleContact& k : cs.tv) {
            // k.vertex: collider vertex; k.normal points from the cloth triangle to it.
            const Vec3 vel = col.velocity_of_vertex(k.vertex, h);
            for (int corner = 0; corner < 3; ++corner)
                if (k.weights[corner] > 1e-6)
                    contacts.push_back({cloth_tris(k.triangle, corner), k.distance, c, 1, k.vertex, k.weights[corner],
                                        -k.normal, vel});
        }
        // Cloth edge vs collider edge (a garment over a sharp collider edge): spread over the cloth
        // edge's two vertices like the collider-vertex contacts, so cloth edges keep the thickness
        // from collider edges as vertices do from faces (without it they slid to within the CCD
        // thickness and the stopping impulses, not the springs, had to hold the cloth up).
        const auto& cloth_edges = m_cloth_primitives.edges();
        const auto& collider_edges = col.primitives().edges();
        for (const EdgeEdgeContact& k : cs.ee) {
            if (!sharp_edge(col, k.edge_b)) continue;  // a smooth edge's faces hold the cloth already
            const auto& e = cloth_edges[k.edge_a];
            const auto& ce = collider_edges[k.edge_b];
            const double s = k.weights[0], u = k.weights[1];
            const Vec3 vel = (1.0 - u) * col.velocity_of_vertex(ce[0], h) + u * col.velocity_of_vertex(ce[1], h);
            const double w[2] = {1.0 - s, s};
            for (int end = 0; end < 2; ++end)
                if (w[end] > 1e-6) contacts.push_back({e[end], k.distance, c, 2, k.edge_b, w[end], k.normal, vel});
        }
    }

    ScopedTimer t(stats.response);
    std::sort(contacts.begin(), contacts.end(), [](const VertexContact& a, const VertexContact& b) { return a.key() < b.key(); });
    const VecX& mass = m_model.vertex_mass();
    const auto& free = m_model.free_mask();
    const Mat3 I = Mat3::Identity();
    std::vector<Vec3> kept;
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
        kept.clear();
        const double m = mass[i];
        for (size_t q = begin; q < end; ++q) {
            const VertexContact& k = contacts[q];
            const Vec3& n = k.normal;
            bool duplicate = false;
            for (const Vec3& other : kept) duplicate = duplicate || n.dot(other) > kSameNormal;
            if (duplicate) continue;
            kept.push_back(n);
            const Collider& col = *m_colliders[k.collider];
            const double overlap = std::max(0.0, col.thickness() - k.distance);
            const Mat3 nn = n * n.transpose();
            const Vec3 v_rel = v0.row(i).transpose() - k.collider_velocity;
            const double vn = n.dot(v_rel);
            // Spring f = k (thickness - d) n, linearized implicitly: A += h^2 k nn^T, b += h (f - h k nn^T v).
            const double stiffness = k.weight * m_settings.penalty_stiffness * m / (h * h);
            term.block += (h * h * stiffness) * nn;
            term.rhs += h * (stiffness * overlap - h * stiffness * vn) * n;
            double normal_force = stiffness * overlap;
            if (vn < 0.0) {
                // Inelastic approach: a normal damper c = m / h takes out about half the approach
                // velocity in this step (the CCD pass stops whatever still reaches the surface).
                const double damping = k.weight * m / h;
                term.block += (h * damping) * nn;
                term.rhs -= h * damping * vn * n;
                normal_force -= damping * vn;
            }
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

ContactSet ContactResponse::detect(Index c, const MatX3& x0, const MatX3& x1, DetectionMode mode, double thickness,
                                   WorkEstimate& estimate, const Parallelism& par, CollisionStats& stats) const {
    const Collider& col = *m_colliders[c];
    DetectionSettings ds;
    ds.mode = mode;
    ds.thickness_m = thickness;
    ds.traversal = m_settings.traversal;
    ds.traversal.threads = par.threads;
    DetectionStats dstats;
    ContactSet cs = detect_contacts<Bvh::k>({m_cloth_primitives, m_cloth_bvh, x0, x1},
                                            {col.primitives(), col.bvh(), col.x0(), col.x1()}, ds, estimate, &dstats);
    stats.add(dstats);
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
        ScopedTimer t(stats.refit);
        m_cloth_bvh.refit(x0, x1, 0.0, par);
    }
    const auto& free = m_model.free_mask();
    const MatX3i& cloth_tris = m_cloth_primitives.triangles();
    const auto& cloth_edges = m_cloth_primitives.edges();
    auto any_free = [&](const std::array<Index, 3>& v) {
        return (v[0] >= 0 && free[v[0]]) || (v[1] >= 0 && free[v[1]]) || (v[2] >= 0 && free[v[2]]);
    };
    for (Index c = 0; c < num_colliders(); ++c) {
        const Collider& col = *m_colliders[c];
        const ContactSet cs = detect(c, x0, x1, DetectionMode::continuous,
                                     m_settings.ccd_thickness_fraction * col.thickness(), m_ccd_estimate[c], par, stats);
        for (const VertexTriangleContact& k : cs.vt)
            if (free[k.vertex]) out.push_back({0, c, k.triangle, {k.vertex, -1, -1}, {1.0, 0.0, 0.0}, k.weights, k.normal});
        for (const VertexTriangleContact& k : cs.tv) {
            // k.normal points from the cloth triangle towards the collider vertex: the cloth moves against it.
            const std::array<Index, 3> v{cloth_tris(k.triangle, 0), cloth_tris(k.triangle, 1), cloth_tris(k.triangle, 2)};
            if (any_free(v)) out.push_back({1, c, k.vertex, v, {k.weights[0], k.weights[1], k.weights[2]}, Vec3::Zero(), -k.normal});
        }
        for (const EdgeEdgeContact& k : cs.ee) {
            // edge_a: cloth edge, edge_b: collider edge; k.normal points from edge_b towards edge_a.
            // Across a smooth collider edge a crossing takes a cloth vertex through a face, which the
            // vertex-face impacts stop; there, edge impacts only duplicated them with normals tilted
            // off the surface (the ribbon's fail-safe then held 6,540 vertices).
            if (!sharp_edge(col, k.edge_b)) continue;
            const auto& e = cloth_edges[k.edge_a];
            const std::array<Index, 3> v{e[0], e[1], -1};
            const double s = k.weights[0];
            if (any_free(v)) out.push_back({2, c, k.edge_b, v, {1.0 - s, s, 0.0}, Vec3(k.weights[1], 0.0, 0.0), k.normal});
        }
    }
    // Per collider each list is sorted; order all by (cloth vertices, kind, collider, other).
    std::sort(out.begin(), out.end(), [](const Impact& a, const Impact& b) {
        return std::tie(a.cloth, a.kind, a.collider, a.other) < std::tie(b.cloth, b.kind, b.collider, b.other);
    });
}

void ContactResponse::resolve_impacts(const MatX3& x0, MatX3& x1, MatX3& v1, double h, const Parallelism& par,
                                      CollisionStats& stats) {
    std::vector<Impact> impacts;
    auto point = [](const Impact& k, const MatX3& m) {
        Vec3 p = Vec3::Zero();
        for (int q = 0; q < 3; ++q)
            if (k.cloth[q] >= 0) p += k.weight[q] * m.row(k.cloth[q]).transpose();
        return p;
    };
    auto update_positions = [&](const Impact& k) {
        for (int q = 0; q < 3; ++q)
            if (k.cloth[q] >= 0) x1.row(k.cloth[q]) = x0.row(k.cloth[q]) + h * v1.row(k.cloth[q]);
    };
    for (int pass = 0; pass < m_settings.impulse_iterations; ++pass) {
        detect_impacts(x0, x1, par, impacts, stats);
        if (pass == 0) stats.impacts = static_cast<int>(impacts.size());
        if (impacts.empty()) return;
        ++stats.impulse_passes;
        ScopedTimer t(stats.response);
        // Stopping impulses (BFA02 sec. 7.1, infinite-mass collider): remove the cloth point's
        // approaching normal velocity relative to the collider point; friction takes
        // min(1, mu |dv_n| / |v_t|) of the tangential velocity.  Impacts are applied one at a time
        // in sorted order (Gauss-Seidel), so the result is fixed whatever the threads.
        for (const Impact& k : impacts) {
            const Collider& col = *m_colliders[k.collider];
            const Vec3 v_rel = point(k, v1) - collider_point_velocity(k, h);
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

    // Fail-safe, part 1: impacts that remain after the impulse passes (e.g. sliding across
    // neighbouring faces of a curved surface, or numerically grazing the plane) are moved apart along
    // the normal (at the end of the step) to the CCD thickness, and lose any approaching normal
    // velocity.  A cloth vertex goes in front of the collider face's plane.
    detect_impacts(x0, x1, par, impacts, stats);
    if (impacts.empty()) return;
    {
        ScopedTimer t(stats.response);
        std::vector<char> counted(x1.rows(), 0);
        for (const Impact& k : impacts) {
            const Collider& col = *m_colliders[k.collider];
            const double target = m_settings.ccd_thickness_fraction * col.thickness();
            Vec3 n = k.normal, anchor;
            if (k.kind == 0) {
                const MatX3i& tri = col.primitives().triangles();
                const Vec3 a = col.x1().row(tri(k.other, 0)).transpose();
                const Vec3 b = col.x1().row(tri(k.other, 1)).transpose();
                const Vec3 c = col.x1().row(tri(k.other, 2)).transpose();
                Vec3 face = (b - a).cross(c - a);
                if (face.squaredNorm() > 0.0) n = (face.dot(k.normal) < 0.0 ? -1.0 : 1.0) * face.normalized();
                anchor = a;
            } else if (k.kind == 1) {
                anchor = col.x1().row(k.other).transpose();
            } else {
                const auto& e = col.primitives().edges()[k.other];
                const double u = k.collider_weights[0];
                anchor = (1.0 - u) * col.x1().row(e[0]).transpose() + u * col.x1().row(e[1]).transpose();
            }
            const double s = n.dot(point(k, x1) - anchor);
            if (s < target) spread_point_change(k, (target - s) * n, x1);
            const double vn = n.dot(point(k, v1) - collider_point_velocity(k, h));
            if (vn < 0.0) spread_point_change(k, -vn * n, v1);
            for (int q = 0; q < 3; ++q)
                if (k.cloth[q] >= 0 && !counted[k.cloth[q]]) {
                    counted[k.cloth[q]] = 1;
                    ++stats.projected;
                }
        }
    }
    // Fail-safe, part 2: the cloth vertices of whatever still crosses are held where they started,
    // carried by the collider's motion (for static colliders exactly at x0, which was
    // collision-free), repeated until CCD finds nothing (holding a vertex can expose a neighbour).
    const auto& free = m_model.free_mask();
    for (int pass = 0; pass < 16; ++pass) {
        detect_impacts(x0, x1, par, impacts, stats);
        if (impacts.empty()) return;
        ScopedTimer t(stats.response);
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
                ++stats.frozen;
                changed = true;
            }
        }
        if (!changed) return;
    }
}

}  // namespace muslin
