#pragma once
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "muslin/collision/broad_phase/shared_cloth_bvh.hpp"
#include "muslin/collision/response/collider_response.hpp"
#include "muslin/collision/response/self_response.hpp"
#include "muslin/common/exclusive_use.hpp"
#include "muslin/common/fields.hpp"
#include "muslin/linalg/amg.hpp"
#include "muslin/linalg/pcg.hpp"
#include "muslin/model/strain_limit.hpp"
#include "muslin/sim/implicit_euler.hpp"
#include "muslin/sim/integrator.hpp"

namespace muslin {

/// A step whose state turned non-finite; the simulator keeps its last good state.
class SimulationError final : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

/// Defaults and docs of the simulator's settings; bindings expose them by these names.  partitions:
/// domains of the solver's decomposition (paper sec. 4.1); results are bit-identical for any thread
/// count at a given partition count.
#define MUSLIN_SIMULATOR_PARAMS_FIELDS(X)                                                                      \
    X(double, dt, 1.0 / 72.0, "seconds per substep")                                                           \
    X(int, substeps, 3, "substeps per frame; frame duration = dt * substeps")                                  \
    X(Integrator, integrator, Integrator::implicit_euler,                                                      \
      "'implicit_euler' (first order) or 'bdf2' (second order: less numerical damping at large steps)")        \
    X(Vec3, gravity, Vec3(0.0, 0.0, -9.81), "m/s^2")                                                           \
    X(int, threads, 1, "engine threads (results are identical for any count)")                                 \
    X(double, air_drag, 0.5, "linear drag, N*s/m^3 (force per area per velocity), of materials without their own") \
    X(bool, air_drag_overrides_materials, false, "air_drag for every material, normal and tangential alike")   \
    X(PcgSettings, cg, PcgSettings(), "linear solver controls")                                                \
    X(int, partitions, 0, "domains of the parallel solver; 0 picks one per ~1,024 vertices, at most 16")       \
    X(PreconditionerKind, preconditioner, PreconditionerKind::amg,                                             \
      "'amg' (smoothed aggregation), 'ssor' (per-domain block SSOR, paper sec. 4.3), 'block_jacobi' or 'global_ssor'") \
    X(double, ssor_omega, 1.0, "SSOR relaxation, in (0, 2)")                                                   \
    X(bool, single_precision, true, "matrix storage float32 (vectors and reductions stay double)")             \
    X(double, max_speed_m_s, 1000.0, "a free vertex faster than this is a blown-up step (SimulationError)")     \
    X(double, strain_limit, 0.1, "largest edge stretch kept after each step, (length - rest) / rest, of materials without their own; 0: off") \
    X(bool, strain_limit_overrides_materials, false, "strain_limit for every material's edges")                \
    X(int, strain_limit_iterations, 256, "Gauss-Seidel passes of the strain limit per step, at most")                 \
    X(CollisionSettings, collision, CollisionSettings(), "cloth-vs-collider response (used only with colliders)") \
    X(SelfCollisionSettings, self_collision, SelfCollisionSettings(), "cloth-cloth response")

struct SimulatorParams {
    MUSLIN_FIELDS(SimulatorParams, MUSLIN_SIMULATOR_PARAMS_FIELDS)

    /// Throws std::invalid_argument naming the parameter and a sensible range.
    void validate() const;
    /// The partition count used for `num_vertices` vertices (resolves partitions == 0).
    Index resolved_partitions(Index num_vertices) const;
};

/// Per-step statistics: phase seconds with the paper's names (sec. 6.2), the CG outcome and the
/// step's collision handling (CollisionStats).
#define MUSLIN_STEP_STATS_FIELDS(X)                                                                            \
    X(double, forces, 0.0, sum, "seconds computing elastic forces")                                            \
    X(double, assembly, 0.0, sum, "seconds assembling the system")                                             \
    X(double, pc_setup, 0.0, sum, "seconds setting up the preconditioner")                                     \
    X(double, pc_apply, 0.0, sum, "seconds applying the preconditioner")                                       \
    X(double, spmv, 0.0, sum, "seconds in matrix-vector products")                                             \
    X(double, vector_ops, 0.0, sum, "seconds in CG vector operations")                                         \
    X(double, solve, 0.0, sum, "seconds in CG")                                                                \
    X(double, step, 0.0, sum, "seconds of the whole step")                                                     \
    X(int, steps, 0, sum, "steps (1 per step; the total counts the steps the totals cover, not those of a restored state)") \
    X(int, cg_iterations, 0, sum, "CG iterations")                                                             \
    X(double, cg_residual, 0.0, last, "CG's final relative residual (per step)")                               \
    X(bool, cg_converged, true, all, "CG reached its tolerance")                                               \
    X(int, amg_refreshes, 0, sum, "whole-hierarchy AMG refreshes (frame starts, and steps a stale hierarchy slowed)") \
    X(double, coll_handling, 0.0, sum, "seconds of collision handling: coll_refit + coll_traversal + coll_response") \
    X(int, strain_limited_edges, 0, sum, "edges (yarns of orthotropic triangles) beyond the limit after the solve") \
    X(int, strain_limit_passes, 0, sum, "Gauss-Seidel passes of the strain limit")                                   \
    X(int, strain_limit_rounds, 0, sum, "rounds of the strain limit on what the collision response moved, each followed by the response") \
    X(double, max_strain, 0.0, last, "largest edge or yarn strain (length / rest - 1) of the step's final positions")

struct StepStats {
    MUSLIN_STATS(StepStats, MUSLIN_STEP_STATS_FIELDS)
    CollisionStats collision;

    /// Adds another step to these running totals.
    void accumulate(const StepStats& s) {
        accumulate_stats(*this, s);
        accumulate_stats(collision, s.collision);
    }
    /// (estimated_work - estimated_actual_work) / estimated_actual_work; 0 without an estimate.
    double work_estimate_error() const {
        return collision.estimated_actual_work > 0
                   ? static_cast<double>(collision.estimated_work - collision.estimated_actual_work) /
                         static_cast<double>(collision.estimated_actual_work)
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
    /// #pins x 3: where each pin's target is (soft pins' goal springs pull toward it); empty, or
    /// another pin count (a bake rebuilt with a new pin set): soft pins aim where their vertices are.
    MatX3 pin_targets;
    std::uint64_t scene_hash = 0;           ///< Simulator::scene_hash() of the scene it was taken from
    /// BDF2's history (Bdf2History); empty with implicit Euler, or from a state saved without it
    /// (BDF2 then restarts from constant velocity).
    Bdf2History bdf2_history;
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
    /// vertices' positions at the end of the step (exact pins land on them, soft pins' springs pull
    /// toward them); null keeps every target where it is (pin_targets()).
    void step(const MatX3* pin_targets = nullptr);
    /// `substeps` steps; pin targets (end of frame) are interpolated linearly across them.
    void advance_frame(const MatX3* pin_targets = nullptr);

    Index num_colliders() const { return m_contacts ? m_contacts->num_colliders() : 0; }
    const Collider& collider(Index i) const;
    /// Wind: the air's velocity at each vertex (#V x 3 m/s, model order; 0 rows: still air).  Air drag
    /// then acts on the velocity relative to it, f = -c_drag A (v - w) (taken implicitly like the
    /// drag itself), so a free sheet ends up moving with the wind.  It stays until set again (a bake
    /// sets it per frame; it is not part of the state).  Throws std::invalid_argument for a wrong
    /// shape or non-finite values.
    void set_wind(const MatX3& wind);
    const MatX3& wind() const { return m_wind; }

    /// Collider `index`'s positions (#V x 3) at the end of the current frame: the frame's steps move
    /// it linearly from where it is now.  Call between frames; without a call it stays put.
    void set_collider_positions(Index index, const MatX3& end_of_frame);

    const MatX3& positions() const { return m_x; }
    const MatX3& velocities() const { return m_v; }
    MatX3& positions_mutable() { return m_x; }
    MatX3& velocities_mutable() { return m_v; }
    /// After positions or velocities were overwritten: BDF2 restarts from constant velocity.
    void forget_integrator_history() { m_bdf2.clear(); }
    MatX3 pin_positions() const;
    /// #pins x 3, model order: where each pin's target is now (an exact pin's is its position; a
    /// soft pin's is the last target it was given, its start position before any).
    MatX3 pin_targets() const;

    /// The state at the current step (take it at a frame boundary: colliders are recorded at the
    /// start of their frame motion).
    SimulatorState state() const;
    /// Restores a state taken from a simulator of the same scene and parameters; throws
    /// std::invalid_argument if its sizes or its scene_hash do not match this scene.
    void restore_state(const SimulatorState& state);
    /// Hash of what a state's numbers are relative to: every cloth's rest shape, triangles,
    /// material and friction, every collider's rest shape, triangles and contact settings.  Pins
    /// and settings are not in it: a bake moves the state to a simulator rebuilt with new pins.
    std::uint64_t scene_hash() const { return m_scene_hash; }

    long step_count() const { return m_step_count; }
    long frame_count() const { return m_frame_count; }
    double time() const { return m_step_count * m_params.dt; }
    double kinetic_energy() const;

    const StepStats& last_stats() const { return m_last; }
    const StepStats& total_stats() const { return m_total; }

    /// Elastic forces / stiffness / energy of the model at x (tests and diagnostics).
    /// Each throws std::invalid_argument unless x is finite and #V x 3 (the element kernels index
    /// x by the model's vertex ids; another row count reads out of bounds).
    MatX3 elastic_forces(const MatX3& x);
    Eigen::MatrixXd stiffness_dense(const MatX3& x);
    double elastic_energy(const MatX3& x) const;
    const DomainDecomposition& decomposition() const { return m_system->decomposition(); }
    Index matrix_blocks() const { return m_system->pattern()->num_blocks(); }
    /// The double-precision system matrix and right-hand side (solver order) the next step would
    /// solve, and the free mask in solver order (tests).
    void system(PartitionedMatrix<double>& A, VecX& b, std::vector<char>& free_mask);

private:
    // The stages of step(), in order.
    void check_pin_targets(const MatX3* pin_targets) const;
    /// Proximity at x0: cloth-cloth pairs (repelled after the solve, BFA02 sec. 7.2) and collider
    /// contacts, which become penalty terms of this step's implicit system.
    void detect_proximity(CollisionStats& coll);
    /// How far beyond the contact distance the cloth-cloth proximity reaches (SelfContactResponse).
    double self_landing_band() const;
    /// #V flags: vertices with a collider contact term this step (m_contact_terms).
    std::vector<char> vertices_on_colliders() const;
    /// Pinned vertices get the exact velocity change that lands them on their targets (the
    /// constraint-filtered unknowns); free ones keep the previous step's as the warm start.  Soft
    /// pins become goal-spring terms of this step's implicit system (add_soft_pin_terms).
    void apply_pins(const MatX3* pin_targets);
    /// The goal spring f = -k (x1 - p1) of each soft pin toward its end-of-step target p1, taken
    /// implicitly (exact, the force being linear): A_ii += h^2 k I, b_i -= h k (x0 + h v0 - p1).
    void add_soft_pin_terms(const MatX3* pin_targets);
    /// Wind drag and the cloths' pressure at the step start, as right-hand-side terms (explicit
    /// forces: h f on b).
    void add_external_force_terms();
    /// Pin k's target at the end of the step being taken.
    Vec3 pin_target(const MatX3* pin_targets, size_t k) const;
    /// Assembles and solves the implicit system for dv (solver order, in m_dv).
    void solve_velocity_change(StepStats& stats);
    /// x1 = x0 + h (v0 + dv) (BDF2: x0 + (x0 - x_1)/3 + (2h/3) (v0 + dv)), pinned vertices
    /// exactly on their targets.
    void integrate(const MatX3* pin_targets, MatX3& x1, MatX3& v1) const;
    /// BDF2 before its first step (or after the state was overwritten): the history of the motion
    /// through the current state under gravity.
    void start_bdf2_history();
    /// BDF2: the history's terms of the right-hand side, M (v0 - v_1)/3 + (2h/3)(f(x0) - f(x_1))/3,
    /// added to b (solver order).
    void add_bdf2_history_terms(VecX& b) const;
    /// The part of vertex i's x1 that does not depend on v1, x1 = carried + dt_system v1: x0 for
    /// implicit Euler, x0 + (x0 - x_1)/3 for BDF2.
    Vec3 carried_position(Index i) const;
    /// BDF2: the history for the next step.  A vertex that the strain limit or the collision response
    /// moved off the integrator's x1 gets v1 = (x1 - x0)/h and a constant-velocity history.
    void advance_bdf2_history(const MatX3& x1_integrated, MatX3& x1, MatX3& v1);
    /// Edges (yarns) stretched beyond strain_limit are shortened to it.
    StrainLimitStats limit_strain(MatX3& x1, MatX3& v1) const;
    /// The strain limit, then the collision response (CCD sees the limited motion), then the two in
    /// turn while the limit finds edges beyond it and at most half as many as in the round before,
    /// the response last; the round that stops keeps its limit only if the response changes nothing.
    void limit_and_resolve(MatX3& x1, MatX3& v1, StepStats& stats);
    /// CCD over x0 -> x1: (with `repel`, the cloth-cloth repulsion first) stopping impulses, then the
    /// fail-safes, so no crossing survives the step.
    void resolve_collisions(MatX3& x1, MatX3& v1, bool repel, CollisionStats& coll);
    /// Collider stopping impulses, then the collider fail-safe if an impact remains.
    void resolve_collider_impacts(MatX3& x1, MatX3& v1, CollisionStats& coll);
    /// Throws SimulationError for a non-finite state or a free vertex beyond max_speed_m_s.
    void check_state(const MatX3& x, const MatX3& v) const;
    void check_positions(const MatX3& x, const char* what) const;
    /// "frame F, step S (substep k of n)" of the step being taken, for error messages.
    std::string step_label() const;
    /// Cloth name and local index of model vertex i, e.g. "cloth 'skirt' vertex 12".
    std::string vertex_label(Index i) const;

    template <typename Real>
    PcgResult solve(PartitionedMatrix<Real>& A, SsorSplitting<Real>* ssor,
                    const std::unique_ptr<AmgPreconditioner<Real>>& amg, const MatX3& v0, StepStats& stats);
    template <typename Real>
    std::unique_ptr<AmgPreconditioner<Real>> build_amg(PartitionedMatrix<Real>& A);
    /// The whole AMG hierarchy is refreshed at every frame's first substep (and after a restore);
    /// the other substeps refresh only the fine level (its operator and smoother), unless their solve
    /// needs more than amg_stale_budget() iterations: then the whole hierarchy is refreshed and CG
    /// goes on from where it stopped.
    bool amg_full_refresh_due() const;
    int amg_stale_budget() const;
    /// Runs PCG with the scene's preconditioner (already set up for A).
    template <typename Real>
    PcgResult run_pcg(const PartitionedMatrix<Real>& A, const SsorSplitting<Real>* ssor,
                      const AmgPreconditioner<Real>* amg, const PcgSettings& settings, PcgTimers& timers);

    std::unique_ptr<SceneModel> m_model;
    SimulatorParams m_params;
    Parallelism m_par;
    std::unique_ptr<ImplicitEulerSystem> m_system;
    std::unique_ptr<SharedClothBvh> m_cloth_bvh;  ///< shared by both responses; null without either
    std::unique_ptr<ContactResponse> m_contacts;  ///< null without colliders
    std::unique_ptr<SelfContactResponse> m_self;  ///< null unless self_collision.enabled
    std::unique_ptr<StrainLimiter> m_strain_limiter;
    std::vector<DiagonalTerm> m_contact_terms;
    std::vector<DiagonalTerm> m_self_terms;  ///< cloth-cloth contact springs (SelfContactResponse::add_penalty_terms)
    StencilCouplings m_self_couplings;  ///< their couplings of four vertices, in the solve's operator (solver order)
    std::vector<DiagonalTerm> m_soft_pin_terms;
    std::vector<DiagonalTerm> m_external_terms;
    MatX3 m_wind;  ///< #V x 3 m/s, or 0 rows
    MatX3 m_pin_target;  ///< #pins x 3: each pin's current target (used for soft pins)
    Bdf2History m_bdf2;  ///< BDF2's previous step (empty: none yet)
    double m_system_dt = 0.0;  ///< the step the system is assembled with (system_step)
    std::vector<char> m_free_mask;  ///< solver order
    PartitionedMatrix<float> m_A_float;
    PartitionedMatrix<double> m_A_double;
    std::unique_ptr<SsorSplitting<float>> m_M_float;
    std::unique_ptr<SsorSplitting<double>> m_M_double;
    /// With preconditioner "amg": aggregates and patterns built once per scene (from the rest state),
    /// values refreshed whole at each frame's first substep, on the fine level only at the others
    /// unless the last substep's solve or this one's shows the coarse levels stale (see
    /// amg_full_refresh_due, amg_stale_budget; docs/benchmarks.md, "AMG refresh policy").
    std::unique_ptr<AmgPreconditioner<float>> m_amg_float;
    std::unique_ptr<AmgPreconditioner<double>> m_amg_double;
    bool m_amg_stale = true;  ///< the next step refreshes the whole hierarchy
    /// CG iterations of the last solve right after a whole refresh (this frame): what a fresh
    /// hierarchy needs, the yardstick of amg_stale_budget().
    int m_amg_fresh_iterations = 0;
    int m_amg_last_iterations = 0;  ///< CG iterations of the last step's solve
    MatX3 m_x, m_v;
    VecX m_b, m_dv;  ///< solver order
    long m_step_count = 0, m_frame_count = 0;
    std::uint64_t m_scene_hash = 0;
    StepStats m_last, m_total;
    /// One thread at a time in any call that reads or writes the state (step releases the GIL).
    mutable ExclusiveUse m_in_use;
};

}  // namespace muslin
