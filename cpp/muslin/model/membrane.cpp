#include "muslin/model/membrane.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <stdexcept>
#include <string>

namespace muslin {

void polar_decomposition_3x2(const Mat32& F, Mat32& R, Mat2& S) {
    const Mat2 C = F.transpose() * F;
    const double det = C.determinant();
    const double trace = C.trace();
    if (det > 1e-24 * trace * trace && trace > 0.0) {
        // Closed-form square root of a 2x2 SPD matrix: sqrt(C) = (C + sqrt(det) I) / sqrt(tr C + 2 sqrt(det)).
        const double s = std::sqrt(det);
        S = (C + s * Mat2::Identity()) / std::sqrt(trace + 2.0 * s);
        R = F * S.inverse();
        return;
    }
    // Collapsed triangle: orthonormalise the columns (Gram-Schmidt), with a fallback axis.
    Vec3 r0 = F.col(0);
    if (r0.norm() < 1e-300) r0 = F.col(1);
    if (r0.norm() < 1e-300) r0 = Vec3::UnitX();
    r0.normalize();
    Vec3 r1 = F.col(1) - F.col(1).dot(r0) * r0;
    if (r1.norm() < 1e-12 * (F.col(1).norm() + 1e-300)) {
        r1 = r0.unitOrthogonal();
    }
    r1.normalize();
    R.col(0) = r0;
    R.col(1) = r1;
    S = R.transpose() * F;
}

MembraneEnergy::MembraneEnergy(const Topology& topology, const MatX3& rest, const std::vector<Material>& materials,
                               const std::vector<Index>& triangle_material, const std::vector<double>& stiffness_scale,
                               const std::vector<double>& rest_scale, const std::vector<Vec3>& warp,
                               const MatX3& corner_rest)
    : m_topology(topology) {
    const Index nf = topology.num_triangles();
    const MatX3i& T = topology.triangles();
    m_rest_inverse.resize(nf);
    m_rest_area.resize(nf);
    m_mu_volume.resize(nf);
    m_lambda_volume.resize(nf);
    m_orthotropic_area.assign(nf, {0.0, 0.0, 0.0, 0.0});
    m_is_orthotropic.assign(nf, 0);
    for (Index f = 0; f < nf; ++f) {
        const bool own = corner_rest.rows() != 0;
        const Vec3 x0 = own ? corner_rest.row(3 * f) : rest.row(T(f, 0));
        const Vec3 x1 = own ? corner_rest.row(3 * f + 1) : rest.row(T(f, 1));
        const Vec3 x2 = own ? corner_rest.row(3 * f + 2) : rest.row(T(f, 2));
        const Vec3 e1 = x1 - x0, e2 = x2 - x0;
        const Vec3 n = e1.cross(e2);
        const double area = 0.5 * n.norm();
        const double scale = std::max({e1.squaredNorm(), e2.squaredNorm(), (x2 - x1).squaredNorm()});
        if (!(area > 1e-10 * scale) || !(area > 0.0))
            throw std::invalid_argument("triangle " + std::to_string(f) + " (" + std::to_string(T(f, 0)) + ", " +
                                        std::to_string(T(f, 1)) + ", " + std::to_string(T(f, 2)) +
                                        ") has zero area in the rest shape (degenerate): remove or fix it");
        const Material& mat = materials.at(triangle_material.at(f));
        Mat2 Dm;
        if (!mat.orthotropic()) {
            const Vec3 u = e1.normalized();
            const Vec3 v = n.cross(e1).normalized();
            Dm << e1.norm(), e2.dot(u), 0.0, e2.dot(v);
        } else {
            // Material frame: first axis the warp direction projected into the rest plane.
            const Vec3 unit_n = n.normalized();
            Vec3 w = warp.empty() ? default_warp_direction(unit_n) : warp.at(f);
            w -= w.dot(unit_n) * unit_n;
            if (!(w.norm() > 1e-6 * (warp.empty() ? 1.0 : warp.at(f).norm()))) w = default_warp_direction(unit_n);
            const Vec3 u = w.normalized();
            const Vec3 v = unit_n.cross(u);
            Dm << e1.dot(u), e2.dot(u), e1.dot(v), e2.dot(v);
        }
        // A rest scale s shrinks (s < 1) or extends the triangle's rest edges about its own frame:
        // Dm -> s Dm, so the rest area is s^2 A.
        const double s = rest_scale.empty() ? 1.0 : rest_scale[f];
        const double stiffness = stiffness_scale.empty() ? 1.0 : stiffness_scale[f];
        m_rest_inverse[f] = (s * Dm).inverse();
        m_rest_area[f] = area;
        const double volume = s * s * area * mat.thickness_m;
        m_mu_volume[f] = stiffness * mat.lame_mu() * volume;
        m_lambda_volume[f] = stiffness * mat.lame_lambda() * volume;
        if (mat.orthotropic()) {
            m_is_orthotropic[f] = 1;
            const auto q = mat.plane_stress_n_m();
            for (int k = 0; k < 4; ++k) m_orthotropic_area[f][k] = stiffness * s * s * area * q[k];
        }
    }
}

namespace {

struct TriangleKinematics {
    Mat32 R;
    Mat2 S;
    Vec2 g[3];  ///< gradients of the linear shape functions in the rest frame
};

inline TriangleKinematics kinematics(const MatX3& x, const MatX3i& T, Index f, const Mat2& Dm_inv) {
    TriangleKinematics k;
    const Vec3 x0 = x.row(T(f, 0));
    Mat32 Ds;
    Ds.col(0) = x.row(T(f, 1)).transpose() - x0;
    Ds.col(1) = x.row(T(f, 2)).transpose() - x0;
    const Mat32 F = Ds * Dm_inv;
    polar_decomposition_3x2(F, k.R, k.S);
    k.g[1] = Dm_inv.row(0).transpose();
    k.g[2] = Dm_inv.row(1).transpose();
    k.g[0] = -(k.g[1] + k.g[2]);
    return k;
}

}  // namespace

Vec3 default_warp_direction(const Vec3& unit_normal) {
    const Vec3 x = Vec3::UnitX() - unit_normal.x() * unit_normal;
    if (x.norm() >= 0.3) return x.normalized();
    return (Vec3::UnitY() - unit_normal.y() * unit_normal).normalized();
}

namespace {

/// Orthotropic rotated stress sigma = dpsi/dS (times area) for eps = sym(S) - I, q = {Q11, Q12, Q22, G} * A.
inline Mat2 orthotropic_stress(const Mat2& strain, const std::array<double, 4>& q) {
    const double e00 = strain(0, 0), e11 = strain(1, 1), e01 = 0.5 * (strain(0, 1) + strain(1, 0));
    Mat2 sigma;
    sigma(0, 0) = q[0] * e00 + q[1] * e11;
    sigma(1, 1) = q[1] * e00 + q[2] * e11;
    sigma(0, 1) = sigma(1, 0) = 2.0 * q[3] * e01;
    return sigma;
}

inline double orthotropic_energy(const Mat2& strain, const std::array<double, 4>& q) {
    const double e00 = strain(0, 0), e11 = strain(1, 1), e01 = 0.5 * (strain(0, 1) + strain(1, 0));
    return 0.5 * (q[0] * e00 * e00 + 2.0 * q[1] * e00 * e11 + q[2] * e11 * e11) + 2.0 * q[3] * e01 * e01;
}

/// S's eigen-decomposition S = Q diag(s) Q^T and the stress in its eigenbasis, Q^T sigma Q: where
/// the Lyapunov equation S T + T S = 2 sigma is solved entry by entry.
struct StressInStretchBasis {
    Vec2 s;
    Mat2 Q, sigma_q;
    StressInStretchBasis(const Mat2& S, const Mat2& sigma) {
        Eigen::SelfAdjointEigenSolver<Mat2> eigen;
        eigen.computeDirect(0.5 * (S + S.transpose()));
        s = eigen.eigenvalues();
        Q = eigen.eigenvectors();
        sigma_q = Q.transpose() * sigma * Q;
    }
};

/// The first Piola stress (times area) R (sigma + (S T - T S) / 2) = F T of an energy of S, with T
/// solving S T + T S = 2 sigma: in S's eigenbasis (S T - T S)_01 = 2 sigma_01 (s0 - s1) / (s0 + s1),
/// bounded by 2 |sigma_01| (so collapsed triangles stay finite).
inline Mat2 lyapunov_piola_2x2(const Mat2& S, const Mat2& sigma) {
    const StressInStretchBasis b(S, sigma);
    const Vec2& s = b.s;
    const Mat2& Q = b.Q;
    const Mat2& sigma_q = b.sigma_q;
    const double sum = s[0] + s[1];
    const double w = sum > 1e-12 ? sigma_q(0, 1) * (s[0] - s[1]) / sum : 0.0;
    Mat2 skew;
    skew << 0.0, w, -w, 0.0;
    return sigma + Q * skew * Q.transpose();
}

}  // namespace

Mat2 positive_tension_orthotropic(const Mat2& S, const Mat2& sigma) {
    const StressInStretchBasis b(S, sigma);
    const Vec2& s = b.s;
    const Mat2& Q = b.Q;
    const Mat2& sigma_q = b.sigma_q;
    Mat2 t;
    for (int i = 0; i < 2; ++i)
        for (int j = 0; j < 2; ++j) {
            const double sum = s[i] + s[j];
            t(i, j) = (s[i] > 1e-6 && s[j] > 1e-6) ? 2.0 * sigma_q(i, j) / sum : 0.0;
        }
    t(0, 1) = t(1, 0) = 0.5 * (t(0, 1) + t(1, 0));
    // Project to positive semi-definite: compressed directions would make the step matrix indefinite.
    Eigen::SelfAdjointEigenSolver<Mat2> tension;
    tension.computeDirect(t);
    const Vec2 lam = tension.eigenvalues().cwiseMax(0.0);
    const Mat2 T = Q * tension.eigenvectors();
    return T * lam.asDiagonal() * T.transpose();
}

Mat2 positive_tension(const Mat2& S, const Mat2& strain, double mu_volume, double lambda_volume) {
    // S and the rotated stress sigma = 2 mu (S - I) + lambda tr(S - I) I share eigenvectors, so
    // T = S^-1 sigma is diagonal in S's eigenbasis with entries sigma_i / s_i.
    const Mat2 S_sym = 0.5 * (S + S.transpose());
    Eigen::SelfAdjointEigenSolver<Mat2> eigen;
    eigen.computeDirect(S_sym);
    const Vec2 s = eigen.eigenvalues();
    const Mat2& Q = eigen.eigenvectors();
    const double trace_strain = strain.trace();
    Vec2 t;
    for (int i = 0; i < 2; ++i) {
        const double sigma = 2.0 * mu_volume * (s[i] - 1.0) + lambda_volume * trace_strain;
        // Compressed directions (sigma < 0) would make the Jacobian indefinite: dropped.  A
        // collapsed direction (s ~ 0) has no well-defined tension and is dropped too.
        t[i] = (sigma > 0.0 && s[i] > 1e-6) ? sigma / s[i] : 0.0;
    }
    return Q * t.asDiagonal() * Q.transpose();
}

double MembraneEnergy::energy(const MatX3& x) const {
    const MatX3i& T = m_topology.triangles();
    double total = 0.0;
    for (Index f = 0; f < num_triangles(); ++f) {
        const TriangleKinematics k = kinematics(x, T, f, m_rest_inverse[f]);
        const Mat2 strain = k.S - Mat2::Identity();
        if (m_is_orthotropic[f]) {
            total += orthotropic_energy(strain, m_orthotropic_area[f]);
            continue;
        }
        const double tr = strain.trace();
        total += m_mu_volume[f] * strain.squaredNorm() + 0.5 * m_lambda_volume[f] * tr * tr;
    }
    return total;
}

void MembraneEnergy::compute(const MatX3& x, std::vector<Vec3>& forces, std::vector<Mat3>* blocks,
                             const std::vector<double>& block_scale, double tension_scale,
                             const Parallelism& par) const {
    const MatX3i& T = m_topology.triangles();
    const Index nf = num_triangles();
    forces.resize(3 * static_cast<size_t>(nf));
    if (blocks) blocks->resize(kBlocksPerTriangle * static_cast<size_t>(nf));
    static constexpr int kPairs[kBlocksPerTriangle][2] = {{0, 0}, {1, 1}, {2, 2}, {0, 1}, {0, 2}, {1, 2}};
    parallel_for(nf, par, [&](Index f0, Index f1) {
        for (Index f = f0; f < f1; ++f) {
            const TriangleKinematics k = kinematics(x, T, f, m_rest_inverse[f]);
            if (m_is_orthotropic[f]) {
                compute_orthotropic(f, k.R, k.S, k.g, forces, blocks, block_scale, tension_scale);
                continue;
            }
            const double mu = m_mu_volume[f], lambda = m_lambda_volume[f];
            const Mat2 strain = k.S - Mat2::Identity();
            // First Piola stress times volume: A h R (2 mu eps + lambda tr(eps) I).
            const Mat32 P = k.R * (2.0 * mu * strain + lambda * strain.trace() * Mat2::Identity());
            for (int a = 0; a < 3; ++a) forces[3 * f + a] = -P * k.g[a];
            if (!blocks) continue;
            // Warped linear stiffness R [mu (g_a.g_b) I + mu g_b g_a^T + lambda g_a g_b^T] R^T, plus
            // the tension stiffness (g_a^T T+ g_b) I of the stretched directions.
            const Mat2 tension = positive_tension(k.S, strain, mu, lambda);
            const double s = block_scale[f];
            for (int p = 0; p < kBlocksPerTriangle; ++p) {
                const Vec2& ga = k.g[kPairs[p][0]];
                const Vec2& gb = k.g[kPairs[p][1]];
                const Mat2 K2 = mu * ga.dot(gb) * Mat2::Identity() + mu * gb * ga.transpose() + lambda * ga * gb.transpose();
                const double geometric = tension_scale * ga.dot(tension * gb);
                (*blocks)[kBlocksPerTriangle * f + p] = s * (k.R * K2 * k.R.transpose()) + geometric * Mat3::Identity();
            }
        }
    });
}

void MembraneEnergy::compute_orthotropic(Index f, const Mat32& R, const Mat2& S, const Vec2 (&g)[3],
                                         std::vector<Vec3>& forces, std::vector<Mat3>* blocks,
                                         const std::vector<double>& block_scale, double tension_scale) const {
    static constexpr int kPairs[kBlocksPerTriangle][2] = {{0, 0}, {1, 1}, {2, 2}, {0, 1}, {0, 2}, {1, 2}};
    const auto& q = m_orthotropic_area[f];
    const Mat2 strain = S - Mat2::Identity();
    const Mat2 sigma = orthotropic_stress(strain, q);
    const Mat32 P = R * lyapunov_piola_2x2(S, sigma);
    for (int a = 0; a < 3; ++a) forces[3 * f + a] = -P * g[a];
    if (!blocks) return;
    // Warped linear stiffness R K0_ab R^T with K0_ab(i, j) = sum_kl C_ikjl g_a[k] g_b[l] in the
    // material frame (C_0000 = Q11, C_1111 = Q22, C_0011 = Q12, C_0101 = C_0110 = G), plus the
    // tension stiffness (g_a^T T+ g_b) I.
    const Mat2 tension = positive_tension_orthotropic(S, sigma);
    const double s = block_scale[f];
    for (int p = 0; p < kBlocksPerTriangle; ++p) {
        const Vec2& ga = g[kPairs[p][0]];
        const Vec2& gb = g[kPairs[p][1]];
        Mat2 K2;
        K2(0, 0) = q[0] * ga[0] * gb[0] + q[3] * ga[1] * gb[1];
        K2(0, 1) = q[1] * ga[0] * gb[1] + q[3] * ga[1] * gb[0];
        K2(1, 0) = q[3] * ga[0] * gb[1] + q[1] * ga[1] * gb[0];
        K2(1, 1) = q[3] * ga[0] * gb[0] + q[2] * ga[1] * gb[1];
        const double geometric = tension_scale * ga.dot(tension * gb);
        (*blocks)[kBlocksPerTriangle * f + p] = s * (R * K2 * R.transpose()) + geometric * Mat3::Identity();
    }
}

}  // namespace muslin
