#pragma once
#include <memory>
#include <vector>

#include "muslin/linalg/block_sym_matrix.hpp"
#include "muslin/sim/scene_model.hpp"

namespace muslin {

/// Seconds spent in the phases of building one step's linear system.
struct AssemblyTimers {
    double forces = 0.0, assembly = 0.0;
};

/// Linearized implicit Euler (Baraff & Witkin 1998; paper sec. 3.1, eq. 1), one linear solve:
///
///     [ M + h D + h K~ ] dv = h ( f_el(x0) + M g - D v0 - K~ v0 ),     K~ = sum_e (h + beta_e) H_e
///
/// with H_e the element stiffness (membrane: co-rotated, refilled each step; bending: constant),
/// beta_e the material's stiffness-proportional damping, D = c_drag * diag(vertex area) linear air
/// drag and M the lumped mass.  Then v1 = v0 + dv, x1 = x0 + h v1.
///
/// The system is assembled straight into 3x3-block upper-triangle storage whose pattern is built
/// once here.  Every element writes to its own buffer and each block / vertex gathers its
/// contributions in a fixed order, so assembly is race-free and independent of the thread count.
class ImplicitEulerSystem final {
public:
    ImplicitEulerSystem(const SceneModel& model, double dt, double air_drag);

    std::shared_ptr<const BlockSymPattern> pattern() const { return m_pattern; }

    /// Fills A (system matrix) and b (right-hand side) for state (x0, v0).
    template <typename Real>
    void assemble(const MatX3& x0, const MatX3& v0, const Vec3& gravity, BlockSymMatrix<Real>& A, VecX& b,
                  const Parallelism& par, AssemblyTimers& timers);

    /// Elastic forces only (membrane + bending), #V x 3; for tests and diagnostics.
    MatX3 elastic_forces(const MatX3& x, const Parallelism& par);
    /// The stiffness K = sum_e H_e (no time-step scaling), for tests and diagnostics.
    BlockSymMatrix<double> stiffness(const MatX3& x, const Parallelism& par);
    /// Total elastic energy (J).
    double elastic_energy(const MatX3& x) const;

private:
    struct Contribution {
        Index block;     ///< index into the membrane element-block buffer
        bool transposed; ///< element pair (a, b) lands in slot (j, i)
    };
    void gather_stiffness(const std::vector<double>& bending_values, BlockSymMatrix<double>& K,
                          const Parallelism& par) const;
    void gather_forces(MatX3& f, const Parallelism& par) const;

    const SceneModel& m_model;
    double m_dt, m_air_drag;
    std::shared_ptr<const BlockSymPattern> m_pattern;
    std::vector<Index> m_slot_begin;          ///< CRS over slots into m_contributions
    std::vector<Contribution> m_contributions;
    std::vector<Index> m_vertex_begin;        ///< CRS over vertices into m_vertex_force_entries
    std::vector<Index> m_vertex_force_entries;
    std::vector<double> m_bending_values;         ///< constant bending Hessian Q (block values)
    std::vector<double> m_bending_values_scaled;  ///< sum_e (h + beta_e) Q_e
    std::vector<double> m_triangle_scale;         ///< h + beta_f per triangle
    std::vector<double> m_unit_scale;             ///< 1 per triangle
    BlockSymMatrix<double> m_bending;             ///< Q as a matrix, for f_bend = -Q x
    BlockSymMatrix<double> m_K;                   ///< K~ of the current step
    std::vector<Vec3> m_element_forces;
    std::vector<Mat3> m_element_blocks;
    MatX3 m_force;
    VecX m_Kv;
};

}  // namespace muslin
