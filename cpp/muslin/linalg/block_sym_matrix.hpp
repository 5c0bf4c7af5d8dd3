#pragma once
#include <array>
#include <memory>
#include <vector>

#include "muslin/common/parallel.hpp"
#include "muslin/common/types.hpp"

namespace muslin {

/// Sparsity of a symmetric matrix of 3x3 blocks, upper triangle with diagonal, block CRS (paper
/// sec. 4.1).  Each row lists its diagonal block first, then columns in ascending order.  Built
/// once per topology; values are refilled every step.
class BlockSymPattern final {
public:
    /// `pairs`: vertex pairs (i, j) that couple; order and duplicates do not matter.
    BlockSymPattern(Index num_rows, const std::vector<std::array<Index, 2>>& pairs);

    Index num_rows() const { return m_num_rows; }
    Index num_blocks() const { return static_cast<Index>(m_cols.size()); }
    const std::vector<Index>& row_begin() const { return m_row_begin; }
    const std::vector<Index>& cols() const { return m_cols; }
    /// Slot of block (i, j) with i <= j; -1 if absent.
    Index slot(Index i, Index j) const;
    /// For each row r: the strictly-upper slots (k, r), k < r, that hold block A_kr (row r of the
    /// lower triangle, read transposed).  CRS in m_lower_begin / m_lower_slots / m_lower_rows.
    const std::vector<Index>& lower_begin() const { return m_lower_begin; }
    const std::vector<Index>& lower_slots() const { return m_lower_slots; }
    const std::vector<Index>& lower_rows() const { return m_lower_rows; }

private:
    Index m_num_rows;
    std::vector<Index> m_row_begin, m_cols;
    std::vector<Index> m_lower_begin, m_lower_slots, m_lower_rows;
};

/// Values over a BlockSymPattern; `Real` is the storage precision (float or double, paper sec.
/// 4.4).  Blocks are row-major 3x3; vectors are always double.
template <typename Real>
class BlockSymMatrix final {
public:
    using Block = Eigen::Matrix<Real, 3, 3, Eigen::RowMajor>;

    BlockSymMatrix() = default;
    explicit BlockSymMatrix(std::shared_ptr<const BlockSymPattern> pattern);

    const BlockSymPattern& pattern() const { return *m_pattern; }
    std::shared_ptr<const BlockSymPattern> pattern_ptr() const { return m_pattern; }
    Index num_rows() const { return m_pattern->num_rows(); }
    Eigen::Map<Block> block(Index slot) { return Eigen::Map<Block>(m_values.data() + 9 * static_cast<size_t>(slot)); }
    Eigen::Map<const Block> block(Index slot) const {
        return Eigen::Map<const Block>(m_values.data() + 9 * static_cast<size_t>(slot));
    }
    std::vector<Real>& values() { return m_values; }
    const std::vector<Real>& values() const { return m_values; }
    void set_zero();

    /// y = A x for the full symmetric matrix.  Row-parallel gather over the upper blocks and the
    /// transposed strictly-upper blocks of each column: race-free and thread-count independent.
    void multiply(const VecX& x, VecX& y, const Parallelism& par) const;

    /// Dense copy of the full symmetric matrix (tests and diagnostics only).
    Eigen::MatrixXd to_dense() const;

private:
    std::shared_ptr<const BlockSymPattern> m_pattern;
    std::vector<Real> m_values;
};

extern template class BlockSymMatrix<float>;
extern template class BlockSymMatrix<double>;

}  // namespace muslin
