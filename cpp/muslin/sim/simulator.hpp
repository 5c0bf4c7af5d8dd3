#pragma once
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "muslin/collision/response.hpp"
#include "muslin/collision/self_response.hpp"
#include "muslin/linalg/pcg.hpp"
#include "muslin/sim/implicit_euler.hpp"

namespace muslin {

/// A step whose state turned non-finite; the simulator keeps its last good state.
class SimulationError final : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

struct SimulatorParams {
    double dt = 1.0 / 240.0;       ///< seconds per substep
    int substeps = 10;             ///< substeps per frame; frame duration = dt * substeps
    Vec3 gravity{0.0, 0.0, -9.81}; ///< m/s^2
    int threads = 1;
    double air_drag = 0.5;         ///< linear drag, N*s/m^3 (force per area per velocity)
    PcgSettings cg;
    /// Domains of the solver's decomposition (paper sec. 4.1); 0 picks a default.  Results are
    /// bit-identical for any thread count at a given partition count.
    int partitions = 0;
    PreconditionerKind preconditioner = PreconditionerKind::partitioned_ssor;
    double ssor_omega = 1.0;       ///< SSOR relaxation, in (0, 2)
    bool single_precision = true;  ///< matrix storage float32 (vectors and reductions stay double)
    CollisionSettings collision;   ///< cloth-vs-collider response (used only with colliders)
    SelfCollisionSettings self_collision;  ///< cloth-cloth response (off unless enabled)

    /// Throws std::invalid_argument naming the parameter and a sensible range.
    void validate() const;
    /// The partition count used for `num_vertices` vertices (resolves partitions == 0).
    Index resolved_partitions(Index num_vertices) const;
};

/// Per-step statistics: phase seconds with the paper's names (sec. 6.2) and the CG outcome.
struct StepStats {
    double forces = 0.0, assembly = 0.0, pc_setup = 0.0, pc_apply = 0.0, spmv = 0.0, vector_ops = 0.0;
    double solve = 0.0, step = 0.0;
    int cg_iterations = 0;
    double cg_residual = 0.0;
    bool cg_converged = true;
    /// Collision handling (paper sec. 6.2): coll_handling = coll_refit + coll_traversal + coll_response.
    double coll_handling = 0.0, coll_refit = 0.0, coll_traversal = 0.0, coll_response = 0.0;
    int contacts = 0;            ///< proximity contacts in the implicit step
    int ccd_impacts = 0;         ///< CCD impacts after the solve (first pass)
    int failsafe_projected = 0;  ///< vertices the fail-safe projected out of a collider face
    int failsafe_frozen = 0;     ///< vertices the fail-safe held at their start position
    int self_contacts = 0;       ///< cloth-cloth proximity pairs repelled before the solve
    int self_impacts = 0;        ///< cloth-cloth CCD impacts after the solve (first pass)
    int impact_zones = 0;        ///< rigid impact zones of the cloth-cloth fail-safe
    int self_frozen = 0;         ///< vertices the cloth-cloth fail-safe held at x0
    /// Traversal work (paper sec. 5): k-DOP and leaf tests and OpenMP tasks of all passes; and over
    /// the full traversals that had an estimate from the previous step, the estimated and actual
    /// work (tests), whose relative difference is the paper's Fig. 2 work-estimate error.
    std::int64_t bv_tests = 0, leaf_tests = 0, traversal_tasks = 0, estimated_work = 0, estimated_actual_work = 0;
    /// Copies a step's collision times and counts.
    void set_collision(const CollisionStats& c);
    /// Adds another step to these running totals (times and counts summed, cg_converged and-ed;
    /// cg_residual is per step and left alone).
    void accumulate(const StepStats& s);
    /// (estimated_work - estimated_actual_work) / estimated_actual_work; 0 without an estimate.
    double work_estimate_error() const {
        return estimated_actual_work > 0
                   ? static_cast<double>(estimated_work - estimated_actual_work) / static_cast<double>(estimated_actual_work)
                   : 0.0;
    }
};

/// Everything a simulation carries from one frame to the next, so a run restored from it at a
/// frame boundary continues bit-identically (resuming a bake from a checkpoint).
struct SimulatorState {
    MatX3 positions, velocities;  ///< all cloths, model order
    VecX warm_start;              ///< the last step's velocity change (PCG's initial guess), model order, 3 per vertex
    long step_count = 0, frame_count = 0;
    std::vector<MatX3> collider_positions;  ///< each collider at the frame boundary
};

/// Sequences one scene's steps: assemble the implicit system, solve it, advance the state.
/// Static data lives in SceneModel, the physics in ImplicitEulerSystem, the solver in pcg().
class Simulator final {
public:
    /// `colliders`: kinematic obstacles (static unless moved by set_collider_positions).
    Simulator(const std::vector<ClothDesc>& cloths, const SimulatorParams& params,
              const std::vector<ColliderDesc>& colliders = {});

    const SceneModel& model() const { return *m_model; }
    const SimulatorParams& params() const { return m_params; }
    void set_threads(int threads);

    /// One substep.  `pin_targets` (#pins x 3, all cloths' pins in model order) are the pinned
    /// vertices' positions at the end of the step; null keeps them where they are.
    void step(const MatX3* pin_targets = nullptr);
    /// `substeps` steps; pin targets (end of frame) are interpolated linearly across them.
    void advance_frame(const MatX3* pin_targets = nullptr);

    Index num_colliders() const { return m_contacts ? m_contacts->num_colliders() : 0; }
    const Collider& collider(Index i) const;
    /// Collider `index`'s positions (#V x 3) at the end of the current frame: the frame's steps move
    /// it linearly from where it is now.  Call between frames; without a call it stays put.
    void set_collider_positions(Index index, const MatX3& end_of_frame);

    const MatX3& positions() const { return m_x; }
    const MatX3& velocities() const { return m_v; }
    MatX3& positions_mutable() { return m_x; }
    MatX3& velocities_mutable() { return m_v; }
    MatX3 pin_positions() const;

    /// The state at the current step (take it at a frame boundary: colliders are recorded at the
    /// start of their frame motion).
    SimulatorState state() const;
    /// Restores a state taken from a simulator of the same scene and parameters; throws
    /// std::invalid_argument if its sizes do not match this scene.
    void set_state(const SimulatorState& state);

    long step_count() const { return m_step_count; }
    long frame_count() const { return m_frame_count; }
    double time() const { return m_step_count * m_params.dt; }
    double kinetic_energy() const;

    const StepStats& last_stats() const { return m_last; }
    const StepStats& total_stats() const { return m_total; }

    /// Elastic forces / stiffness / energy of the model at x (tests and diagnostics).
    MatX3 elastic_forces(const MatX3& x) { return m_system->elastic_forces(x, m_par); }
    Eigen::MatrixXd stiffness_dense(const MatX3& x) { return m_system->stiffness_dense(x, m_par); }
    double elastic_energy(const MatX3& x) const { return m_system->elastic_energy(x); }
    const DomainDecomposition& decomposition() const { return m_system->decomposition(); }
    Index matrix_blocks() const { return m_system->pattern()->num_blocks(); }
    /// The double-precision system matrix and right-hand side (solver order) the next step would
    /// solve, and the free mask in solver order (tests).
    void system(PartitionedMatrix<double>& A, VecX& b, std::vector<char>& free_mask);

private:
    template <typename Real>
    PcgResult solve(PartitionedMatrix<Real>& A, SsorSplitting<Real>& M, const MatX3& v0, StepStats& stats);
    void check_finite(const MatX3& x, const MatX3& v) const;

    std::unique_ptr<SceneModel> m_model;
    SimulatorParams m_params;
    Parallelism m_par;
    std::unique_ptr<ImplicitEulerSystem> m_system;
    std::unique_ptr<ContactResponse> m_contacts;  ///< null without colliders
    std::unique_ptr<SelfContactResponse> m_self;  ///< null unless self_collision.enabled
    std::vector<DiagonalTerm> m_contact_terms;
    std::vector<char> m_free_mask;  ///< solver order
    PartitionedMatrix<float> m_A_float;
    PartitionedMatrix<double> m_A_double;
    std::unique_ptr<SsorSplitting<float>> m_M_float;
    std::unique_ptr<SsorSplitting<double>> m_M_double;
    MatX3 m_x, m_v;
    VecX m_b, m_dv;  ///< solver order
    long m_step_count = 0, m_frame_count = 0;
    StepStats m_last, m_total;
};

}  // namespace muslin
