#pragma once
#include <array>
#include <vector>

#include "muslin/common/parallel.hpp"
#include "muslin/mesh/topology.hpp"
#include "muslin/model/material.hpp"

namespace muslin {

/// Co-rotated linear FEM membrane on triangles (Etzmuss, Keckeisen, Strasser 2003; paper sec. 3.1).
///
/// Per triangle, F = [x1-x0, x2-x0] Dm^-1 (3x2) is polar-decomposed, F = R S (R: orthonormal 3x2
/// columns, S: 2x2 SPD), and the plane-stress linear energy acts on the rotated strain S - I:
///     E = A h ( mu |S - I|^2 + lambda/2 tr(S - I)^2 ),   P = dE/dF / (A h) = R (2 mu (S-I) + lambda tr(S-I) I).
/// The force -dE/dx is exact; rigid rotations give none.  The stiffness used by the linearized
/// implicit step is the co-rotated ("warped") linear stiffness R K0 R^T, i.e. the Hessian with R
/// frozen, plus the tension stiffness of stretched directions (positive_tension): symmetric positive
/// semi-definite in every configuration, as the paper's single SPD solve per step needs, equal to
/// the exact Hessian at any rigidly moved rest state, and to its out-of-plane part when stretched.
///
/// Orthotropic materials (Material::orthotropic; issue 12 item 3) use the same co-rotated model in
/// each triangle's material frame, whose first axis is the warp direction: the energy is
/// A (1/2) eps : C : eps on eps = S - I with C = Material::plane_stress_n_m() (N/m).  S and the
/// rotated stress sigma = dpsi/dS then no longer commute, so the exact force is P = F T with T the
/// solution of the Lyapunov equation S T + T S = 2 sigma (P = R (sigma + (S T - T S) / 2), bounded
/// for collapsed triangles), and the tension stiffness uses that T (positive_tension_orthotropic).
/// The isotropic path is unchanged bit for bit.
class MembraneEnergy final {
public:
    /// rest: #V x 3 rest positions (m); triangle_material[f] indexes `materials`.
    /// stiffness_scale[f] scales triangle f's mu and lambda; rest_scale[f] scales its rest edges
    /// (its rest area by rest_scale^2); either empty: 1 for every triangle.
    /// warp[f]: triangle f's warp direction in 3-D (projected into its rest plane; used only for
    /// orthotropic materials); empty: default_warp_direction for every triangle.
    /// corner_rest (#F*3 x 3, rows 3f..3f+2 triangle f's corners; empty: from `rest`) gives each
    /// triangle a rest triangle of its own (a garment welded from panels, issue 15).
    /// Throws std::invalid_argument for triangles with (near-)zero rest area.
    MembraneEnergy(const Topology& topology, const MatX3& rest, const std::vector<Material>& materials,
                   const std::vector<Index>& triangle_material, const std::vector<double>& stiffness_scale = {},
                   const std::vector<double>& rest_scale = {}, const std::vector<Vec3>& warp = {},
                   const MatX3& corner_rest = MatX3());

    Index num_triangles() const { return static_cast<Index>(m_rest_area.size()); }
    /// Area of each triangle in the given rest shape (before any rest_scale), m^2.
    const std::vector<double>& rest_areas() const { return m_rest_area; }
    /// Dm^-1 per triangle: for orthotropic triangles in the material frame (row 0 / column 0: warp),
    /// so F e_warp = sum_a x_a g_a[0] with g_1 = row 0, g_2 = row 1, g_0 = -(g_1 + g_2).
    const std::vector<Mat2>& rest_inverse() const { return m_rest_inverse; }
    bool is_orthotropic(Index f) const { return m_is_orthotropic[f] != 0; }

    double energy(const MatX3& x) const;

    /// Local block order of a triangle's stiffness: (0,0) (1,1) (2,2) (0,1) (0,2) (1,2).
    static constexpr int kBlocksPerTriangle = 6;

    /// Per-triangle forces (3 per triangle, triangle-major) and, if `blocks` is not null, the six
    /// 3x3 stiffness blocks (upper local triangle, order above) of each triangle: the warped linear
    /// part scaled by `block_scale[f]` (the integrator's h + beta_e), the tension part by
    /// `tension_scale` (h alone: stiffness-proportional damping acts on the material's strain rate,
    /// and the tension stiffness is not zero on rigid rotations, so damping it would brake a
    /// stretched cloth's rigid swinging).  Parallel over triangles.
    void compute(const MatX3& x, std::vector<Vec3>& forces, std::vector<Mat3>* blocks,
                 const std::vector<double>& block_scale, double tension_scale, const Parallelism& par) const;

private:
    void compute_orthotropic(Index f, const Mat32& R, const Mat2& S, const Vec2 (&g)[3], std::vector<Vec3>& forces,
                             std::vector<Mat3>* blocks, const std::vector<double>& block_scale,
                             double tension_scale) const;

    const Topology& m_topology;
    std::vector<Mat2> m_rest_inverse;   ///< Dm^-1 per triangle (rest edge matrix in its own 2-D frame)
    std::vector<double> m_rest_area;    ///< A per triangle
    std::vector<double> m_mu_volume;    ///< mu * A * h
    std::vector<double> m_lambda_volume;///< lambda * A * h
    /// Orthotropic triangles: {Q11, Q12, Q22, G} * A (N*m, scaled), rest frame along the warp.
    std::vector<std::array<double, 4>> m_orthotropic_area;
    std::vector<char> m_is_orthotropic;
};

/// The default warp direction of a triangle with unit normal n, when the cloth gives none: +X
/// projected into its plane, or +Y where the triangle is within ~17 degrees of facing X
/// (|X projected| < 0.3).
Vec3 default_warp_direction(const Vec3& unit_normal);

/// Orthotropic counterpart of positive_tension: T solving S T + T S = 2 sigma (S symmetric positive
/// definite, sigma the rotated stress), projected to positive semi-definite (negative eigenvalues
/// dropped).  Directions with s_i + s_j ~ 0 (collapsed) get no tension.
Mat2 positive_tension_orthotropic(const Mat2& S, const Mat2& sigma);

/// The tension (geometric) stiffness's 2x2 stress, projected to positive semi-definite: with F = R S
/// and the rotated stress sigma = 2 mu (S - I) + lambda tr(S - I) I (times volume), T = S^-1 sigma
/// keeps its stretched eigen-directions and drops the compressed ones.  Out of the sheet's plane the
/// exact Hessian of a stretched triangle is (g_a^T T g_b) I, so adding it makes a taut sheet's
/// transverse modes implicit; the projection keeps the step matrix SPD under compression.
Mat2 positive_tension(const Mat2& S, const Mat2& strain, double mu_volume, double lambda_volume);

/// Polar decomposition of a 3x2 deformation gradient, F = R S; robust for collapsed F.
void polar_decomposition_3x2(const Mat32& F, Mat32& R, Mat2& S);

}  // namespace muslin
