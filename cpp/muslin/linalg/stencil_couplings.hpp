#pragma once
#include <array>
#include <vector>

#include "muslin/common/coupling_term.hpp"
#include "muslin/common/types.hpp"

namespace muslin {

/// Rank-one couplings of up to four rows each, outside a matrix's fixed pattern (the cloth-cloth
/// contact springs between any two sheets): the operator C = sum_p c_p (u_p u_p^T - L_p) of
/// CouplingTerms (common/coupling_term.hpp), L_p the diagonal blocks the matrix carries in the
/// coupling's place (a Gershgorin bound of it, so that a preconditioner built from the matrix sees
/// the spring).  PCG multiplies by A + C (pcg.hpp): the
/// step's operator is the exact Hessian while the preconditioner keeps the dominating diagonal.
/// Row i's product sums row i's terms in the order they were added, so a product is bit-identical
/// however the rows are split among threads.
class StencilCouplings {
public:
    void clear();
    /// The terms (rows in solver order, < num_rows; c >= 0; the matrix already carries c l_q n n^T
    /// on row q), indexed by row.
    void assign(std::vector<CouplingTerm> terms, Index num_rows);
    bool empty() const { return m_terms.empty(); }
    Index size() const { return static_cast<Index>(m_terms.size()); }

    /// y_i += (C x)_i for rows [begin, end) of 3-vectors; reads x on any row.
    void multiply_add_rows(Index begin, Index end, const VecX& x, VecX& y) const;

private:
    std::vector<CouplingTerm> m_terms;
    std::vector<Index> m_row_offsets;                 ///< CSR over rows into m_entries
    std::vector<std::pair<Index, int>> m_entries;     ///< (term, slot), in term order per row
};

}  // namespace muslin
