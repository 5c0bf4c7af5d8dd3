#include "muslin/model/bending.hpp"

#include <cmath>

namespace muslin {

namespace {

/// Foot parameter s and height h of `apex` over the edge (x0, x1), from rest lengths only, so the
/// hinge is measured as if unfolded flat.
void foot_and_height(const Vec3& x0, const Vec3& x1, const Vec3& apex, double& s, double& h) {
    const Vec3 e = x1 - x0;
    s = (apex - x0).dot(e) / e.squaredNorm();
    h = (apex - x0 - s * e).norm();
}

}  // namespace

BendingEnergy::BendingEnergy(const Topology& topology, const MatX3& rest, const std::vector<Material>& materials,
                             const std::vector<Index>& triangle_material)
    : m_topology(topology) {
    const auto& hinges = topology.hinges();
    m_coefficients.resize(hinges.size());
    m_weights.resize(hinges.size());
    for (size_t e = 0; e < hinges.size(); ++e) {
        const auto& v = hinges[e].v;
        const Vec3 x0 = rest.row(v[0]), x1 = rest.row(v[1]), x2 = rest.row(v[2]), x3 = rest.row(v[3]);
        double s2, h2, s3, h3;
        foot_and_height(x0, x1, x2, s2, h2);
        foot_and_height(x0, x1, x3, s3, h3);
        m_coefficients[e] = {-(1.0 - s2) / h2 - (1.0 - s3) / h3, -s2 / h2 - s3 / h3, 1.0 / h2, 1.0 / h3};
        const double edge_length = (x1 - x0).norm();
        const double area_sum = 0.5 * edge_length * (h2 + h3);
        const double B = 0.5 * (materials.at(triangle_material.at(hinges[e].faces[0])).bending_stiffness_nm +
                                materials.at(triangle_material.at(hinges[e].faces[1])).bending_stiffness_nm);
        m_weights[e] = 0.5 * B * edge_length * edge_length / area_sum;
    }
}

double BendingEnergy::energy(const MatX3& x) const {
    const auto& hinges = m_topology.hinges();
    double total = 0.0;
    for (size_t e = 0; e < hinges.size(); ++e) {
        Vec3 L = Vec3::Zero();
        for (int i = 0; i < 4; ++i) L += m_coefficients[e][i] * x.row(hinges[e].v[i]).transpose();
        total += m_weights[e] * L.squaredNorm();
    }
    return total;
}

void BendingEnergy::compute(const MatX3& x, Vec3* forces, const Parallelism& par) const {
    const auto& hinges = m_topology.hinges();
    parallel_for(static_cast<Index>(hinges.size()), par, [&](Index e0, Index e1) {
        for (Index e = e0; e < e1; ++e) {
            const auto& k = m_coefficients[e];
            Vec3 L = Vec3::Zero();
            for (int a = 0; a < 4; ++a) L += k[a] * x.row(hinges[e].v[a]).transpose();
            const double w2 = 2.0 * m_weights[e];
            for (int a = 0; a < 4; ++a) forces[4 * size_t(e) + a] = -w2 * k[a] * L;
        }
    });
}

}  // namespace muslin
