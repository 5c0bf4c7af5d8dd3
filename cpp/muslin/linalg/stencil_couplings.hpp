#pragma once
#include <array>
#include <vector>

#include "muslin/common/coupling_term.hpp"
#include "muslin/common/parallel.hpp"
#include "muslin/common/types.hpp"

namespace muslin {

/// Rank-one couplings of up to four rows each, outside a matrix's fixed pattern (the cloth-cloth
/// contact springs between any two sheets): the operator C = sum_p c_p (u_p u_p^T - L_p) of
/// CouplingTerms (common/coupling_term.hpp), L_p the diagonal blocks the matrix carries in the
/// coupling's place (a Gershgorin bound of it, so that a preconditioner built from the matrix sees
/// the spring).  PCG multiplies by A + C (pcg.hpp): the
/// step's operator is the exact Hessian while the preconditioner keeps the dominating diagonal.
/// A product takes two passes: project() stores each term's u_p^T x once (the team's share of the
/// terms, then a barrier), and multiply_add_rows sums row i's terms in the order they were added
/// from those values, so a product is bit-identical however the rows are split among threads.  (One
/// pass recomputed u_p^T x for each of a term's four rows: 5.7% of a piled ribbon's step.)
class StencilCouplings {
public:
    void clear();
    /// The terms (rows in solver order, < num_rows; c >= 0; the matrix already carries c l_q n n^T
    /// on row q), indexed by row.
    void assign(std::vector<CouplingTerm> terms, Index num_rows);
    bool empty() const { return m_terms.empty(); }
    Index size() const { return static_cast<Index>(m_terms.size()); }

    /// Every thread of `team` calls it, with x complete (written on every row): stores u_p^T x of
    /// each term for the next multiply_add_rows on the same x, and returns after a barrier.
    void project(const Team& team, const VecX& x) const;
    /// y_i += (C x)_i for rows [begin, end) of 3-vectors, x the vector of the last project().
    void multiply_add_rows(Index begin, Index end, const VecX& x, VecX& y) const;

private:
    std::vector<CouplingTerm> m_terms;
    std::vector<Index> m_row_offsets;                 ///< CSR over rows into m_entries
    struct RowEntry {
        Vec3 scaled_normal;  ///< c_p w_q n_p of the term's row q
        Index term;
    };
    std::vector<RowEntry> m_entries;                  ///< in term order per row
    std::vector<Mat3> m_lumped;                       ///< per coupled row: sum of its terms' c_p l_q n_p n_p^T
    std::vector<Index> m_lumped_slot;                 ///< per row: its m_lumped entry, -1 where no term
    mutable std::vector<double> m_projection;         ///< u_p^T x per term (project())
};

}  // namespace muslin
