#pragma once
#include <array>
#include <vector>

#include "muslin/common/parallel.hpp"
#include "muslin/mesh/topology.hpp"
#include "muslin/model/material.hpp"

namespace muslin {

/// Kirchhoff plate bending, E = (B/2) int |II - II_rest|^2 dA (Poisson ratio 0), measured as the
/// second derivatives of the positions in each vertex's rest tangent plane.
///
/// For cloth, whose membrane keeps bending near-isometric, |II|^2 = k1^2 + k2^2 is the plate's
/// |kappa|^2: a strip bent to curvature kappa stores (B/2) kappa^2 per area, with B the material's
/// bending stiffness per unit width in N*m, used as given.  Discretized per vertex i:
///
///     E = sum_i (B_i A_i / 2) sum_ab m_ab |x_ab(i) - R_i(x) xbar_ab(i)|^2,   m = (1, 2, 1) for xx, xy, yy,
///
/// with A_i the mixed Voronoi area (Meyer et al. 2003) and x_ab(i) = sum_j c_ab,j (x_j - x_i)
/// generalized finite differences: weights, fixed at the rest shape, that give the exact second
/// derivatives of any quadratic field over the vertex's 1-ring (with the vertices across the fan's
/// outer edges where the 1-ring cannot determine a quadratic, as at valence-4 vertices of checker
/// grids; the 2-ring at boundary vertices, where one-sided differences need two rows inward).  So the energy
/// is second-order consistent on any triangulation and in every direction (checker, one-way,
/// equilateral, bias cuts), and on a flat rest shape every row vanishes on every affine map.
///
/// Why not the squared cotangent Laplacian of Bergou, Wardetzky, Harmon, Zorin, Grinspun 2006: it
/// penalizes the mean curvature only, so every harmonic "saddle" z = Re exp(k(x + iy)) is free; on
/// a sheet with free edges that leaves the linearized clamped strip without a unique solution (the
/// natural boundary conditions of the Laplacian energy are wrong, Stein et al. 2018), and a
/// cantilever then sags on its membrane's second-order stiffness.  The full second fundamental
/// form keeps what made Bergou's energy attractive: on a flat rest shape E is exactly quadratic,
/// E = (1/2) x^T K x with a constant K = sum_i B_i A_i sum_ab m_ab c_ab c_ab^T (times I3), so the
/// implicit step still assembles the bending stiffness once (paper sec. 3.1).
///
/// Curved rest shapes: R_i(x) is the minimal rotation taking the rest vertex normal to the current
/// one (area-weighted normals), so a collar is its own equilibrium in any rigid placement and keeps
/// the sign and direction of its curvature.  Rows with no rest curvature (all rows of a flat rest
/// shape) skip it.  Forces are the exact -dE/dx; the step's stiffness stays the constant K, i.e.
/// the rotation's derivatives are left out of the step matrix as Projective Dynamics does with its
/// constant global matrix (Bouaziz et al. 2014, sec. 5).
class BendingEnergy final {
public:
    /// rest: #V x 3 rest positions (m); vertex_scale[i] scales vertex i's bending stiffness B_i
    /// (empty: 1).  Throws std::invalid_argument where a curved rest shape has a vertex whose
    /// triangles' normals cancel (inconsistent winding).
    /// flat_rest[i] != 0 (empty: none) gives vertex i's row no rest curvature, its stencil still
    /// built on `rest` (a garment sewn from flat panels, `rest` its sewn placement; issue 15).
    BendingEnergy(const Topology& topology, const MatX3& rest, const std::vector<Material>& materials,
                  const std::vector<Index>& triangle_material, const std::vector<double>& vertex_scale = {},
                  const std::vector<char>& flat_rest = {});

    Index num_rows() const { return static_cast<Index>(m_row_weight.size()); }
    /// Row i's stencil: entries [row_begin(i), row_begin(i + 1)) of stencil_vertex / stencil_coefficient
    /// (the weights of x_xx, x_xy, x_yy, 1/m^2).
    Index row_begin(Index i) const { return m_row_begin[i]; }
    const std::vector<Index>& stencil_vertex() const { return m_stencil_vertex; }
    const std::vector<Vec3>& stencil_coefficient() const { return m_stencil_coefficient; }
    Index num_entries() const { return static_cast<Index>(m_stencil_vertex.size()); }
    /// Voronoi (mixed) area A_i of each vertex, m^2.
    const std::vector<double>& vertex_area() const { return m_vertex_area; }
    /// Index into the materials of row i's vertex.
    Index row_material(Index i) const { return m_row_material[i]; }
    /// Whether row i has a non-zero rest curvature (and so a rotated rest term).
    bool row_is_curved(Index i) const { return m_curved[i] != 0; }
    /// Vertex pairs the constant Hessian couples (each unordered pair once, a < b).
    std::vector<std::array<Index, 2>> coupled_pairs() const;

    double energy(const MatX3& x) const;
    /// Forces -dE/dx, one per stencil entry (forces[k] acts on stencil_vertex()[k]); parallel over rows.
    void compute(const MatX3& x, Vec3* forces, const Parallelism& par) const;
    /// Calls visit(i, v_a, v_c, q) for each row i and each of its stencil pairs a <= c, with q the
    /// constant Hessian coefficient of the block (v_a, v_c) (block = q I3): how an integrator
    /// assembles the constant bending stiffness once.
    template <class Visit>
    void for_each_hessian_block(Visit&& visit) const {
        for (Index i = 0; i < num_rows(); ++i)
            for (Index a = m_row_begin[i]; a < m_row_begin[i + 1]; ++a)
                for (Index c = a; c < m_row_begin[i + 1]; ++c)
                    visit(i, m_stencil_vertex[a], m_stencil_vertex[c],
                          m_row_weight[i] * m_stencil_coefficient[a].cwiseProduct(kMultiplicity).dot(m_stencil_coefficient[c]));
    }

    /// m_ab: x_xy stands for both mixed derivatives in |II|^2.
    static inline const Vec3 kMultiplicity{1.0, 2.0, 1.0};

private:
    /// r_ab = x_ab(i) - R_i xbar_ab(i); with g, also the vector of the rotation's force term.
    std::array<Vec3, 3> residual(const MatX3& x, Index i, Vec3* g) const;

    const Topology& m_topology;
    std::vector<Index> m_row_begin;
    std::vector<Index> m_stencil_vertex;
    std::vector<Vec3> m_stencil_coefficient;
    std::vector<double> m_row_weight;  ///< B_i A_i (N*m^3)
    std::vector<double> m_vertex_area;
    std::vector<Index> m_row_material;
    std::vector<char> m_curved;
    std::vector<std::array<Vec3, 3>> m_rest_derivatives;  ///< xbar_ab(i) (curved rows)
    std::vector<Vec3> m_rest_normal;     ///< unit area-weighted rest normal (curved rows)
    /// Curved rows: the triangles around vertex i (CRS), each with its corners' stencil entries.
    std::vector<Index> m_fan_begin;
    std::vector<Index> m_fan_triangle;
    std::vector<std::array<Index, 3>> m_fan_entry;
};

}  // namespace muslin
