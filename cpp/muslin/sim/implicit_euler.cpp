#include "muslin/sim/implicit_euler.hpp"

#include <algorithm>

#include "muslin/common/timer.hpp"

namespace muslin {

namespace {

constexpr int kBlocks = MembraneEnergy::kBlocksPerTriangle;
constexpr int kTrianglePairs[kBlocks][2] = {{0, 0}, {1, 1}, {2, 2}, {0, 1}, {0, 2}, {1, 2}};

std::vector<std::array<Index, 2>> coupled_pairs(const SceneModel& model) {
    std::vector<std::array<Index, 2>> pairs = model.topology().edges();
    const auto bending = model.bending().coupled_pairs();  // the curvature stencils' 2-rings
    pairs.insert(pairs.end(), bending.begin(), bending.end());
    for (const auto& p : model.seams().pairs())  // open seams couple their two sides
        pairs.push_back({std::min(p[0], p[1]), std::max(p[0], p[1])});
    return pairs;
}

using RowBlock = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;

}  // namespace

ImplicitEulerSystem::ImplicitEulerSystem(const SceneModel& model, double dt, double air_drag, Index num_parts,
                                         bool air_drag_overrides_materials)
    : m_model(model), m_dt(dt), m_air_drag(air_drag), m_drag(model, air_drag, air_drag_overrides_materials) {
    const Topology& topo = model.topology();
    const MatX3i& T = topo.triangles();
    const Index nf = topo.num_triangles(), nv = topo.num_vertices();
    const auto pairs = coupled_pairs(model);
    auto decomposition = std::make_shared<DomainDecomposition>(nv, pairs, num_parts);
    m_pattern = std::make_shared<PartitionedPattern>(decomposition, pairs);
    m_K = PartitionedMatrix<double>(m_pattern);
    const auto& new_of_old = decomposition->new_of_old();
    const Index nblocks = m_pattern->num_blocks();

    // Membrane element blocks -> matrix blocks (a counting sort keeps element order per block).
    std::vector<std::array<Index, 2>> slot_of(kBlocks * size_t(nf));
    std::vector<std::array<bool, 2>> transposed_of(slot_of.size());
    std::vector<int> count_of(slot_of.size());
    m_slot_begin.assign(nblocks + 1, 0);
    for (Index f = 0; f < nf; ++f)
        for (int p = 0; p < kBlocks; ++p) {
            const size_t k = kBlocks * size_t(f) + p;
            const Index i = new_of_old[T(f, kTrianglePairs[p][0])], j = new_of_old[T(f, kTrianglePairs[p][1])];
            count_of[k] = m_pattern->slots(i, j, slot_of[k], transposed_of[k]);
            for (int c = 0; c < count_of[k]; ++c) ++m_slot_begin[slot_of[k][c] + 1];
        }
    for (Index s = 0; s < nblocks; ++s) m_slot_begin[s + 1] += m_slot_begin[s];
    m_contributions.resize(m_slot_begin[nblocks]);
    {
        std::vector<Index> fill(m_slot_begin.begin(), m_slot_begin.end() - 1);
        for (size_t k = 0; k < slot_of.size(); ++k)
            for (int c = 0; c < count_of[k]; ++c)
                m_contributions[fill[slot_of[k][c]]++] = {static_cast<Index>(k), transposed_of[k][c]};
    }

    // Vertex <- element force entries (triangle corners, then the bending stencils' entries).
    const BendingEnergy& bending = model.bending();
    const auto& stencil_vertex = bending.stencil_vertex();
    const Index nb = bending.num_entries();
    m_vertex_begin.assign(nv + 1, 0);
    for (Index f = 0; f < nf; ++f)
        for (int a = 0; a < 3; ++a) ++m_vertex_begin[T(f, a) + 1];
    for (Index k = 0; k < nb; ++k) ++m_vertex_begin[stencil_vertex[k] + 1];
    const auto& seam_pairs = model.seams().pairs();
    const Index ns = model.seams().num_pairs();
    for (Index p = 0; p < ns; ++p)
        for (int side = 0; side < 2; ++side) ++m_vertex_begin[seam_pairs[p][side] + 1];
    for (Index v = 0; v < nv; ++v) m_vertex_begin[v + 1] += m_vertex_begin[v];
    m_vertex_entries.resize(m_vertex_begin[nv]);
    {
        std::vector<Index> fill(m_vertex_begin.begin(), m_vertex_begin.end() - 1);
        for (Index f = 0; f < nf; ++f)
            for (int a = 0; a < 3; ++a) m_vertex_entries[fill[T(f, a)]++] = 3 * f + a;
        for (Index k = 0; k < nb; ++k) m_vertex_entries[fill[stencil_vertex[k]]++] = 3 * nf + k;
        for (Index p = 0; p < ns; ++p)
            for (int side = 0; side < 2; ++side) m_vertex_entries[fill[seam_pairs[p][side]]++] = 3 * nf + nb + 2 * p + side;
    }
    m_element_forces.resize(3 * size_t(nf) + size_t(nb) + 2 * size_t(ns));

    // Constant bending Hessian q I3 per block (q alone is stored), unscaled and scaled by (h + beta).
    m_bending_values.assign(size_t(nblocks), 0.0);
    m_bending_values_scaled.assign(m_bending_values.size(), 0.0);
    std::array<Index, 2> slot;
    std::array<bool, 2> transposed;
    bending.for_each_hessian_block([&](Index row, Index va, Index vc, double q) {
        const double beta = model.materials()[bending.row_material(row)].damping_s;
        const int count = m_pattern->slots(new_of_old[va], new_of_old[vc], slot, transposed);
        for (int k = 0; k < count; ++k) {  // q I3 is symmetric: orientation does not matter
            m_bending_values[size_t(slot[k])] += q;
            m_bending_values_scaled[size_t(slot[k])] += (dt + beta) * q;
        }
    });
    // Seam springs' constant Hessian k [I -I; -I I] per pair, undamped (h alone).
    model.seams().for_each_hessian_block([&](Index va, Index vc, double q) {
        const int count = m_pattern->slots(new_of_old[va], new_of_old[vc], slot, transposed);
        for (int k = 0; k < count; ++k) {
            m_bending_values[size_t(slot[k])] += q;
            m_bending_values_scaled[size_t(slot[k])] += dt * q;
        }
    });

    m_triangle_scale.resize(nf);
    m_unit_scale.assign(nf, 1.0);
    for (Index f = 0; f < nf; ++f) m_triangle_scale[f] = dt + model.materials()[model.triangle_material()[f]].damping_s;
}

std::vector<char> ImplicitEulerSystem::bending_only_blocks() const {
    const auto& new_of_old = decomposition().new_of_old();
    std::vector<std::pair<Index, Index>> direct;  // mesh edges and seams, solver order, (low, high)
    auto add = [&](Index a, Index b) {
        const Index i = new_of_old[a], j = new_of_old[b];
        direct.emplace_back(std::min(i, j), std::max(i, j));
    };
    for (const auto& e : m_model.topology().edges()) add(e[0], e[1]);
    for (const auto& p : m_model.seams().pairs()) add(p[0], p[1]);
    std::sort(direct.begin(), direct.end());
    const PartitionedPattern& P = *m_pattern;
    std::vector<char> bending_only(P.num_blocks(), 0);
    for (Index i = 0; i < P.num_rows(); ++i)
        for (Index s = P.loc_begin(i) + 1; s < P.ext_end(i); ++s) {
            const Index j = P.cols()[s];
            bending_only[s] = !std::binary_search(direct.begin(), direct.end(), std::pair{std::min(i, j), std::max(i, j)});
        }
    return bending_only;
}

void ImplicitEulerSystem::compute_element_forces(const MatX3& x, bool with_blocks, const std::vector<double>& scale,
                                                 double tension_scale, const Parallelism& par) {
    m_model.membrane().compute(x, m_element_forces, with_blocks ? &m_element_blocks : nullptr, scale, tension_scale,
                               par);
    const BendingEnergy& bending = m_model.bending();
    const size_t offset = 3 * size_t(m_model.topology().num_triangles());
    const SeamSprings& seams = m_model.seams();
    m_element_forces.resize(offset + size_t(bending.num_entries()) + 2 * size_t(seams.num_pairs()));
    bending.compute(x, m_element_forces.data() + offset, par);
    seams.compute(x, m_element_forces.data() + offset + bending.num_entries());
}

void ImplicitEulerSystem::gather_forces(MatX3& f, const Parallelism& par) const {
    f.resize(m_model.num_vertices(), 3);
    parallel_for(m_model.num_vertices(), par, [&](Index v0, Index v1) {
        for (Index v = v0; v < v1; ++v) {
            Vec3 acc = Vec3::Zero();
            for (Index k = m_vertex_begin[v]; k < m_vertex_begin[v + 1]; ++k) acc += m_element_forces[m_vertex_entries[k]];
            f.row(v) = acc.transpose();
        }
    });
}

void ImplicitEulerSystem::gather_stiffness(const std::vector<double>& bending_values, PartitionedMatrix<double>& K,
                                           const Parallelism& par) const {
    double* values = K.data();
    parallel_for(
        m_pattern->num_parts(), par,
        [&](Index p0, Index p1) {
            for (Index s = m_pattern->part_block_begin(p0); s < m_pattern->part_block_begin(p1); ++s) {
                Eigen::Map<RowBlock> out(values + 9 * size_t(s));
                out.setZero();
                out.diagonal().setConstant(bending_values[size_t(s)]);
                for (Index k = m_slot_begin[s]; k < m_slot_begin[s + 1]; ++k) {
                    const Mat3& blk = m_element_blocks[m_contributions[k].block];
                    if (m_contributions[k].transposed) out += blk.transpose();
                    else out += blk;
                }
            }
        },
        1);
}

template <typename Real>
void ImplicitEulerSystem::assemble(const MatX3& x0, const MatX3& v0, const Vec3& gravity, PartitionedMatrix<Real>& A,
                                   VecX& b, const Parallelism& par, AssemblyTimers& timers) {
    const Index nv = m_model.num_vertices();
    const double h = m_dt;
    const auto& old_of_new = decomposition().old_of_new();
    {
        ScopedTimer t(timers.forces);
        compute_element_forces(x0, true, m_triangle_scale, m_dt, par);
        gather_forces(m_force, par);
    }
    ScopedTimer t(timers.assembly);
    gather_stiffness(m_bending_values_scaled, m_K, par);
    const bool drag_blocks = !m_drag.isotropic();
    if (drag_blocks) m_drag.matrices(x0, m_drag_blocks, par);
    m_v_solver.resize(3 * nv);
    m_Kv.resize(3 * nv);
    parallel_for(nv, par, [&](Index i0, Index i1) {
        for (Index i = i0; i < i1; ++i) m_v_solver.segment<3>(3 * i) = v0.row(old_of_new[i]).transpose();
    });
    const Index num_parts = m_pattern->num_parts();
    const VecX& mass = m_model.vertex_mass();
    const VecX& area = m_model.vertex_area();
    b.resize(3 * nv);
    Real* out = A.data();
    const double* in = m_K.data();
    parallel_for(
        num_parts, par,
        [&](Index p0, Index p1) {
            for (Index p = p0; p < p1; ++p) {
                m_K.multiply_part(p, m_v_solver, m_Kv);
                const auto& dd = decomposition();
                for (Index i = dd.part_begin(p); i < dd.part_end(p); ++i) {
                    const Index u = old_of_new[i];
                    if (drag_blocks) {
                        b.segment<3>(3 * i) = h * (m_force.row(u).transpose() + mass[u] * gravity -
                                                   m_drag_blocks[u] * v0.row(u).transpose() - m_Kv.segment<3>(3 * i));
                        continue;
                    }
                    const double drag = m_air_drag * area[u];
                    b.segment<3>(3 * i) = h * (m_force.row(u).transpose() + mass[u] * gravity -
                                               drag * v0.row(u).transpose() - m_Kv.segment<3>(3 * i));
                }
                // A = h K~ + diag(M + h D), in the storage precision of A.
                for (Index s = m_pattern->part_block_begin(p); s < m_pattern->part_block_begin(p + 1); ++s)
                    for (int k = 0; k < 9; ++k) out[9 * size_t(s) + k] = static_cast<Real>(h * in[9 * size_t(s) + k]);
                for (Index i = dd.part_begin(p); i < dd.part_end(p); ++i) {
                    const Index u = old_of_new[i];
                    if (drag_blocks) {
                        // M + h D_i, D_i the 3x3 drag block (symmetric: orientation does not matter).
                        const Mat3 block = mass[u] * Mat3::Identity() + h * m_drag_blocks[u];
                        for (int r = 0; r < 3; ++r)
                            for (int c = 0; c < 3; ++c)
                                out[9 * size_t(m_pattern->loc_begin(i)) + 3 * r + c] += static_cast<Real>(block(r, c));
                        continue;
                    }
                    const double diag = mass[u] + h * m_air_drag * area[u];
                    for (int d = 0; d < 3; ++d)
                        out[9 * size_t(m_pattern->loc_begin(i)) + 4 * d] += static_cast<Real>(diag);
                }
            }
        },
        1);
}

template <typename Real>
void ImplicitEulerSystem::add_diagonal_terms(const std::vector<DiagonalTerm>& terms, PartitionedMatrix<Real>& A,
                                             VecX& b) const {
    const auto& new_of_old = decomposition().new_of_old();
    Real* out = A.data();
    for (const DiagonalTerm& t : terms) {
        const Index i = new_of_old[t.vertex];
        Real* blk = out + 9 * size_t(m_pattern->loc_begin(i));
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 3; ++c) blk[3 * r + c] += static_cast<Real>(t.block(r, c));
        b.segment<3>(3 * i) += t.rhs;
    }
}

MatX3 ImplicitEulerSystem::elastic_forces(const MatX3& x, const Parallelism& par) {
    compute_element_forces(x, false, m_unit_scale, 1.0, par);
    MatX3 f;
    gather_forces(f, par);
    return f;
}

Eigen::MatrixXd ImplicitEulerSystem::stiffness_dense(const MatX3& x, const Parallelism& par) {
    compute_element_forces(x, true, m_unit_scale, 1.0, par);
    PartitionedMatrix<double> K(m_pattern);
    gather_stiffness(m_bending_values, K, par);
    const Eigen::MatrixXd solver_order = K.to_dense();
    const auto& new_of_old = decomposition().new_of_old();
    const Index nv = m_model.num_vertices();
    Eigen::MatrixXd user(3 * nv, 3 * nv);
    for (Index a = 0; a < nv; ++a)
        for (Index c = 0; c < nv; ++c)
            user.block<3, 3>(3 * a, 3 * c) = solver_order.block<3, 3>(3 * new_of_old[a], 3 * new_of_old[c]);
    return user;
}

double ImplicitEulerSystem::elastic_energy(const MatX3& x) const {
    return m_model.membrane().energy(x) + m_model.bending().energy(x) + m_model.seams().energy(x);
}

template void ImplicitEulerSystem::assemble<float>(const MatX3&, const MatX3&, const Vec3&, PartitionedMatrix<float>&,
                                                   VecX&, const Parallelism&, AssemblyTimers&);
template void ImplicitEulerSystem::assemble<double>(const MatX3&, const MatX3&, const Vec3&, PartitionedMatrix<double>&,
                                                    VecX&, const Parallelism&, AssemblyTimers&);

template void ImplicitEulerSystem::add_diagonal_terms<float>(const std::vector<DiagonalTerm>&, PartitionedMatrix<float>&,
                                                             VecX&) const;
template void ImplicitEulerSystem::add_diagonal_terms<double>(const std::vector<DiagonalTerm>&,
                                                              PartitionedMatrix<double>&, VecX&) const;

}  // namespace muslin
