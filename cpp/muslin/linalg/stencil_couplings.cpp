#include "muslin/linalg/stencil_couplings.hpp"

#include <stdexcept>
#include <string>
#include <utility>

namespace muslin {

void StencilCouplings::clear() {
    m_terms.clear();
    m_row_offsets.clear();
    m_entries.clear();
    m_projection.clear();
    m_lumped.clear();
    m_lumped_slot.clear();
}

void StencilCouplings::assign(std::vector<CouplingTerm> terms, Index num_rows) {
    for (const CouplingTerm& t : terms) {
        if (!(t.coefficient >= 0.0)) throw std::invalid_argument("StencilCouplings: a coupling's coefficient must be >= 0");
        for (Index r : t.row)
            if (r < 0 || r >= num_rows)
                throw std::out_of_range("StencilCouplings: row " + std::to_string(r) + " outside [0, " +
                                        std::to_string(num_rows) + ")");
    }
    m_terms = std::move(terms);
    m_row_offsets.assign(static_cast<size_t>(num_rows) + 1, 0);
    auto carries = [](const CouplingTerm& t, int q) { return t.weight[q] != 0.0 || t.lumped[q] != 0.0; };
    for (const CouplingTerm& t : m_terms)
        for (int q = 0; q < 4; ++q)
            if (carries(t, q)) ++m_row_offsets[t.row[q] + 1];
    for (Index i = 0; i < num_rows; ++i) m_row_offsets[i + 1] += m_row_offsets[i];
    m_entries.resize(m_row_offsets.back());
    m_projection.assign(m_terms.size(), 0.0);
    // Each entry's c w_q n, and per row the sum of its terms' c l_q n n^T (applied once per row).
    m_lumped_slot.assign(static_cast<size_t>(num_rows), -1);
    Index num_coupled_rows = 0;
    for (Index i = 0; i < num_rows; ++i)
        if (m_row_offsets[i] < m_row_offsets[i + 1]) m_lumped_slot[i] = num_coupled_rows++;
    m_lumped.assign(static_cast<size_t>(num_coupled_rows), Mat3::Zero());
    std::vector<Index> fill(m_row_offsets.begin(), m_row_offsets.end() - 1);
    for (Index p = 0; p < size(); ++p) {
        const CouplingTerm& t = m_terms[p];
        for (int q = 0; q < 4; ++q) {
            if (!carries(t, q)) continue;
            m_entries[fill[t.row[q]]++] = {(t.coefficient * t.weight[q]) * t.normal, p};
            m_lumped[m_lumped_slot[t.row[q]]] += (t.coefficient * t.lumped[q]) * (t.normal * t.normal.transpose());
        }
    }
}

void StencilCouplings::project(const Team& team, const VecX& x) const {
    if (m_terms.empty()) return;
    team.barrier();  // no thread still reads the previous product's values
    const auto [first, last] = team.share(size());
    for (Index p = first; p < last; ++p) {
        const CouplingTerm& t = m_terms[p];
        double along = 0.0;
        for (int r = 0; r < 4; ++r) along += t.weight[r] * t.normal.dot(x.segment<3>(3 * t.row[r]));
        m_projection[p] = along;
    }
    team.barrier();
}

void StencilCouplings::multiply_add_rows(Index begin, Index end, const VecX& x, VecX& y) const {
    if (m_terms.empty()) return;
    for (Index i = begin; i < end; ++i) {
        if (m_lumped_slot[i] < 0) continue;
        Vec3 sum = -(m_lumped[m_lumped_slot[i]] * x.segment<3>(3 * i));
        for (Index e = m_row_offsets[i]; e < m_row_offsets[i + 1]; ++e)
            sum += m_projection[m_entries[e].term] * m_entries[e].scaled_normal;
        y.segment<3>(3 * i) += sum;
    }
}

}  // namespace muslin
