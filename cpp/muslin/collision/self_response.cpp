#include "muslin/collision/self_response.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <string>

#include "muslin/collision/ccd.hpp"
#include "muslin/collision/detector.hpp"
#include "muslin/collision/proximity.hpp"
#include "muslin/common/timer.hpp"

namespace muslin {

namespace {

Index find_root(std::vector<Index>& parent, Index i) {
    while (parent[i] != i) {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    return i;
}

// Smaller root wins, so the zone structure depends only on the (sorted) impact list.
void unite(std::vector<Index>& parent, Index a, Index b) {
    a = find_root(parent, a);
    b = find_root(parent, b);
    if (a == b) return;
    if (a < b) parent[b] = a;
    else parent[a] = b;
}

// Rotation by the vector theta (axis * angle), Rodrigues' formula.
Mat3 rotation(const Vec3& theta) {
    const double angle = theta.norm();
    if (angle < 1e-300) return Mat3::Identity();
    const Vec3 k = theta / angle;
    Mat3 K;
    K << 0.0, -k.z(), k.y(), k.z(), 0.0, -k.x(), -k.y(), k.x(), 0.0;
    return Mat3::Identity() + std::sin(angle) * K + (1.0 - std::cos(angle)) * K * K;
}

}  // namespace

void SelfCollisionSettings::validate() const {
    auto fail = [](const std::string& what) { throw std::invalid_argument(what); };
    if (!(std::isfinite(thickness_m) && thickness_m > 0.0 && thickness_m <= 1.0))
        fail("self_thickness_m must be in (0, 1] metres (e.g. 0.003); got " + std::to_string(thickness_m));
    if (!(ccd_thickness_fraction > 0.0 && ccd_thickness_fraction <= 1.0))
        fail("self ccd_thickness_fraction must be in (0, 1] (e.g. 0.1); got " + std::to_string(ccd_thickness_fraction));
    if (!(repulsion_rate >= 0.0 && repulsion_rate <= 1.0))
        fail("self repulsion_rate must be in [0, 1] (e.g. 0.1); got " + std::to_string(repulsion_rate));
    if (impulse_iterations < 0 || impulse_iterations > 1000)
        fail("self impulse_iterations must be in [0, 1000] (e.g. 4); got " + std::to_string(impulse_iterations));
    if (zone_iterations < 0 || zone_iterations > 1000)
        fail("self zone_iterations must be in [0, 1000] (e.g. 16); got " + std::to_string(zone_iterations));
}

SelfContactResponse::SelfContactResponse(const SceneModel& model, const SelfCollisionSettings& settings)
    : m_model(model),
      m_settings(settings),
      m_primitives(model.topology().triangles()),
      m_bvh(model.rest(), model.topology().triangles()) {
    m_settings.validate();
    const VecX& mass = model.vertex_mass();
    m_inverse_mass.resize(mass.size());
    for (Index i = 0; i < mass.size(); ++i)
        m_inverse_mass[i] = (model.free_mask()[i] && mass[i] > 0.0) ? 1.0 / mass[i] : 0.0;

    const MatX3i& tris = m_primitives.triangles();
    const Index nv = model.num_vertices(), nt = m_primitives.num_triangles();
    std::vector<std::vector<Index>> tris_of(nv);
    for (Index f = 0; f < nt; ++f)
        for (int c = 0; c < 3; ++c) tris_of[tris(f, c)].push_back(f);
    auto has = [&](Index f, Index v) { return tris(f, 0) == v || tris(f, 1) == v || tris(f, 2) == v; };
    auto disjoint = [&](Index f, Index g) { return !has(g, tris(f, 0)) && !has(g, tris(f, 1)) && !has(g, tris(f, 2)); };
    // Triangles within one triangle of f's vertices (sorted, unique).
    auto near = [&](const std::vector<Index>& faces) {
        std::vector<Index> out;
        for (Index f : faces)
            for (int c = 0; c < 3; ++c) out.insert(out.end(), tris_of[tris(f, c)].begin(), tris_of[tris(f, c)].end());
        std::sort(out.begin(), out.end());
        out.erase(std::unique(out.begin(), out.end()), out.end());
        return out;
    };
    for (Index v = 0; v < nv; ++v) {
        for (Index t : near(tris_of[v])) {
            if (has(t, v)) continue;
            bool tested = false;
            for (Index f : tris_of[v]) tested = tested || disjoint(f, t);
            if (!tested) m_culled_vt.push_back({v, t});
        }
    }
    const auto& edges = m_primitives.edges();
    std::vector<std::vector<Index>> tris_of_edge(edges.size());
    for (Index f = 0; f < nt; ++f)
        for (int k = 0; k < 3; ++k) tris_of_edge[m_primitives.triangle_edges(f)[k]].push_back(f);
    for (Index e = 0; e < static_cast<Index>(edges.size()); ++e) {
        std::vector<Index> others;
        for (Index t : near(tris_of_edge[e]))
            for (int k = 0; k < 3; ++k) others.push_back(m_primitives.triangle_edges(t)[k]);
        std::sort(others.begin(), others.end());
        others.erase(std::unique(others.begin(), others.end()), others.end());
        for (Index o : others) {
            if (o <= e) continue;
            const auto& A = edges[e];
            const auto& B = edges[o];
            if (A[0] == B[0] || A[0] == B[1] || A[1] == B[0] || A[1] == B[1]) continue;
            bool tested = false;
            for (Index f : tris_of_edge[e])
                for (Index g : tris_of_edge[o]) tested = tested || disjoint(f, g);
            if (!tested) m_culled_ee.push_back({e, o});
        }
    }
    // Pairs already within the thickness in the rest shape (fine meshes: a vertex and a triangle of
    // its 2-ring can be closer than 3 mm) are neighbours, not contacts: repelling them would push the
    // cloth apart in its own plane.  They are left out of the repulsion; CCD still keeps them from
    // crossing.
    const MatX3& rest = model.rest();
    m_bvh.refit(rest, 0.5 * m_settings.thickness_m);
    DetectionSettings ds;
    ds.thickness_m = m_settings.thickness_m;
    WorkEstimate scratch;
    const ContactSet close = detect_self_contacts<Bvh::k>({m_primitives, m_bvh, rest, rest}, ds, scratch);
    for (const VertexTriangleContact& c : close.vt) m_rest_close_vt.push_back({c.vertex, c.triangle});
    for (const EdgeEdgeContact& c : close.ee) m_rest_close_ee.push_back({c.edge_a, c.edge_b});
    auto p = [&](Index i) { return Vec3(rest.row(i).transpose()); };
    for (const auto& [v, f] : m_culled_vt)
        if (point_triangle_proximity(p(v), p(tris(f, 0)), p(tris(f, 1)), p(tris(f, 2))).distance <= ds.thickness_m)
            m_rest_close_vt.push_back({v, f});
    for (const auto& [ea, eb] : m_culled_ee)
        if (edge_edge_proximity(p(edges[ea][0]), p(edges[ea][1]), p(edges[eb][0]), p(edges[eb][1])).distance <= ds.thickness_m)
            m_rest_close_ee.push_back({ea, eb});
    std::sort(m_rest_close_vt.begin(), m_rest_close_vt.end());
    std::sort(m_rest_close_ee.begin(), m_rest_close_ee.end());
}

ContactSet SelfContactResponse::detect_incremental(const CollisionMeshView<Bvh::k>& view, const DetectionSettings& ds,
                                                   DetectionStats& dstats) const {
    const auto start = std::chrono::steady_clock::now();
    const Index n = view.x1.rows();
    std::vector<char> moved(n, 0);
    for (Index i = 0; i < n; ++i) moved[i] = view.x1.row(i) != m_ccd_x1.row(i);
    const MatX3i& tris = m_primitives.triangles();
    auto touches = [&](Index f) { return moved[tris(f, 0)] || moved[tris(f, 1)] || moved[tris(f, 2)]; };
    std::vector<TrianglePair> pairs;
    for (Index f = 0; f < m_primitives.num_triangles(); ++f) {
        if (!touches(f)) continue;
        m_bvh.for_each_overlap(m_bvh.volume(m_bvh.leaf_of(f)), [&](Index g) {
            if (m_primitives.disjoint(f, g)) pairs.push_back({std::min(f, g), std::max(f, g)});
        });
    }
    std::sort(pairs.begin(), pairs.end());
    pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
    const double query_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    ContactSet cs = detect_self_contacts_in<Bvh::k>(view, pairs, ds, &dstats);
    dstats.traversal.seconds += query_seconds;
    // Contacts of the previous pass among unchanged vertices still hold; the re-tested pairs may
    // find some of them again with identical values, which the sort below removes.
    const auto sort_start = std::chrono::steady_clock::now();
    const auto& edges = m_primitives.edges();
    for (const VertexTriangleContact& c : m_ccd_last.vt)
        if (!moved[c.vertex] && !touches(c.triangle)) cs.vt.push_back(c);
    for (const EdgeEdgeContact& c : m_ccd_last.ee) {
        const auto& a = edges[c.edge_a];
        const auto& b = edges[c.edge_b];
        if (!moved[a[0]] && !moved[a[1]] && !moved[b[0]] && !moved[b[1]]) cs.ee.push_back(c);
    }
    sort_contacts(cs);
    dstats.sort_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - sort_start).count();
    return cs;
}

void SelfContactResponse::detect(const MatX3& x0, const MatX3& x1, bool continuous, const Parallelism& par,
                                 std::vector<Stencil>& out, CollisionStats& stats) {
    out.clear();
    const double thickness = continuous ? m_settings.ccd_thickness_fraction * m_settings.thickness_m : m_settings.thickness_m;
    {
        ScopedTimer t(stats.refit);
        if (continuous) m_bvh.refit(x0, x1, 0.5 * thickness, par);
        else m_bvh.refit(x0, 0.5 * thickness, par);
    }
    DetectionSettings ds;
    ds.mode = continuous ? DetectionMode::continuous : DetectionMode::proximity;
    ds.thickness_m = thickness;
    ds.traversal = m_settings.traversal;
    ds.traversal.threads = par.threads;
    DetectionStats dstats;
    const CollisionMeshView<Bvh::k> view{m_primitives, m_bvh, x0, x1};
    const bool incremental = continuous && m_ccd_valid && m_ccd_x0.rows() == x0.rows() && m_ccd_x0 == x0;
    ContactSet cs;
    if (!incremental) {
        cs = detect_self_contacts<Bvh::k>(view, ds, continuous ? m_ccd_estimate : m_proximity_estimate, &dstats);
    } else {
        cs = detect_incremental(view, ds, dstats);
    }
    if (!continuous && !(m_rest_close_vt.empty() && m_rest_close_ee.empty())) {
        cs.vt.erase(std::remove_if(cs.vt.begin(), cs.vt.end(),
                                   [&](const VertexTriangleContact& c) { return rest_close_vt(c.vertex, c.triangle); }),
                    cs.vt.end());
        cs.ee.erase(std::remove_if(cs.ee.begin(), cs.ee.end(),
                                   [&](const EdgeEdgeContact& c) { return rest_close_ee(c.edge_a, c.edge_b); }),
                    cs.ee.end());
    }
    if (continuous) {
        m_ccd_valid = true;
        m_ccd_x0 = x0;
        m_ccd_x1 = x1;
        m_ccd_last = cs;
    }
    stats.add(dstats);
    ScopedTimer t(stats.response);
    const MatX3i& tris = m_primitives.triangles();
    const auto& edges = m_primitives.edges();
    out.reserve(cs.vt.size() + cs.ee.size());
    for (const VertexTriangleContact& k : cs.vt)
        out.push_back({{k.vertex, tris(k.triangle, 0), tris(k.triangle, 1), tris(k.triangle, 2)},
                       {1.0, -k.weights[0], -k.weights[1], -k.weights[2]},
                       k.normal,
                       k.distance});
    for (const EdgeEdgeContact& k : cs.ee) {
        const auto& a = edges[k.edge_a];
        const auto& b = edges[k.edge_b];
        const double s = k.weights[0], u = k.weights[1];
        out.push_back({{a[0], a[1], b[0], b[1]}, {1.0 - s, s, -(1.0 - u), -u}, k.normal, k.distance});
    }
    // The pairs the traversal's adjacent-triangle culling skips, in their fixed order.
    auto p0 = [&](Index i) { return Vec3(x0.row(i).transpose()); };
    auto p1 = [&](Index i) { return Vec3(x1.row(i).transpose()); };
    for (const auto& [v, f] : m_culled_vt) {
        const Index a = tris(f, 0), b = tris(f, 1), c = tris(f, 2);
        if (continuous) {
            const auto r = vertex_triangle_ccd(p0(v), p0(a), p0(b), p0(c), p1(v), p1(a), p1(b), p1(c), thickness);
            if (r) out.push_back({{v, a, b, c}, {1.0, -r->weights[0], -r->weights[1], -r->weights[2]}, r->normal, r->distance});
        } else {
            const PointTriangleProximity r = point_triangle_proximity(p0(v), p0(a), p0(b), p0(c));
            if (r.distance <= thickness && !rest_close_vt(v, f))
                out.push_back({{v, a, b, c}, {1.0, -r.weights[0], -r.weights[1], -r.weights[2]}, r.normal, r.distance});
        }
    }
    for (const auto& [ea, eb] : m_culled_ee) {
        const auto& a = edges[ea];
        const auto& b = edges[eb];
        double dist = 0.0, s = 0.0, u = 0.0;
        Vec3 n;
        if (continuous) {
            const auto r = edge_edge_ccd(p0(a[0]), p0(a[1]), p0(b[0]), p0(b[1]), p1(a[0]), p1(a[1]), p1(b[0]), p1(b[1]), thickness);
            if (!r) continue;
            dist = r->distance, s = r->weights[0], u = r->weights[1], n = r->normal;
        } else {
            const EdgeEdgeProximity r = edge_edge_proximity(p0(a[0]), p0(a[1]), p0(b[0]), p0(b[1]));
            if (!(r.distance <= thickness) || rest_close_ee(ea, eb)) continue;
            dist = r.distance, s = r.weights[0], u = r.weights[1], n = r.normal;
        }
        out.push_back({{a[0], a[1], b[0], b[1]}, {1.0 - s, s, -(1.0 - u), -u}, n, dist});
    }
}

bool SelfContactResponse::push(const Stencil& s, double target, MatX3& u, MatX3* x, double h) const {
    double inverse = 0.0;
    Vec3 relative = Vec3::Zero();
    for (int q = 0; q < 4; ++q) {
        inverse += s.weight[q] * s.weight[q] * m_inverse_mass[s.vertex[q]];
        relative += s.weight[q] * u.row(s.vertex[q]).transpose();
    }
    const double vn = s.normal.dot(relative);
    if (!(vn < target) || !(inverse > 0.0)) return false;
    const double j = (target - vn) / inverse;
    for (int q = 0; q < 4; ++q) {
        const Index i = s.vertex[q];
        const Vec3 dv = (s.weight[q] * m_inverse_mass[i] * j) * s.normal;
        u.row(i) += dv.transpose();
        if (x) x->row(i) += h * dv.transpose();
    }
    return true;
}

void SelfContactResponse::detect_proximity(const MatX3& x0, const Parallelism& par, CollisionStats& stats) {
    detect(x0, x0, false, par, m_proximity, stats);
    stats.self_contacts = static_cast<int>(m_proximity.size());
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

void SelfContactResponse::repel(const MatX3& x0, MatX3& x1, MatX3& v1, double h, CollisionStats& stats) {
    if (m_proximity.empty()) return;
    ScopedTimer t(stats.response);
    MatX3 u = (x1 - x0) / h;
    for (const Stencil& s : m_proximity) {
        const double overlap = std::max(0.0, m_settings.thickness_m - s.distance);
        push(s, m_settings.repulsion_rate * overlap / h, u, nullptr, h);
    }
    commit(x0, u, x1, v1, h);
}

bool SelfContactResponse::apply_impulses(const MatX3& x0, MatX3& x1, MatX3& v1, double h, const Parallelism& par,
                                         CollisionStats& stats) {
    std::vector<Stencil> impacts;
    for (int pass = 0; pass < m_settings.impulse_iterations; ++pass) {
        detect(x0, x1, true, par, impacts, stats);
        if (pass == 0) stats.self_impacts = static_cast<int>(impacts.size());
        if (impacts.empty()) return true;
        ScopedTimer t(stats.response);
        // Impulses act on the step's motion u = (x1 - x0) / h (what the CCD saw); the same velocity
        // change goes into v1.
        MatX3 u = (x1 - x0) / h;
        for (const Stencil& s : impacts) push(s, 0.0, u, nullptr, h);
        commit(x0, u, x1, v1, h);
    }
    return false;
}

void SelfContactResponse::enforce(const MatX3& x0, MatX3& x1, MatX3& v1, double h, const Parallelism& par,
                                  CollisionStats& stats, const std::vector<char>* on_collider) {
    std::vector<Stencil> impacts;
    const Index n = x0.rows();
    const VecX& mass = m_model.vertex_mass();
    std::vector<Index> parent(n);
    std::iota(parent.begin(), parent.end(), Index(0));
    std::vector<char> in_zone(n, 0);
    for (int pass = 0; pass < m_settings.zone_iterations; ++pass) {
        detect(x0, x1, true, par, impacts, stats);
        if (impacts.empty()) return;
        ScopedTimer t(stats.response);
        for (const Stencil& s : impacts)
            for (int q = 0; q < 4; ++q) {
                in_zone[s.vertex[q]] = 1;
                unite(parent, s.vertex[0], s.vertex[q]);
            }
        // Members of each zone in vertex order (root = smallest member, so roots come first).
        std::vector<std::vector<Index>> zones;
        std::vector<Index> zone_of(n, -1);
        for (Index i = 0; i < n; ++i) {
            if (!in_zone[i]) continue;
            const Index r = find_root(parent, i);
            if (zone_of[r] < 0) {
                zone_of[r] = static_cast<Index>(zones.size());
                zones.emplace_back();
            }
            zones[zone_of[r]].push_back(i);
        }
        stats.impact_zones = static_cast<int>(zones.size());
        for (const auto& zone : zones) {
            bool anchored = false;
            for (Index i : zone) anchored = anchored || m_inverse_mass[i] == 0.0 || (on_collider && (*on_collider)[i]);
            if (anchored) {
                // A pinned vertex (or collider contact) is infinite mass: the zone's free vertices stay
                // where they were.
                for (Index i : zone)
                    if (m_inverse_mass[i] != 0.0) {
                        x1.row(i) = x0.row(i);
                        v1.row(i).setZero();
                    }
                continue;
            }
            // Rigid motion with the zone's linear and angular momentum (BFA02 sec. 7.4), about its
            // centre of mass at x0; positions rotate exactly, so the zone moves without deforming.
            double M = 0.0;
            Vec3 xc = Vec3::Zero(), vc = Vec3::Zero();
            for (Index i : zone) {
                const Vec3 u = (x1.row(i) - x0.row(i)).transpose() / h;
                M += mass[i];
                xc += mass[i] * x0.row(i).transpose();
                vc += mass[i] * u;
            }
            xc /= M;
            vc /= M;
            Vec3 L = Vec3::Zero();
            Mat3 I = Mat3::Zero();
            for (Index i : zone) {
                const Vec3 r = x0.row(i).transpose() - xc;
                const Vec3 u = (x1.row(i) - x0.row(i)).transpose() / h;
                L += mass[i] * r.cross(u - vc);
                I += mass[i] * (r.squaredNorm() * Mat3::Identity() - r * r.transpose());
            }
            // Collinear zones have a singular inertia tensor: a tiny isotropic term keeps it solvable.
            I += (1e-12 * std::max(I.trace(), 1e-30)) * Mat3::Identity();
            const Vec3 omega = I.ldlt().solve(L);
            const Mat3 R = rotation(h * omega);
            for (Index i : zone) {
                const Vec3 r = x0.row(i).transpose() - xc;
                const Vec3 p = xc + h * vc + R * r;
                x1.row(i) = p.transpose();
                v1.row(i) = (p - x0.row(i).transpose()).transpose() / h;
            }
        }
    }
    // Final fail-safe: free vertices of any remaining impact are held at x0 (at rest), repeated
    // until CCD finds nothing; capped, as a pair already within the CCD thickness at x0 could
    // keep reporting.
    for (int pass = 0; pass < 64; ++pass) {
        detect(x0, x1, true, par, impacts, stats);
        if (impacts.empty()) return;
        ScopedTimer t(stats.response);
        bool changed = false;
        for (const Stencil& s : impacts)
            for (int q = 0; q < 4; ++q) {
                const Index i = s.vertex[q];
                if (m_inverse_mass[i] == 0.0 || (x1.row(i) == x0.row(i) && v1.row(i).isZero(0.0))) continue;
                x1.row(i) = x0.row(i);
                v1.row(i).setZero();
                ++stats.self_frozen;
                changed = true;
            }
        if (!changed) return;
    }
}

}  // namespace muslin
