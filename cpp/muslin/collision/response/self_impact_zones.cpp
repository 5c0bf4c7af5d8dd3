// Cloth-cloth response, fail-safe: rigid impact zones (BFA02 sec. 7.4), then freezing at x0.
#include <algorithm>
#include <cmath>
#include <numeric>

#include "muslin/collision/response/self_response.hpp"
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

void SelfContactResponse::apply_fail_safe(const MatX3& x0, MatX3& x1, MatX3& v1, double h, const Parallelism& par,
                                          CollisionStats& stats, const std::vector<char>* on_collider,
                                          AnchoredZones anchored) {
    std::vector<Stencil> impacts;
    const Index n = x0.rows();
    const VecX& mass = m_model.vertex_mass();
    std::vector<Index> parent(n);
    std::iota(parent.begin(), parent.end(), Index(0));
    std::vector<char> in_zone(n, 0);
    for (int pass = 0; pass < m_settings.zone_iterations; ++pass) {
        detect(x0, x1, true, par, impacts, stats);
        if (impacts.empty()) return;
        ScopedTimer t(stats.coll_response);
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
            bool pinned = false, on_a_collider = false;
            for (Index i : zone) {
                pinned = pinned || m_inverse_mass[i] == 0.0;
                on_a_collider = on_a_collider || (on_collider && (*on_collider)[i]);
            }
            if (pinned || (on_a_collider && anchored == AnchoredZones::held)) {
                // A pinned vertex (or collider contact) is infinite mass: the zone's free vertices stay
                // where they were.
                for (Index i : zone)
                    if (m_inverse_mass[i] != 0.0) {
                        x1.row(i) = x0.row(i);
                        v1.row(i).setZero();
                    }
                continue;
            }
            if (on_a_collider) {
                // Sliding: the zone translates with the mean velocity of its members in collider
                // contact, which the collider response has left with no approach to it.  Held at x0
                // instead, two sheets stacked on a frictionless incline never moved (a zone formed
                // between them every step), and a ribbon sliding down a plane at 1.8 m/s had zones
                // stop dead beside rows sliding on 25 mm per step.
                double M = 0.0;
                Vec3 vc = Vec3::Zero();
                for (Index i : zone)
                    if ((*on_collider)[i]) {
                        M += mass[i];
                        vc += mass[i] * (x1.row(i) - x0.row(i)).transpose() / h;
                    }
                vc /= M;
                for (Index i : zone) {
                    x1.row(i) = x0.row(i) + h * vc.transpose();
                    v1.row(i) = vc.transpose();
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
        ScopedTimer t(stats.coll_response);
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
