#pragma once
#include <memory>
#include <vector>

#include "muslin/collision/response/diagonal_term.hpp"
#include "muslin/common/parallel.hpp"
#include "muslin/linalg/partitioned_matrix.hpp"
#include "muslin/model/air_drag.hpp"
#include "muslin/model/scene_model.hpp"

namespace muslin {

/// Seconds spent building one step's linear system.
struct AssemblyTimers {
    double forces = 0.0, assembly = 0.0;
};

/// Linearized implicit Euler (Baraff & Witkin 1998; paper sec. 3.1, eq. 1), one linear solve:
///
///     [ M + h D + h K~ ] dv = h ( f_el(x0) + M g - D v0 - K~ v0 ),     K~ = sum_e (h + beta_e) H_e + h G
///
/// with H_e the element stiffness (membrane: co-rotated, refilled each step; bending: constant, B L^T A^-1 L), G
/// the membrane's tension stiffness (undamped: see MembraneEnergy::compute),
/// beta_e the material's stiffness-proportional damping, D = c_drag * diag(vertex area) linear air
/// drag (per material with normal and tangential parts: AirDrag, 3x3 blocks D_i) and M the lumped mass.  Then v1 = v0 + dv, x1 = x0 + h v1.
///
/// The system lives in solver order over a domain decomposition (paper sec. 4) and is assembled
/// straight into each part's Aloc / Aext blocks, whose pattern is built once here: every element
/// writes its own buffer, then each part gathers the contributions to its blocks in a fixed
/// order, in parallel over parts — race-free and independent of the thread count.
class ImplicitEulerSystem final {
public:
    /// air_drag: the isotropic drag of materials without their own (all of them when
    /// air_drag_overrides_materials); see AirDrag.
    ImplicitEulerSystem(const SceneModel& model, double dt, double air_drag, Index num_parts,
                        bool air_drag_overrides_materials = false);

    const AirDrag& air_drag() const { return m_drag; }

    std::shared_ptr<const PartitionedPattern> pattern() const { return m_pattern; }
    /// Per block of the pattern: it couples two vertices through bending alone (its stencils'
    /// second ring), neither along a mesh edge nor across a seam.  The AMG may filter these.
    std::vector<char> bending_only_blocks() const;
    const DomainDecomposition& decomposition() const { return m_pattern->decomposition(); }

    /// Fills A and b (solver order) for the state (x0, v0) (user order).
    template <typename Real>
    void assemble(const MatX3& x0, const MatX3& v0, const Vec3& gravity, PartitionedMatrix<Real>& A, VecX& b,
                  const Parallelism& par, AssemblyTimers& timers);

    /// Adds per-vertex terms to A's diagonal blocks and to b (after assemble()).
    template <typename Real>
    void add_diagonal_terms(const std::vector<DiagonalTerm>& terms, PartitionedMatrix<Real>& A, VecX& b) const;

    /// The elastic forces (membrane, bending, seams) at the x0 of the last assemble(), #V x 3, user order.
    const MatX3& step_start_elastic_forces() const { return m_force; }
    /// Elastic forces (membrane + bending), #V x 3, user order.
    MatX3 elastic_forces(const MatX3& x, const Parallelism& par);
    /// Dense stiffness K = sum_e H_e in user order (no time-step scaling); tests and diagnostics.
    Eigen::MatrixXd stiffness_dense(const MatX3& x, const Parallelism& par);
    double elastic_energy(const MatX3& x) const;

private:
    struct Contribution {
        Index block;      ///< index into the membrane element-block buffer
        bool transposed;  ///< the element's (a, b) block lands in its slot as (b, a)
    };
    void compute_element_forces(const MatX3& x, bool with_blocks, const std::vector<double>& block_scale,
                                double tension_scale, const Parallelism& par);
    void gather_forces(MatX3& f, const Parallelism& par) const;
    /// K = bending_values[s] I3 per block s plus the elements' blocks.
    void gather_stiffness(const std::vector<double>& bending_values, PartitionedMatrix<double>& K,
                          const Parallelism& par) const;

    const SceneModel& m_model;
    double m_dt, m_air_drag;
    AirDrag m_drag;
    std::vector<Mat3> m_drag_blocks;  ///< per vertex (user order), when the drag is not isotropic
    std::shared_ptr<const PartitionedPattern> m_pattern;
    std::vector<Index> m_slot_begin;  ///< CRS over matrix blocks into m_contributions
    std::vector<Contribution> m_contributions;
    std::vector<Index> m_vertex_begin;  ///< CRS over vertices (user order) into m_vertex_entries
    std::vector<Index> m_vertex_entries;  ///< entries of m_element_forces: 3 per triangle, then 1 per bending stencil entry
    /// The constant bending (and seam) Hessian, q I3 per block: q alone is stored (as full blocks
    /// the two arrays took 0.48 GB on a 255k-vertex sheet).
    std::vector<double> m_bending_values;
    std::vector<double> m_bending_values_scaled;  ///< sum_e (h + beta_e) q_e per block
    std::vector<double> m_triangle_scale, m_unit_scale;
    std::vector<Vec3> m_element_forces;
    std::vector<Mat3> m_element_blocks;
    PartitionedMatrix<double> m_K;  ///< K~ of the current step
    MatX3 m_force;
    VecX m_v_solver, m_Kv;
};

}  // namespace muslin
