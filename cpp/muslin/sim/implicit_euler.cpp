#include "muslin/sim/implicit_euler.hpp"

#include "muslin/common/timer.hpp"

namespace muslin {

namespace {

constexpr int kTrianglePairs[MembraneEnergy::kBlocksPerTriangle][2] = {{0, 0}, {1, 1}, {2, 2}, {0, 1}, {0, 2}, {1, 2}};

std::vector<std::array<Index, 2>> coupled_pairs(const Topology& topology) {
    std::vector<std::array<Index, 2>> pairs = topology.edges();
    for (const Hinge& h : topology.hinges()) pairs.push_back({h.v[2], h.v[3]});  // bending couples the tips
    return pairs;
}

}  // namespace

ImplicitEulerSystem::ImplicitEulerSystem(const SceneModel& model, double dt, double air_drag)
    : m_model(model),
      m_dt(dt),
      m_air_drag(air_drag),
      m_pattern(std::make_shared<BlockSymPattern>(model.num_vertices(), coupled_pairs(model.topology()))),
      m_bending(m_pattern),
      m_K(m_pattern) {
    const Topology& topo = model.topology();
    const MatX3i& T = topo.triangles();
    const Index nf = topo.num_triangles(), nv = topo.num_vertices();
    const Index nslots = m_pattern->num_blocks();

    // Membrane block -> slot gather lists (counting sort keeps element order within a slot).
    std::vector<Index> slot_of(MembraneEnergy::kBlocksPerTriangle * static_cast<size_t>(nf));
    std::vector<char> transposed_of(slot_of.size());
    m_slot_begin.assign(nslots + 1, 0);
    for (Index f = 0; f < nf; ++f)
        for (int p = 0; p < MembraneEnergy::kBlocksPerTriangle; ++p) {
            const Index i = T(f, kTrianglePairs[p][0]), j = T(f, kTrianglePairs[p][1]);
            const Index s = m_pattern->slot(i, j);
            slot_of[MembraneEnergy::kBlocksPerTriangle * f + p] = s;
            transposed_of[MembraneEnergy::kBlocksPerTriangle * f + p] = i > j;
            ++m_slot_begin[s + 1];
        }
    for (Index s = 0; s < nslots; ++s) m_slot_begin[s + 1] += m_slot_begin[s];
    m_contributions.resize(m_slot_begin[nslots]);
    {
        std::vector<Index> fill(m_slot_begin.begin(), m_slot_begin.end() - 1);
        for (size_t k = 0; k < slot_of.size(); ++k)
            m_contributions[fill[slot_of[k]]++] = {static_cast<Index>(k), transposed_of[k] != 0};
    }

    // Vertex <- triangle corner force gather lists.
    m_vertex_begin.assign(nv + 1, 0);
    for (Index f = 0; f < nf; ++f)
        for (int a = 0; a < 3; ++a) ++m_vertex_begin[T(f, a) + 1];
    for (Index v = 0; v < nv; ++v) m_vertex_begin[v + 1] += m_vertex_begin[v];
    m_vertex_force_entries.resize(m_vertex_begin[nv]);
    {
        std::vector<Index> fill(m_vertex_begin.begin(), m_vertex_begin.end() - 1);
        for (Index f = 0; f < nf; ++f)
            for (int a = 0; a < 3; ++a) m_vertex_force_entries[fill[T(f, a)]++] = 3 * f + a;
    }

    // Constant bending Hessian, unscaled (for forces) and scaled by (h + beta) (for the system).
    const BendingEnergy& bending = model.bending();
    const auto& hinges = topo.hinges();
    m_bending_values.assign(9 * static_cast<size_t>(nslots), 0.0);
    m_bending_values_scaled.assign(m_bending_values.size(), 0.0);
    for (size_t e = 0; e < hinges.size(); ++e) {
        const double beta = model.materials()[model.triangle_material()[hinges[e].faces[0]]].damping_s;
        for (int a = 0; a < 4; ++a)
            for (int c = a; c < 4; ++c) {
                const Index i = hinges[e].v[a], j = hinges[e].v[c];
                const Index s = m_pattern->slot(i, j);
                const double q = bending.hessian_coefficient(static_cast<Index>(e), a, c);
                for (int d = 0; d < 3; ++d) {  // q * I3: symmetric, so orientation does not matter
                    m_bending_values[9 * s + 4 * d] += q;
                    m_bending_values_scaled[9 * s + 4 * d] += (dt + beta) * q;
                }
            }
    }
    m_bending.values() = m_bending_values;

    m_triangle_scale.resize(nf);
    m_unit_scale.assign(nf, 1.0);
    for (Index f = 0; f < nf; ++f) m_triangle_scale[f] = dt + model.materials()[model.triangle_material()[f]].damping_s;
}

void ImplicitEulerSystem::gather_stiffness(const std::vector<double>& bending_values, BlockSymMatrix<double>& K,
                                           const Parallelism& par) const {
    auto& values = K.values();
    parallel_for(m_pattern->num_blocks(), par, [&](Index s0, Index s1) {
        for (Index s = s0; s < s1; ++s) {
            Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> out(values.data() + 9 * static_cast<size_t>(s));
            out = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(bending_values.data() + 9 * static_cast<size_t>(s));
            for (Index k = m_slot_begin[s]; k < m_slot_begin[s + 1]; ++k) {
                const Mat3& blk = m_element_blocks[m_contributions[k].block];
                if (m_contributions[k].transposed) out += blk.transpose();
                else out += blk;
            }
        }
    });
}

void ImplicitEulerSystem::gather_forces(MatX3& f, const Parallelism& par) const {
    parallel_for(m_model.num_vertices(), par, [&](Index v0, Index v1) {
        for (Index v = v0; v < v1; ++v) {
            Vec3 acc = Vec3::Zero();
            for (Index k = m_vertex_begin[v]; k < m_vertex_begin[v + 1]; ++k) acc += m_element_forces[m_vertex_force_entries[k]];
            f.row(v) += acc.transpose();
        }
    });
}

template <typename Real>
void ImplicitEulerSystem::assemble(const MatX3& x0, const MatX3& v0, const Vec3& gravity, BlockSymMatrix<Real>& A,
                                   VecX& b, const Parallelism& par, AssemblyTimers& timers) {
    const Index nv = m_model.num_vertices();
    const double h = m_dt;
    {
        ScopedTimer t(timers.forces);
        m_model.membrane().compute(x0, m_element_forces, &m_element_blocks, m_triangle_scale, par);
        // f_el = -Q x (bending) + membrane element forces
        m_force.resize(nv, 3);
        VecX bend(3 * nv);
        m_bending.multiply(flat(x0), bend, par);
        flat(m_force) = -bend;
        gather_forces(m_force, par);
    }
    ScopedTimer t(timers.assembly);
    gather_stiffness(m_bending_values_scaled, m_K, par);
    m_K.multiply(flat(v0), m_Kv, par);
    const VecX& mass = m_model.vertex_mass();
    const VecX& area = m_model.vertex_area();
    b.resize(3 * nv);
    parallel_for(nv, par, [&](Index i0, Index i1) {
        for (Index i = i0; i < i1; ++i) {
            const double drag = m_air_drag * area[i];
            b.segment<3>(3 * i) = h * (m_force.row(i).transpose() + mass[i] * gravity - drag * v0.row(i).transpose() -
                                       m_Kv.segment<3>(3 * i));
        }
    });
    // A = h K~ + diag(M + h D), written into the storage precision of A.
    const auto& rb = m_pattern->row_begin();
    auto& out = A.values();
    const auto& in = m_K.values();
    parallel_for(nv, par, [&](Index i0, Index i1) {
        for (Index i = i0; i < i1; ++i) {
            for (Index s = rb[i]; s < rb[i + 1]; ++s)
                for (int k = 0; k < 9; ++k) out[9 * s + k] = static_cast<Real>(h * in[9 * s + k]);
            const double diag = mass[i] + h * m_air_drag * area[i];
            for (int d = 0; d < 3; ++d) out[9 * rb[i] + 4 * d] += static_cast<Real>(diag);
        }
    });
}

MatX3 ImplicitEulerSystem::elastic_forces(const MatX3& x, const Parallelism& par) {
    m_model.membrane().compute(x, m_element_forces, nullptr, m_unit_scale, par);
    MatX3 f(m_model.num_vertices(), 3);
    VecX bend(3 * m_model.num_vertices());
    m_bending.multiply(flat(x), bend, par);
    flat(f) = -bend;
    gather_forces(f, par);
    return f;
}

BlockSymMatrix<double> ImplicitEulerSystem::stiffness(const MatX3& x, const Parallelism& par) {
    m_model.membrane().compute(x, m_element_forces, &m_element_blocks, m_unit_scale, par);
    BlockSymMatrix<double> K(m_pattern);
    gather_stiffness(m_bending_values, K, par);
    return K;
}

double ImplicitEulerSystem::elastic_energy(const MatX3& x) const {
    return m_model.membrane().energy(x) + m_model.bending().energy(x);
}

template void ImplicitEulerSystem::assemble<float>(const MatX3&, const MatX3&, const Vec3&, BlockSymMatrix<float>&, VecX&,
                                                   const Parallelism&, AssemblyTimers&);
template void ImplicitEulerSystem::assemble<double>(const MatX3&, const MatX3&, const Vec3&, BlockSymMatrix<double>&,
                                                    VecX&, const Parallelism&, AssemblyTimers&);

}  // namespace muslin
