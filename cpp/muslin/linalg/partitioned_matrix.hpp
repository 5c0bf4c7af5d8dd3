#pragma once
#include <array>
#include <memory>
#include <vector>

#include "muslin/common/types.hpp"
#include "muslin/partition/domain_decomposition.hpp"

namespace muslin {

/// Sparsity of the system matrix split by domains (paper sec. 4.2), in solver order.  For part p:
///   Aloc: its rows x its columns, symmetric, stored as the upper triangle with the diagonal
///         block first in each row (3x3-block CRS);
///   Aext: its interface rows x the external columns they couple to (rectangular, full).
/// A coupling between two parts is stored twice, A_ij in Aext of i's part and A_ji = A_ij^T in
/// Aext of j's part, so each part reads only its own rows.  Every part's blocks are contiguous
/// in one value array: [Aloc_0, Aext_0, Aloc_1, Aext_1, ...].
class PartitionedPattern final {
public:
    /// `pairs`: coupled vertex pairs in *user* order.
    PartitionedPattern(std::shared_ptr<const DomainDecomposition> decomposition,
                       const std::vector<std::array<Index, 2>>& pairs);

    const DomainDecomposition& decomposition() const { return *m_decomposition; }
    Index num_rows() const { return m_decomposition->num_vertices(); }
    Index num_parts() const { return m_decomposition->num_parts(); }
    Index num_blocks() const { return static_cast<Index>(m_cols.size()); }
    /// Blocks of part p: [part_block_begin(p), part_block_begin(p + 1)).
    Index part_block_begin(Index p) const { return m_part_block_begin[p]; }

    /// Row i's Aloc blocks [loc_begin(i), loc_end(i)) (the first is the diagonal), then its Aext
    /// blocks [loc_end(i), ext_end(i)) (empty for interior rows).
    Index loc_begin(Index i) const { return m_row_begin[i]; }
    Index loc_end(Index i) const { return m_loc_end[i]; }
    Index ext_end(Index i) const { return m_row_begin[i + 1]; }
    /// Column (solver index) of each block.
    const std::vector<Index>& cols() const { return m_cols; }

    /// Where block A_ij (solver indices) lives: up to two slots, each with a transpose flag
    /// (A_ij is stored transposed when it lands in row j).  Returns the count (0 if absent).
    int slots(Index i, Index j, std::array<Index, 2>& slot, std::array<bool, 2>& transposed) const;

private:
    Index find(Index col, Index begin, Index end) const;

    std::shared_ptr<const DomainDecomposition> m_decomposition;
    std::vector<Index> m_row_begin, m_loc_end, m_cols, m_part_block_begin;
};

/// Values over a PartitionedPattern, stored in precision `Real` (float or double, paper sec. 4.4)
/// through one code path; vectors are double.
template <typename Real>
class PartitionedMatrix final {
public:
    using Block = Eigen::Matrix<Real, 3, 3, Eigen::RowMajor>;

    PartitionedMatrix() = default;
    explicit PartitionedMatrix(std::shared_ptr<const PartitionedPattern> pattern);
    /// The same matrix in another storage precision.
    template <typename OtherReal>
    explicit PartitionedMatrix(const PartitionedMatrix<OtherReal>& other)
        : m_pattern(other.pattern_ptr()), m_values(other.data(), other.data() + 9 * size_t(other.pattern().num_blocks())) {}

    std::shared_ptr<const PartitionedPattern> pattern_ptr() const { return m_pattern; }

    const PartitionedPattern& pattern() const { return *m_pattern; }
    Index num_rows() const { return m_pattern->num_rows(); }
    Real* data() { return m_values.data(); }
    const Real* data() const { return m_values.data(); }
    Eigen::Map<const Block> block(Index s) const { return Eigen::Map<const Block>(m_values.data() + 9 * size_t(s)); }

    /// y = A x on the rows of part p (solver order): the symmetric Aloc kernel, which visits each
    /// stored block once and scatters its transpose inside the part, then y_bnd += Aext x_ext.
    /// Writes only part p's rows of y, so parts run in parallel without synchronisation.
    void multiply_part(Index p, const VecX& x, VecX& y) const;
    /// y += (selected blocks of A) x on rows [begin, end) of one part: the diagonal block if
    /// `diagonal`, the Aloc off-diagonal blocks (and their transposes, scattered inside the part)
    /// if `local`, and always the Aext blocks.
    void multiply_add_rows(Index begin, Index end, bool diagonal, bool local, const VecX& x, VecX& y) const;

    /// Fills the blocks from a dense symmetric matrix given in *user* order (tests, diagnostics).
    void set_from_dense_user_order(const Eigen::MatrixXd& dense);

    /// Dense copy of the full symmetric matrix in solver order (tests, diagnostics).
    Eigen::MatrixXd to_dense() const;

private:
    std::shared_ptr<const PartitionedPattern> m_pattern;
    std::vector<Real> m_values;
};

extern template class PartitionedMatrix<float>;
extern template class PartitionedMatrix<double>;

}  // namespace muslin
