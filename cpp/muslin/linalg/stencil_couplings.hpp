#pragma once
#include <array>
#include <vector>

#include "muslin/common/types.hpp"

namespace muslin {

/// Rank-one couplings of up to four rows each, outside a matrix's fixed pattern (the cloth-cloth
/// contact springs between any two sheets): the operator C = sum_p c_p (u_p u_p^T - L_p), with
/// u_p = sum_q w_pq e_{r_pq} (x) n_p and L_p = sum_q l_pq e_{r_pq} e_{r_pq}^T (x) n_p n_p^T the
/// diagonal blocks the matrix carries in the coupling's place (a Gershgorin bound of it, so that a
/// preconditioner built from the matrix sees the spring).  PCG multiplies by A + C (pcg.hpp): the
/// step's operator is the exact Hessian while the preconditioner keeps the dominating diagonal.
/// Row i's product sums row i's terms in the order they were added, so a product is bit-identical
/// however the rows are split among threads.
class StencilCouplings {
public:
    void clear();
    /// One term: rows (solver order) with weights w, the direction n, c >= 0, and the diagonal
    /// coefficients l (the matrix already carries c l_q n n^T on row q; 0 where it carries none).
    void add(const std::array<Index, 4>& rows, const std::array<double, 4>& weights, const Vec3& normal,
             double coefficient, const std::array<double, 4>& lumped);
    /// Indexes the terms by row (after the last add, before the first product); rows < num_rows.
    void finish(Index num_rows);
    bool empty() const { return m_terms.empty(); }
    Index size() const { return static_cast<Index>(m_terms.size()); }

    /// y_i += (C x)_i for rows [begin, end) of 3-vectors; reads x on any row.
    void multiply_add_rows(Index begin, Index end, const VecX& x, VecX& y) const;

private:
    struct Term {
        std::array<Index, 4> row;
        std::array<double, 4> weight, lumped;
        Vec3 normal;
        double coefficient;
    };
    std::vector<Term> m_terms;
    std::vector<Index> m_row_offsets;                 ///< CSR over rows into m_entries
    std::vector<std::pair<Index, int>> m_entries;     ///< (term, slot), in term order per row
};

}  // namespace muslin
