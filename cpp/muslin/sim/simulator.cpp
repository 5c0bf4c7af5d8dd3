#include "muslin/sim/simulator.hpp"

#include <cmath>
#include <sstream>

#include "muslin/common/timer.hpp"

namespace muslin {

namespace {
/// More threads than any machine has processors only oversubscribes (parallel_for caps at the
/// processor count anyway); a larger number is a typo.
constexpr int kMaxThreads = 4096;

/// 64-bit FNV-1a over the bytes of the scene's static data (Simulator::scene_hash).
class SceneHasher {
public:
    void bytes(const void* data, size_t size) {
        const auto* p = static_cast<const unsigned char*>(data);
        for (size_t i = 0; i < size; ++i) m_hash = (m_hash ^ p[i]) * 1099511628211ull;
    }
    template <typename T>
    void value(const T& v) { bytes(&v, sizeof v); }
    template <typename Derived>
    void matrix(const Eigen::PlainObjectBase<Derived>& m) {
        value(static_cast<std::int64_t>(m.rows()));
        bytes(m.data(), sizeof(typename Derived::Scalar) * static_cast<size_t>(m.size()));
    }
    std::uint64_t hash() const { return m_hash; }

private:
    std::uint64_t m_hash = 14695981039346656037ull;
};

std::uint64_t hash_scene(const std::vector<ClothDesc>& cloths, const std::vector<ColliderDesc>& colliders) {
    SceneHasher h;
    h.value(cloths.size());
    for (const ClothDesc& c : cloths) {
        h.matrix(c.rest);
        h.matrix(c.triangles);
        const Material& m = c.material;
        for (double x : {m.density_kg_m2, m.thickness_m, m.youngs_modulus_pa, m.poisson_ratio, m.bending_stiffness_n_m,
                         m.damping_s, c.friction})
            h.value(x);
        // Issue 12's material fields and warp frame, hashed only where set (older scenes keep their hash).
        if (m.orthotropic() || m.strain_limit >= 0.0 || m.has_own_drag()) {
            for (double x : {m.warp_stiffness_n_m, m.weft_stiffness_n_m, m.shear_stiffness_n_m, m.strain_limit,
                             m.drag_normal_n_s_m3, m.drag_tangential_n_s_m3})
                h.value(x);
            h.matrix(c.warp_direction);
            h.matrix(c.uv);
        }
        // The per-vertex maps change the material per element; an absent map hashes as a count of 0.
        for (const VecX* map : {&c.membrane_scale, &c.bending_scale, &c.mass_scale, &c.rest_length_scale})
            h.matrix(*map);
        h.value(c.pressure_pa);
        h.value(c.self_collision);
        h.value(c.collides_with_all);
        h.value(c.colliders.size());
        for (Index k : c.colliders) h.value(k);
        // Seams and a welded rest shape (issue 15) hash only where present: older hashes stay.
        if (!c.seam_pairs.empty() || c.triangle_rest.size() != 0 || c.flat_bending_rest) {
            h.value(c.seam_pairs.size());
            for (const auto& p : c.seam_pairs) h.value(p[0]), h.value(p[1]);
            h.value(c.seam_stiffness_n_m);
            h.matrix(c.triangle_rest);
            h.value(c.flat_bending_rest);
        }
    }
    h.value(colliders.size());
    for (const ColliderDesc& c : colliders) {
        h.matrix(c.vertices);
        h.matrix(c.triangles);
        h.value(c.contact_distance_m);
        h.value(c.friction);
        h.value(c.one_sided);
    }
    return h.hash();
}
/// A whole AMG refresh (keeping the frame's spectral radii) costs about 15 V-cycles on the demo
/// sheet, the dress and the ribbon.  A substep whose solve took this many more iterations than a
/// fresh hierarchy needed is refreshed before the next one: its staleness only grows over the
/// frame's later substeps, so half the refresh's cost is the break-even point.  Measured against
/// 16, 32, and a refresh at every substep or at frame starts only: docs/benchmarks.md, "AMG
/// refresh policy".
constexpr int kAmgRefreshWorth = 8;
// Rounds of strain limit and collision response after the first response (limit_and_resolve): the
// ribbon at defaults needs at most 3 in a step (0.55 per step over 30 frames); capped at 1 or 2 it
// keeps 152% or 18% yarn strain in some step against its 10% limit (docs/benchmarks.md).  Rounds
// run only while the limit finds edges beyond it, at most half as many as the round before, so the
// spare ones cost nothing.
constexpr int kLimitResponseRounds = 8;
/// A round whose limit finds a yarn or edge this far beyond its allowed length (relative) is never
/// the last for its count of edges: at 3 substeps a ribbon landing on a slope had 6 triangles at
/// 268% after the rounds stopped on a count that did not halve.
constexpr double kFarBeyondLimit = 0.05;
/// The cloth-cloth landing band in steps of free fall, g h^2 (Simulator::self_landing_band).
constexpr double kLandingBandFalls = 1.25;

}  // namespace

void SimulatorParams::validate() const {
    auto fail = [](const std::string& what) { throw std::invalid_argument(what); };
    if (!(std::isfinite(dt) && dt > 0.0)) fail("dt must be a positive number of seconds (e.g. 1/240); got " + std::to_string(dt));
    if (dt > 0.1) fail("dt = " + std::to_string(dt) + " s is too large for cloth: use at most 0.1 s (typically 1/240 s)");
    if (substeps < 1 || substeps > 10000) fail("substeps must be between 1 and 10000; got " + std::to_string(substeps));
    if (!gravity.allFinite() || gravity.norm() > 1e4) fail("gravity must be a finite vector of at most 1e4 m/s^2");
    if (threads < 1 || threads > kMaxThreads)
        fail("threads must be between 1 and " + std::to_string(kMaxThreads) + " (this machine has " +
             std::to_string(hardware_threads()) + " processors); got " + std::to_string(threads));
    if (!(std::isfinite(air_drag) && air_drag >= 0.0 && air_drag <= 1e4))
        fail("air_drag must be in [0, 1e4] N*s/m^3; got " + std::to_string(air_drag));
    if (!(std::isfinite(cg.tolerance) && cg.tolerance > 0.0 && cg.tolerance < 1.0))
        fail("cg_tolerance must be in (0, 1), e.g. 1e-5; got " + std::to_string(cg.tolerance));
    if (cg.max_iterations < 1) fail("cg_max_iterations must be at least 1; got " + std::to_string(cg.max_iterations));
    if (partitions < 0 || partitions > 65536)
        fail("partitions must be 0 (automatic) or a positive count up to 65536; got " + std::to_string(partitions));
    if (!(ssor_omega > 0.0 && ssor_omega < 2.0)) fail("ssor_omega must be in (0, 2); got " + std::to_string(ssor_omega));
    if (!(std::isfinite(max_speed_m_s) && max_speed_m_s > 0.0))
        fail("max_speed_m_s must be a positive speed in m/s (default 1000); got " + std::to_string(max_speed_m_s));
    if (!(std::isfinite(strain_limit) && strain_limit >= 0.0 && strain_limit <= 10.0))
        fail("strain_limit must be a stretch fraction in [0, 10] (0.1 keeps edges within 110% of their rest length; "
             "0 turns the limit off); got " + std::to_string(strain_limit));
    if (strain_limit_iterations < 1 || strain_limit_iterations > 10000)
        fail("strain_limit_iterations must be between 1 and 10000; got " + std::to_string(strain_limit_iterations));
    collision.validate();
    self_collision.validate();
}

Index SimulatorParams::resolved_partitions(Index num_vertices) const {
    // Default: one part per ~1,024 vertices, at most 16 (an even split for 1, 2, 4, 8 and 16
    // threads).  Smaller parts cost SSOR iterations: on the 4,489-vertex sheet 4 parts need 1.20x
    // the iterations of global SSOR, 8 or 16 parts 1.31x.
    if (partitions > 0) return std::min<Index>(partitions, num_vertices);
    return std::max<Index>(1, std::min<Index>(16, num_vertices / 1024));
}

Simulator::Simulator(const std::vector<ClothDesc>& cloths, const SimulatorParams& params,
                     const std::vector<ColliderDesc>& colliders)
    : m_params(params) {
    m_params.validate();
    m_model = std::make_unique<SceneModel>(cloths);
    m_model->check_collider_indices(static_cast<Index>(colliders.size()));
    m_scene_hash = hash_scene(cloths, colliders);
    if (!colliders.empty() || m_params.self_collision.enabled) {
        // One cloth hierarchy for every pass (issue 13); its margins are the cloth-cloth pass's
        // (half its thickness per side; the settings are validated with that pass).
        const SelfCollisionSettings& self = m_params.self_collision;
        const double proximity = self.enabled ? std::max(0.0, 0.5 * (self.contact_distance_m + self_landing_band())) : 0.0;
        const double ccd = self.enabled ? std::max(0.0, 0.5 * self.ccd_thickness_fraction * self.contact_distance_m) : 0.0;
        m_cloth_bvh = std::make_unique<SharedClothBvh>(m_model->rest(), m_model->topology().triangles(),
                                                       std::isfinite(proximity) ? proximity : 0.0,
                                                       std::isfinite(ccd) ? ccd : 0.0);
    }
    if (!colliders.empty())
        m_contacts = std::make_unique<ContactResponse>(*m_model, colliders, m_params.collision, *m_cloth_bvh);
    if (m_params.self_collision.enabled)
        m_self = std::make_unique<SelfContactResponse>(*m_model, m_params.self_collision, *m_cloth_bvh,
                                                       self_landing_band());
    m_par.threads = m_params.threads;
    m_strain_limiter = std::make_unique<StrainLimiter>(*m_model);
    m_system_dt = system_step(m_params.integrator, m_params.dt);
    m_system = std::make_unique<ImplicitEulerSystem>(*m_model, m_system_dt, m_params.air_drag,
                                                     m_params.resolved_partitions(m_model->num_vertices()),
                                                     m_params.air_drag_overrides_materials);
    if (m_params.single_precision) {
        m_A_float = PartitionedMatrix<float>(m_system->pattern());
        if (m_params.preconditioner != PreconditionerKind::amg)
            m_M_float = std::make_unique<SsorSplitting<float>>(m_params.preconditioner, m_params.ssor_omega);
    } else {
        m_A_double = PartitionedMatrix<double>(m_system->pattern());
        if (m_params.preconditioner != PreconditionerKind::amg)
            m_M_double = std::make_unique<SsorSplitting<double>>(m_params.preconditioner, m_params.ssor_omega);
    }
    const auto& old_of_new = m_system->decomposition().old_of_new();
    m_free_mask.resize(old_of_new.size());
    for (size_t i = 0; i < old_of_new.size(); ++i) m_free_mask[i] = m_model->free_mask()[old_of_new[i]];
    m_x = m_model->initial_positions();
    m_v = MatX3::Zero(m_x.rows(), 3);
    m_pin_target = pin_positions();
    m_dv = VecX::Zero(3 * m_x.rows());
    if (m_params.preconditioner == PreconditionerKind::amg) {
        if (m_params.single_precision) m_amg_float = build_amg(m_A_float);
        else m_amg_double = build_amg(m_A_double);
    }
}

template <typename Real>
std::unique_ptr<AmgPreconditioner<Real>> Simulator::build_amg(PartitionedMatrix<Real>& A) {
    // Aggregates and patterns from the rest state's system, so that they depend on the scene alone
    // and a run resumed from a checkpoint builds the same hierarchy; each step refreshes the values.
    AssemblyTimers timers;
    m_system->assemble(m_model->rest(), MatX3::Zero(m_x.rows(), 3), m_params.gravity, A, m_b, m_par, timers);
    const auto& old_of_new = m_system->decomposition().old_of_new();
    MatX3 rest_solver(old_of_new.size(), 3);
    for (size_t i = 0; i < old_of_new.size(); ++i) rest_solver.row(i) = m_model->rest().row(old_of_new[i]);
    const std::vector<char> filterable = m_system->bending_only_blocks();
    return std::make_unique<AmgPreconditioner<Real>>(A, m_free_mask, rest_solver, AmgSettings{}, m_par, &filterable);
}

void Simulator::set_threads(int threads) {
    const ExclusiveUse::Scope use(m_in_use, "set_threads");
    if (threads < 1 || threads > kMaxThreads)
        throw std::invalid_argument("threads must be between 1 and " + std::to_string(kMaxThreads) + " (this machine has " +
                                    std::to_string(hardware_threads()) + " processors); got " + std::to_string(threads));
    m_params.threads = threads;
    m_par.threads = threads;
}

const Collider& Simulator::collider(Index i) const {
    if (i < 0 || i >= num_colliders())
        throw std::invalid_argument("collider index " + std::to_string(i) + " out of range: the scene has " +
                                    std::to_string(num_colliders()) + " colliders");
    return m_contacts->collider(i);
}

void Simulator::set_wind(const MatX3& wind) {
    const ExclusiveUse::Scope use(m_in_use, "set_wind");
    if (wind.rows() != 0 && wind.rows() != m_model->num_vertices())
        throw std::invalid_argument("wind has " + std::to_string(wind.rows()) + " rows but the scene has " +
                                    std::to_string(m_model->num_vertices()) +
                                    " vertices: pass #V x 3 air velocities (m/s) for all cloths, in model order");
    if (!wind.allFinite()) throw std::invalid_argument("wind contains NaN or infinite values: pass finite velocities");
    m_wind = wind;
}

void Simulator::add_external_force_terms() {
    m_external_terms.clear();
    const AirDrag& drag = m_system->air_drag();
    const bool windy = m_wind.rows() != 0 && (drag.isotropic() ? m_params.air_drag > 0.0 : drag.any());
    if (!windy && !m_model->has_pressure()) return;
    const Index nv = m_model->num_vertices();
    MatX3 f = MatX3::Zero(nv, 3);
    if (windy && drag.isotropic()) {
        const VecX& area = m_model->vertex_area();
        for (Index i = 0; i < nv; ++i) f.row(i) = (m_params.air_drag * area[i]) * m_wind.row(i);
    } else if (windy) {
        // Per-material drag: D_i w_i with the normal at the step start, as the implicit drag uses.
        std::vector<Mat3> D;
        drag.matrices(m_x, D, m_par);
        for (Index i = 0; i < nv; ++i) f.row(i) = (D[i] * m_wind.row(i).transpose()).transpose();
    }
    if (m_model->has_pressure()) {
        // p times each triangle's area vector, a third on each corner, at x0 (explicit: the
        // pressure's stiffness is left out of the step matrix); serial, so thread-independent.
        const MatX3i& T = m_model->topology().triangles();
        const auto& cloth_of_triangle = m_model->triangle_material();
        for (Index t = 0; t < T.rows(); ++t) {
            const double p = m_model->pressure(cloth_of_triangle[t]);
            if (p == 0.0) continue;
            const Vec3 a = m_x.row(T(t, 0)).transpose();
            const Vec3 area_vector = 0.5 * (m_x.row(T(t, 1)).transpose() - a).cross(m_x.row(T(t, 2)).transpose() - a);
            for (int k = 0; k < 3; ++k) f.row(T(t, k)) += (p / 3.0) * area_vector.transpose();
        }
    }
    const auto& free = m_model->free_mask();
    for (Index i = 0; i < nv; ++i) {
        if (!free[i] || f.row(i).isZero(0.0)) continue;
        DiagonalTerm term;
        term.vertex = i;
        term.rhs = m_system_dt * f.row(i).transpose();
        m_external_terms.push_back(term);
    }
}

void Simulator::set_collider_positions(Index index, const MatX3& end_of_frame) {
    const ExclusiveUse::Scope use(m_in_use, "set_collider_positions");
    if (!m_contacts || index < 0 || index >= m_contacts->num_colliders())
        throw std::invalid_argument("collider index " + std::to_string(index) + " out of range: the scene has " +
                                    std::to_string(num_colliders()) + " colliders");
    m_contacts->collider(index).set_frame_target(end_of_frame);
}

MatX3 Simulator::pin_positions() const {
    const ExclusiveUse::Scope use(m_in_use, "pin_positions");
    const auto& pins = m_model->pinned();
    MatX3 p(pins.size(), 3);
    for (size_t k = 0; k < pins.size(); ++k) p.row(k) = m_x.row(pins[k]);
    return p;
}

MatX3 Simulator::pin_targets() const {
    const ExclusiveUse::Scope use(m_in_use, "pin_targets");
    MatX3 p(m_model->pinned().size(), 3);
    for (size_t k = 0; k < m_model->pinned().size(); ++k) p.row(k) = pin_target(nullptr, k).transpose();
    return p;
}

Vec3 Simulator::pin_target(const MatX3* pin_targets, size_t k) const {
    if (pin_targets) return pin_targets->row(k).transpose();
    // An exact pin with no new target stays where it is; a soft pin keeps aiming at its last target.
    return m_model->is_exact_pin(k) ? Vec3(m_x.row(m_model->pinned()[k]).transpose()) : Vec3(m_pin_target.row(k).transpose());
}

SimulatorState Simulator::state() const {
    const ExclusiveUse::Scope use(m_in_use, "state");
    SimulatorState s;
    s.positions = m_x;
    s.velocities = m_v;
    const auto& new_of_old = m_system->decomposition().new_of_old();
    s.warm_start.resize(m_dv.size());
    for (size_t i = 0; i < new_of_old.size(); ++i) s.warm_start.segment<3>(3 * i) = m_dv.segment<3>(3 * new_of_old[i]);
    s.step_count = m_step_count;
    s.frame_count = m_frame_count;
    s.scene_hash = m_scene_hash;
    for (Index c = 0; c < num_colliders(); ++c) s.collider_positions.push_back(m_contacts->collider(c).x0());
    s.pin_targets.resize(m_model->pinned().size(), 3);
    for (size_t k = 0; k < m_model->pinned().size(); ++k) s.pin_targets.row(k) = pin_target(nullptr, k).transpose();
    s.bdf2_history = m_bdf2;
    return s;
}

void Simulator::restore_state(const SimulatorState& s) {
    const ExclusiveUse::Scope use(m_in_use, "restore_state");
    const Index n = m_x.rows();
    auto fail = [](const std::string& what) { throw std::invalid_argument("restore_state: " + what); };
    if (s.positions.rows() != n || s.velocities.rows() != n)
        fail("positions and velocities must be " + std::to_string(n) + " x 3 (all cloths of this scene); got " +
             std::to_string(s.positions.rows()) + " and " + std::to_string(s.velocities.rows()) + " rows");
    if (s.warm_start.size() != 3 * n) fail("warm_start must have " + std::to_string(3 * n) + " values");
    if (!s.positions.allFinite() || !s.velocities.allFinite() || !s.warm_start.allFinite() || !s.pin_targets.allFinite())
        fail("the state contains NaN or infinite values");
    if (s.step_count < 0 || s.frame_count < 0) fail("step and frame counts must be non-negative");
    const Bdf2History& history = s.bdf2_history;
    if (!history.empty() && (history.positions.rows() != n || history.velocities.rows() != n || history.forces.rows() != n))
        fail("the BDF2 history must have " + std::to_string(n) + " rows per array");
    if (!history.empty() &&
        !(history.positions.allFinite() && history.velocities.allFinite() && history.forces.allFinite()))
        fail("the BDF2 history contains NaN or infinite values");
    if (s.scene_hash != m_scene_hash)
        fail("the state was taken from another scene (the rest shape, triangles, materials or colliders differ, "
             "even if the vertex counts match): restore it only into a Simulator built from the same cloths and "
             "colliders, or start from the rest shape");
    if (static_cast<Index>(s.collider_positions.size()) != num_colliders())
        fail("the state has " + std::to_string(s.collider_positions.size()) + " colliders but the scene has " +
             std::to_string(num_colliders()));
    for (Index c = 0; c < num_colliders(); ++c) m_contacts->collider(c).restart_at(s.collider_positions[c]);
    m_x = s.positions;
    m_v = s.velocities;
    const auto& new_of_old = m_system->decomposition().new_of_old();
    for (size_t i = 0; i < new_of_old.size(); ++i) m_dv.segment<3>(3 * new_of_old[i]) = s.warm_start.segment<3>(3 * i);
    const auto& pins = m_model->pinned();
    if (s.pin_targets.rows() == static_cast<Index>(pins.size())) {
        m_pin_target = s.pin_targets;
    } else {  // a state from another pin set: soft pins aim where their vertices are
        m_pin_target.resize(pins.size(), 3);
        for (size_t k = 0; k < pins.size(); ++k) m_pin_target.row(k) = m_x.row(pins[k]);
    }
    m_step_count = s.step_count;
    m_bdf2 = m_params.integrator == Integrator::bdf2 ? history : Bdf2History{};
    m_amg_stale = true;
    m_frame_count = s.frame_count;
}

void Simulator::check_positions(const MatX3& x, const char* what) const {
    if (x.rows() != m_model->num_vertices())
        throw std::invalid_argument(std::string(what) + ": x has " + std::to_string(x.rows()) +
                                    " rows but the scene has " + std::to_string(m_model->num_vertices()) +
                                    " vertices: pass #V x 3 positions of all cloths, in model order");
    if (!x.allFinite())
        throw std::invalid_argument(std::string(what) + ": x contains NaN or infinite values: pass finite positions");
}

MatX3 Simulator::elastic_forces(const MatX3& x) {
    const ExclusiveUse::Scope use(m_in_use, "elastic_forces");
    check_positions(x, "elastic_forces");
    return m_system->elastic_forces(x, m_par);
}

Eigen::MatrixXd Simulator::stiffness_dense(const MatX3& x) {
    const ExclusiveUse::Scope use(m_in_use, "stiffness");
    check_positions(x, "stiffness");
    return m_system->stiffness_dense(x, m_par);
}

double Simulator::elastic_energy(const MatX3& x) const {
    check_positions(x, "elastic_energy");
    return m_system->elastic_energy(x);
}

double Simulator::kinetic_energy() const {
    const ExclusiveUse::Scope use(m_in_use, "kinetic_energy");
    const VecX& m = m_model->vertex_mass();
    double e = 0.0;
    for (Index i = 0; i < m_v.rows(); ++i) e += 0.5 * m[i] * m_v.row(i).squaredNorm();
    return e;
}

void Simulator::system(PartitionedMatrix<double>& A, VecX& b, std::vector<char>& free_mask) {
    const ExclusiveUse::Scope use(m_in_use, "system");
    AssemblyTimers timers;
    A = PartitionedMatrix<double>(m_system->pattern());
    m_system->assemble(m_x, m_v, m_params.gravity, A, b, m_par, timers);
    if (m_params.integrator == Integrator::bdf2) {
        if (m_bdf2.empty()) start_bdf2_history();
        add_bdf2_history_terms(b);
    }
    free_mask = m_free_mask;
}

template <typename Real>
PcgResult Simulator::run_pcg(const PartitionedMatrix<Real>& A, const SsorSplitting<Real>* ssor,
                             const AmgPreconditioner<Real>* amg, const PcgSettings& settings, PcgTimers& timers) {
    const StencilCouplings* couplings = m_self_couplings.empty() ? nullptr : &m_self_couplings;
    if (amg) return pcg_preconditioned(A, *amg, m_b, m_dv, m_free_mask, settings, m_par, timers, couplings);
    return pcg(A, *ssor, m_b, m_dv, m_free_mask, settings, m_par, timers, couplings);
}

template <typename Real>
PcgResult Simulator::solve(PartitionedMatrix<Real>& A, SsorSplitting<Real>* ssor,
                           const std::unique_ptr<AmgPreconditioner<Real>>& amg, const MatX3& v0, StepStats& stats) {
    AssemblyTimers assembly;
    bool amg_refreshed = false;
    m_system->assemble(m_x, v0, m_params.gravity, A, m_b, m_par, assembly);
    if (!m_contact_terms.empty() || !m_self_terms.empty() || !m_soft_pin_terms.empty() || !m_external_terms.empty()) {
        ScopedTimer t(assembly.assembly);
        m_system->add_diagonal_terms(m_contact_terms, A, m_b);
        m_system->add_diagonal_terms(m_self_terms, A, m_b);
        m_system->add_diagonal_terms(m_soft_pin_terms, A, m_b);
        m_system->add_diagonal_terms(m_external_terms, A, m_b);
    }
    if (m_params.integrator == Integrator::bdf2) {
        ScopedTimer t(assembly.assembly);
        add_bdf2_history_terms(m_b);
    }
    stats.forces = assembly.forces;
    stats.assembly = assembly.assembly;
    {
        ScopedTimer t(stats.pc_setup);
        try {
            if (ssor) setup_preconditioner(*ssor, A, m_par);
            else if (amg_full_refresh_due()) {
                amg->refresh_values(A, m_par);
                amg_refreshed = true;
                ++stats.amg_refreshes;
                m_amg_stale = false;
            } else if (m_amg_last_iterations > m_amg_fresh_iterations + kAmgRefreshWorth) {
                // The last substep paid more in extra iterations than a refresh costs.
                amg->refresh_values(A, m_par, true);
                amg_refreshed = true;
                ++stats.amg_refreshes;
            } else {
                amg->refresh_fine_values(A, m_par);
            }
        } catch (const NonSpdBlockError& error) {
            const auto& old_of_new = m_system->decomposition().old_of_new();
            const std::string where = error.row() < static_cast<Index>(old_of_new.size())
                                          ? "the 3x3 block of " + vertex_label(old_of_new[error.row()])
                                          : std::string("a 3x3 diagonal block");
            throw SimulationError("the step matrix is not positive definite at " + step_label() + ": " + where +
                                  " is not SPD (zero or negative mass, or a broken contact term); the state was left "
                                  "at the last good step.");
        }
    }
    PcgTimers pcg_timers;
    PcgResult result;
    {
        ScopedTimer t(stats.solve);
        const bool stale = amg && !amg_refreshed;
        PcgSettings first = m_params.cg;
        if (stale) first.max_iterations = std::min(first.max_iterations, amg_stale_budget());
        result = run_pcg(A, ssor, amg.get(), first, pcg_timers);
        if (!result.converged && stale) {
            // Coarse levels from an earlier step no longer fit this one (a new contact, a fold):
            // refresh them all and go on from where CG stopped, within the solve's own budget.
            {
                ScopedTimer setup(stats.pc_setup);
                amg->refresh_values(A, m_par, true);
            }
            amg_refreshed = true;
            ++stats.amg_refreshes;
            PcgSettings rest = m_params.cg;
            rest.max_iterations = std::max(1, m_params.cg.max_iterations - result.iterations);
            const PcgResult second = run_pcg(A, ssor, amg.get(), rest, pcg_timers);
            result = {result.iterations + second.iterations, second.relative_residual, second.converged};
        } else if (amg_refreshed) {
            m_amg_fresh_iterations = result.iterations;
        }
        m_amg_last_iterations = result.iterations;
        if (!result.converged) {
            // One retry from where CG stopped, with four times the iterations: a hard step (a new
            // contact, a fast pin) may need more than the usual budget.  Never a silently wrong step.
            PcgSettings retry = m_params.cg;
            retry.max_iterations = 4 * m_params.cg.max_iterations;
            const PcgResult second = run_pcg(A, ssor, amg.get(), retry, pcg_timers);
            result = {result.iterations + second.iterations, second.relative_residual, second.converged};
        }
    }
    stats.pc_apply = pcg_timers.pc_apply;
    stats.spmv = pcg_timers.spmv;
    stats.vector_ops = pcg_timers.vector_ops;
    return result;
}

bool Simulator::amg_full_refresh_due() const {
    // Frame-aligned, so a run resumed at a frame boundary refreshes exactly where the original did.
    return m_amg_stale || m_step_count % m_params.substeps == 0;
}

int Simulator::amg_stale_budget() const { return m_amg_fresh_iterations + 2 * kAmgRefreshWorth; }

std::string Simulator::step_label() const {
    std::ostringstream label;
    label << "frame " << (m_step_count / m_params.substeps + 1) << ", step " << (m_step_count + 1) << " (substep "
          << (m_step_count % m_params.substeps + 1) << " of " << m_params.substeps << ")";
    return label.str();
}

std::string Simulator::vertex_label(Index i) const {
    Index cloth = 0;
    while (cloth + 1 < m_model->num_cloths() && i >= m_model->offset(cloth + 1)) ++cloth;
    return "cloth '" + m_model->name(cloth) + "' vertex " + std::to_string(i - m_model->offset(cloth));
}

void Simulator::check_state(const MatX3& x, const MatX3& v) const {
    static const char* kAdvice =
        " The state was left at the last good step; try more substeps (smaller dt), a tighter cg_tolerance "
        "or a less extreme material.";
    const double max_speed2 = m_params.max_speed_m_s * m_params.max_speed_m_s;
    const auto& free = m_model->free_mask();
    for (Index i = 0; i < x.rows(); ++i) {
        if (!x.row(i).allFinite() || !v.row(i).allFinite())
            throw SimulationError("simulation became unstable at " + step_label() + ": " + vertex_label(i) +
                                  " has a non-finite position or velocity." + kAdvice);
        // Pinned vertices move as their targets say, however fast; a free vertex this fast has blown up.
        if (free[i] && v.row(i).squaredNorm() > max_speed2) {
            std::ostringstream msg;
            msg << "simulation became unstable at " << step_label() << ": " << vertex_label(i) << " moves at "
                << v.row(i).norm() << " m/s, beyond max_speed_m_s = " << m_params.max_speed_m_s << "." << kAdvice;
            throw SimulationError(msg.str());
        }
    }
}

void Simulator::check_pin_targets(const MatX3* pin_targets) const {
    const size_t num_pins = m_model->pinned().size();
    if (pin_targets && pin_targets->rows() != static_cast<Index>(num_pins))
        throw std::invalid_argument("pin targets have " + std::to_string(pin_targets->rows()) + " rows but the scene has " +
                                    std::to_string(num_pins) + " pinned vertices: pass one target per pin");
    if (pin_targets && !pin_targets->allFinite())
        throw std::invalid_argument("pin targets contain NaN or infinite values: pass finite positions");
}

double Simulator::self_landing_band() const {
    // A layer lying still closes g h^2 of its gap in a step of free fall; the cloth-cloth springs
    // see a pair that far outside the contact distance, and a quarter more for its own motion, up to
    // one contact distance (faster approaches land on the next step's springs or the CCD impulses).
    // Twice g h^2 tests 1.4x the pairs on the piled ribbon for the same outcome (docs/benchmarks.md).
    const SelfCollisionSettings& self = m_params.self_collision;
    if (!(self.penalty_stiffness > 0.0)) return 0.0;
    const double h = m_params.dt;
    return std::min(self.contact_distance_m, kLandingBandFalls * m_params.gravity.norm() * h * h);
}

void Simulator::detect_proximity(CollisionStats& coll) {
    m_contact_terms.clear();
    m_self_terms.clear();
    if (m_self) m_self->detect_proximity(m_x, m_v, m_params.dt, m_par, coll);
    if (m_contacts) {
        const int n = m_params.substeps, s = static_cast<int>(m_step_count % n);
        m_contacts->begin_step(static_cast<double>(s) / n, static_cast<double>(s + 1) / n, m_par, coll);
        m_contacts->detect_proximity(m_x, m_par, coll);
        m_contacts->add_penalty_terms(m_v, m_params.gravity, m_params.dt, m_contact_terms, coll);
    }
    m_self_couplings.clear();
    if (m_self && m_self->has_penalty_terms()) {
        std::vector<CouplingTerm> couplings;
        m_self->add_penalty_terms(m_v, m_params.gravity, m_params.dt, m_self_terms, couplings, coll);
        const auto& new_of_old = m_system->decomposition().new_of_old();
        for (CouplingTerm& c : couplings)
            for (Index& row : c.row) row = new_of_old[row];  // user vertices -> solver rows
        m_self_couplings.assign(std::move(couplings), static_cast<Index>(m_x.rows()));
    }
}

std::vector<char> Simulator::vertices_on_colliders() const {
    std::vector<char> on_collider(m_x.rows(), 0);
    for (const DiagonalTerm& term : m_contact_terms) on_collider[term.vertex] = 1;
    return on_collider;
}

void Simulator::apply_pins(const MatX3* pin_targets) {
    const auto& pins = m_model->pinned();
    const auto& new_of_old = m_system->decomposition().new_of_old();
    for (size_t k = 0; k < pins.size(); ++k) {
        if (!m_model->is_exact_pin(k)) continue;
        const Index i = pins[k];
        const Vec3 target = pin_target(pin_targets, k);
        // The velocity change whose x1 = carried + dt_system v1 (integrate) lands on the target.
        m_dv.segment<3>(3 * new_of_old[i]) = (target - carried_position(i)) / m_system_dt - m_v.row(i).transpose();
    }
    add_soft_pin_terms(pin_targets);
    add_external_force_terms();
}

void Simulator::add_soft_pin_terms(const MatX3* pin_targets) {
    const double h = m_system_dt;  // x1 = carried + h v1 for either integrator
    m_soft_pin_terms.clear();
    for (const SoftPin& pin : m_model->soft_pins()) {
        const Vec3 target = pin_target(pin_targets, static_cast<size_t>(pin.pin));
        const Vec3 predicted = carried_position(pin.vertex) + h * m_v.row(pin.vertex).transpose();
        DiagonalTerm term;
        term.vertex = pin.vertex;
        term.block = (h * h * pin.stiffness) * Mat3::Identity();
        term.rhs = -h * pin.stiffness * (predicted - target);
        m_soft_pin_terms.push_back(term);
    }
}

void Simulator::solve_velocity_change(StepStats& stats) {
    const PcgResult result = m_params.single_precision ? solve(m_A_float, m_M_float.get(), m_amg_float, m_v, stats)
                                                       : solve(m_A_double, m_M_double.get(), m_amg_double, m_v, stats);
    stats.cg_iterations = result.iterations;
    stats.cg_residual = result.relative_residual;
    stats.cg_converged = result.converged;
    // A non-finite residual comes from a non-finite state, which check_state names by vertex.
    if (!result.converged && std::isfinite(result.relative_residual)) {
        std::ostringstream msg;
        msg << "the linear solve did not converge at " << step_label() << ": relative residual "
            << result.relative_residual << " after " << result.iterations << " CG iterations (tolerance "
            << m_params.cg.tolerance << ", limit " << m_params.cg.max_iterations
            << " plus a retry of 4x). The state was left at the last good step; raise cg_max_iterations, "
               "use more substeps (smaller dt) or a looser cg_tolerance.";
        throw SimulationError(msg.str());
    }
}

void Simulator::integrate(const MatX3* pin_targets, MatX3& x1, MatX3& v1) const {
    const auto& pins = m_model->pinned();
    const double h = m_params.dt;
    const auto& old_of_new = m_system->decomposition().old_of_new();
    v1 = m_v;
    for (size_t i = 0; i < old_of_new.size(); ++i) v1.row(old_of_new[i]) += m_dv.segment<3>(3 * i).transpose();
    x1.resize(m_x.rows(), 3);
    for (Index i = 0; i < m_x.rows(); ++i) x1.row(i) = (carried_position(i) + m_system_dt * v1.row(i).transpose()).transpose();
    for (size_t k = 0; k < pins.size(); ++k) {
        if (!m_model->is_exact_pin(k)) continue;
        const Index i = pins[k];
        const Vec3 target = pin_target(pin_targets, k);
        v1.row(i) = (target - m_x.row(i).transpose()).transpose() / h;
        x1.row(i) = target.transpose();  // exactly on target, no round-off drift
    }
}

void Simulator::start_bdf2_history() {
    // The previous step of a motion through (x0, v0) under gravity alone, by Taylor expansion:
    // x_1 = x0 - h v0 + h^2 g / 2, v_1 = v0 - h g for free vertices, the elastic forces unchanged.
    // (A constant-velocity start left an O(h) velocity error that BDF2's root 1 never damps; with
    // the elastic acceleration too, a stiff seam spring's h^2 a0 / 2 put the history 10 cm away.)
    const double h = m_params.dt;
    const auto& free = m_model->free_mask();
    m_bdf2.positions = m_x - h * m_v;
    m_bdf2.velocities = m_v;
    for (Index i = 0; i < m_x.rows(); ++i)
        if (free[i]) {
            m_bdf2.positions.row(i) += (0.5 * h * h) * m_params.gravity.transpose();
            m_bdf2.velocities.row(i) -= h * m_params.gravity.transpose();
        }
    m_bdf2.forces = m_system->elastic_forces(m_x, m_par);
}

Vec3 Simulator::carried_position(Index i) const {
    const Vec3 x0 = m_x.row(i).transpose();
    if (m_params.integrator != Integrator::bdf2) return x0;
    return x0 + (x0 - m_bdf2.positions.row(i).transpose()) / 3.0;
}

void Simulator::add_bdf2_history_terms(VecX& b) const {
    // With x1 - x0 = (x0 - x_1)/3 + g v1 and g = 2h/3, linearizing M (v1 - v0 - (v0 - v_1)/3) = g f(x1, v1)
    // about x0 gives implicit Euler's system at step g plus M (v0 - v_1)/3 - g K (x0 - x_1)/3, whose
    // stiffness product is taken as the secant K (x0 - x_1) = f(x_1) - f(x0) of the elastic forces
    // (exact for the linear bending and seam forces).
    const MatX3& f0 = m_system->step_start_elastic_forces();
    const VecX& mass = m_model->vertex_mass();
    const auto& new_of_old = m_system->decomposition().new_of_old();
    const double g = m_system_dt;
    for (Index i = 0; i < m_x.rows(); ++i) {
        const Vec3 term = (mass[i] / 3.0) * (m_v.row(i) - m_bdf2.velocities.row(i)).transpose() +
                          (g / 3.0) * (f0.row(i) - m_bdf2.forces.row(i)).transpose();
        b.segment<3>(3 * new_of_old[i]) += term;
    }
}

void Simulator::advance_bdf2_history(const MatX3& x1_integrated, MatX3& x1, MatX3& v1) {
    const double h = m_params.dt;
    Bdf2History next;
    next.positions = m_x;
    next.velocities = m_v;
    next.forces = m_system->step_start_elastic_forces();
    for (Index i = 0; i < x1.rows(); ++i) {
        if (x1.row(i) == x1_integrated.row(i)) continue;
        // Moved by a constraint stage: its velocity is the step's motion, its history one of
        // constant velocity (so the next step's history terms vanish for it).
        v1.row(i) = (x1.row(i) - m_x.row(i)) / h;
        next.velocities.row(i) = v1.row(i);
    }
    m_bdf2 = std::move(next);
}

StrainLimitStats Simulator::limit_strain(MatX3& x1, MatX3& v1) const {
    return m_strain_limiter->apply(m_x, x1, v1, m_params.dt, m_params.strain_limit,
                                   m_params.strain_limit_overrides_materials, m_params.strain_limit_iterations, m_par);
}

void Simulator::resolve_collider_impacts(MatX3& x1, MatX3& v1, CollisionStats& coll) {
    if (!m_contacts->apply_impulses(m_x, x1, v1, m_params.dt, m_par, coll))
        m_contacts->apply_fail_safe(m_x, x1, v1, m_params.dt, m_par, coll);
}

void Simulator::resolve_collisions(MatX3& x1, MatX3& v1, bool repel, CollisionStats& coll) {
    const double h = m_params.dt;
    // Cloth-cloth repulsion and stopping impulses first, then the collider response (infinite-mass
    // obstacles), then the cloth-cloth fail-safe (rigid zones, freeze to x0), so no cloth-cloth
    // crossing survives.  Pinned vertices are never moved.
    bool self_clean = false;
    if (m_self) {
        if (repel) m_self->apply_repulsion(m_x, x1, v1, h, m_params.gravity, m_par, coll);
        self_clean = m_self->apply_impulses(m_x, x1, v1, h, m_par, coll);
    }
    if (m_contacts) resolve_collider_impacts(x1, v1, coll);
    // The fail-safe's CCD is skipped when the impulses left no impact and the collider response
    // moved nothing since (it found no impact), saving one self traversal in most steps.
    // The cloth-cloth fail-safe moves vertices (rigid zones) after the collider response; when it
    // does, the collider response runs again, and so on until neither changes anything (a few
    // rounds at most: the cloth-cloth fail-safe ends by holding vertices at x0).
    if (!m_self || (self_clean && coll.impulse_passes == 0 && coll.failsafe_projected == 0 && coll.failsafe_frozen == 0))
        return;
    const std::vector<char> on_collider = vertices_on_colliders();
    const int first_impacts = coll.ccd_impacts;
    for (int round = 0; round < 4; ++round) {
        const MatX3 before_self = x1;
        // Zones on a collider slide in the first round; should the collider response then have to
        // correct anything, they are held at x0 from the next (collider-free for static colliders).
        m_self->apply_fail_safe(m_x, x1, v1, h, m_par, coll, &on_collider,
                                round == 0 ? AnchoredZones::sliding : AnchoredZones::held);
        if (!m_contacts || x1 == before_self) break;
        const MatX3 before_collider = x1;
        resolve_collider_impacts(x1, v1, coll);
        if (x1 == before_collider) break;
    }
    coll.ccd_impacts = first_impacts;
}

void Simulator::limit_and_resolve(MatX3& x1, MatX3& v1, StepStats& stats) {
    const bool limited = m_strain_limiter->active(m_params.strain_limit, m_params.strain_limit_overrides_materials);
    if (limited) {
        const StrainLimitStats s = limit_strain(x1, v1);
        stats.strain_limited_edges = static_cast<int>(s.limited_edges);
        stats.strain_limit_passes = s.iterations;
    }
    const MatX3 limited_x1 = limited ? x1 : MatX3();
    resolve_collisions(x1, v1, true, stats.collision);
    if (!limited || x1 == limited_x1) return;
    // The response moves vertices without regard to the limit (a row of a falling ribbon stopped
    // by the plane below while the next row falls on, a repelled layer, a rigid impact zone held at
    // x0: a ribbon at defaults reached 225% yarn strain), so the limit runs again on its result and
    // the response (without the repulsion, whose pairs are x0's) checks the limited motion, until
    // the limit finds nothing, or fewer than half as many edges beyond it as the round before (the
    // two then fight: in a piled ribbon, eight such rounds cost 4x the frame and left 127%) while
    // none of them is more than kFarBeyondLimit beyond its length, or kLimitResponseRounds pass.
    // The response always has the last word: no crossing for a strain within the limit.  The round
    // that stops keeps its limited motion only if the response finds nothing to change in it (kept
    // unchecked, it let a piled ribbon cross itself).
    const int first_impacts = stats.collision.ccd_impacts, first_self_impacts = stats.collision.self_impacts;
    Index previous_limited = 0;
    MatX3 limited_x, limited_v;
    for (int round = 0; round < kLimitResponseRounds; ++round) {
        // Limited into a copy, which replaces x1 only once the response has checked it.
        limited_x = x1;
        limited_v = v1;
        const StrainLimitStats s = limit_strain(limited_x, limited_v);
        if (s.limited_edges == 0) break;
        stats.strain_limit_passes += s.iterations;
        ++stats.strain_limit_rounds;
        const bool last = round > 0 && 2 * s.limited_edges > previous_limited && s.worst_excess < kFarBeyondLimit;
        const MatX3 before_response = last ? limited_x : MatX3();
        resolve_collisions(limited_x, limited_v, false, stats.collision);
        if (last && limited_x != before_response) break;
        x1.swap(limited_x);
        v1.swap(limited_v);
        if (last) break;
        previous_limited = s.limited_edges;
    }
    stats.collision.ccd_impacts = first_impacts;
    stats.collision.self_impacts = first_self_impacts;
}

void Simulator::step(const MatX3* pin_targets) {
    const ExclusiveUse::Scope use(m_in_use, "step");
    check_pin_targets(pin_targets);
    StepStats stats;
    {
        ScopedTimer step_timer(stats.step);
        if (m_params.integrator == Integrator::bdf2 && m_bdf2.empty()) start_bdf2_history();
        detect_proximity(stats.collision);
        apply_pins(pin_targets);
        solve_velocity_change(stats);
        MatX3 x1, v1;
        integrate(pin_targets, x1, v1);
        const MatX3 x1_integrated = m_params.integrator == Integrator::bdf2 ? x1 : MatX3();
        limit_and_resolve(x1, v1, stats);
        check_state(x1, v1);
        stats.max_strain = m_strain_limiter->max_strain(x1);
        if (m_params.integrator == Integrator::bdf2) advance_bdf2_history(x1_integrated, x1, v1);
        // Assign (not swap): storage stays put, so numpy views of the positions remain valid.
        m_x = x1;
        m_v = v1;
        if (pin_targets) m_pin_target = *pin_targets;
    }
    ++m_step_count;
    if (m_contacts && m_step_count % m_params.substeps == 0) m_contacts->end_frame();
    stats.coll_handling = stats.collision.total();
    stats.steps = 1;
    m_last = stats;
    m_total.accumulate(stats);
}

void Simulator::advance_frame(const MatX3* pin_targets) {
    const ExclusiveUse::Scope use(m_in_use, "advance_frame");
    const int n = m_params.substeps;
    if (!pin_targets) {
        for (int s = 0; s < n; ++s) step(nullptr);
    } else {
        if (pin_targets->rows() != static_cast<Index>(m_model->pinned().size()))
            throw std::invalid_argument("pin targets have " + std::to_string(pin_targets->rows()) +
                                        " rows but the scene has " + std::to_string(m_model->pinned().size()) +
                                        " pinned vertices: pass one target per pin");
        const MatX3 start = this->pin_targets();
        for (int s = 0; s < n; ++s) {
            const double w = static_cast<double>(s + 1) / n;
            const MatX3 target = (s + 1 == n) ? *pin_targets : MatX3((1.0 - w) * start + w * (*pin_targets));
            step(&target);
        }
    }
    ++m_frame_count;
}

}  // namespace muslin
