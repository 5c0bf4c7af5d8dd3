#include "muslin/linalg/stencil_couplings.hpp"

#include <stdexcept>
#include <string>
#include <utility>

namespace muslin {

void StencilCouplings::clear() {
    m_terms.clear();
    m_row_offsets.clear();
    m_entries.clear();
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
    std::vector<Index> fill(m_row_offsets.begin(), m_row_offsets.end() - 1);
    for (Index p = 0; p < size(); ++p)
        for (int q = 0; q < 4; ++q)
            if (carries(m_terms[p], q)) m_entries[fill[m_terms[p].row[q]]++] = {p, q};
}

void StencilCouplings::multiply_add_rows(Index begin, Index end, const VecX& x, VecX& y) const {
    if (m_terms.empty()) return;
    for (Index i = begin; i < end; ++i) {
        Vec3 sum = Vec3::Zero();
        for (Index e = m_row_offsets[i]; e < m_row_offsets[i + 1]; ++e) {
            const auto [p, q] = m_entries[e];
            const CouplingTerm& t = m_terms[p];
            double along = 0.0;  // u_p^T x
            for (int r = 0; r < 4; ++r) along += t.weight[r] * t.normal.dot(x.segment<3>(3 * t.row[r]));
            sum += (t.coefficient * (t.weight[q] * along - t.lumped[q] * t.normal.dot(x.segment<3>(3 * i)))) * t.normal;
        }
        y.segment<3>(3 * i) += sum;
    }
}

}  // namespace muslin
