#pragma once
#include <array>
#include <vector>

#include "muslin/common/parallel.hpp"
#include "muslin/mesh/topology.hpp"
#include "muslin/model/material.hpp"

namespace muslin {

/// Quadratic bending (Bergou, Wardetzky, Harmon, Zorin, Grinspun 2006; paper sec. 3.1: the step
/// stays one linear solve because the Hessian is constant).  For each hinge (edge x0-x1, opposite
/// vertices x2, x3) the rest shape, unfolded flat, gives a linear operator
///     L(x) = sum_i k_i x_i = d2/h2 + d3/h3,   d_j = x_j - ((1 - s_j) x0 + s_j x1),
/// with s_j, h_j the foot parameter and height of x_j over the edge at rest.  L vanishes on any
/// in-plane (affine) deformation of the flat rest state and |L| = 2 sin(theta/2) for an isometric
/// fold by theta.  Energy E = sum_e w_e |L_e(x)|^2 with w_e = (B/2) |e|^2 / (A0 + A1): a sheet
/// rolled onto a cylinder of curvature kappa then stores the plate energy (B/2) kappa^2 per area
/// (checked in tests on near-equilateral meshes; hinge energies are known to vary with mesh
/// orientation, up to ~1.5x on diagonal-split grids bent along a diagonal).  Rest shapes are
/// treated as flat.
class BendingEnergy final {
public:
    BendingEnergy(const Topology& topology, const MatX3& rest, const std::vector<Material>& materials,
                  const std::vector<Index>& triangle_material);

    const std::vector<Hinge>& hinges() const { return m_topology.hinges(); }
    /// k_0..k_3 of each hinge.
    const std::vector<std::array<double, 4>>& coefficients() const { return m_coefficients; }
    /// w_e of each hinge (N*m).
    const std::vector<double>& weights() const { return m_weights; }

    double energy(const MatX3& x) const;
    /// Forces -dE/dx of each hinge on its four vertices, written to forces[4 e + a] (hinge-major),
    /// parallel over hinges.
    void compute(const MatX3& x, Vec3* forces, const Parallelism& par) const;
    /// Calls visit(e, v_a, v_c, q) for each hinge e and each of its vertex pairs a <= c, with q the
    /// constant Hessian coefficient of the block (a, c) (block = q I3): how an integrator assembles
    /// the constant bending stiffness once.
    template <class Visit>
    void for_each_hessian_block(Visit&& visit) const {
        const auto& hinges = m_topology.hinges();
        for (Index e = 0; e < static_cast<Index>(hinges.size()); ++e)
            for (int a = 0; a < 4; ++a)
                for (int c = a; c < 4; ++c) visit(e, hinges[e].v[a], hinges[e].v[c], hessian_coefficient(e, a, c));
    }
    /// Constant Hessian block (a, b) of hinge e: 2 w_e k_a k_b I (scalar returned).
    double hessian_coefficient(Index e, int a, int b) const {
        return 2.0 * m_weights[e] * m_coefficients[e][a] * m_coefficients[e][b];
    }

private:
    const Topology& m_topology;
    std::vector<std::array<double, 4>> m_coefficients;
    std::vector<double> m_weights;
};

}  // namespace muslin
