#include "muslin/linalg/block_sym_matrix.hpp"

#include <algorithm>
#include <stdexcept>

namespace muslin {

BlockSymPattern::BlockSymPattern(Index num_rows, const std::vector<std::array<Index, 2>>& pairs)
    : m_num_rows(num_rows) {
    std::vector<std::vector<Index>> upper(num_rows);
    for (Index i = 0; i < num_rows; ++i) upper[i].push_back(i);
    for (const auto& p : pairs) {
        if (p[0] < 0 || p[1] < 0 || p[0] >= num_rows || p[1] >= num_rows)
            throw std::invalid_argument("BlockSymPattern: pair index out of range");
        if (p[0] == p[1]) continue;
        upper[std::min(p[0], p[1])].push_back(std::max(p[0], p[1]));
    }
    m_row_begin.assign(num_rows + 1, 0);
    for (Index i = 0; i < num_rows; ++i) {
        auto& row = upper[i];
        std::sort(row.begin() + 1, row.end());
        row.erase(std::unique(row.begin() + 1, row.end()), row.end());
        m_row_begin[i + 1] = m_row_begin[i] + static_cast<Index>(row.size());
    }
    m_cols.reserve(m_row_begin[num_rows]);
    for (const auto& row : upper) m_cols.insert(m_cols.end(), row.begin(), row.end());

    m_lower_begin.assign(num_rows + 1, 0);
    for (Index i = 0; i < num_rows; ++i)
        for (Index s = m_row_begin[i] + 1; s < m_row_begin[i + 1]; ++s) ++m_lower_begin[m_cols[s] + 1];
    for (Index i = 0; i < num_rows; ++i) m_lower_begin[i + 1] += m_lower_begin[i];
    m_lower_slots.resize(m_lower_begin[num_rows]);
    m_lower_rows.resize(m_lower_begin[num_rows]);
    std::vector<Index> fill(m_lower_begin.begin(), m_lower_begin.end() - 1);
    for (Index i = 0; i < num_rows; ++i)  // rows ascending, so each column's list is sorted by row
        for (Index s = m_row_begin[i] + 1; s < m_row_begin[i + 1]; ++s) {
            const Index at = fill[m_cols[s]]++;
            m_lower_slots[at] = s;
            m_lower_rows[at] = i;
        }
}

Index BlockSymPattern::slot(Index i, Index j) const {
    if (i > j) std::swap(i, j);
    if (i < 0 || j >= m_num_rows) return -1;
    if (i == j) return m_row_begin[i];
    const auto begin = m_cols.begin() + m_row_begin[i] + 1;
    const auto end = m_cols.begin() + m_row_begin[i + 1];
    const auto it = std::lower_bound(begin, end, j);
    return (it != end && *it == j) ? static_cast<Index>(it - m_cols.begin()) : -1;
}

template <typename Real>
BlockSymMatrix<Real>::BlockSymMatrix(std::shared_ptr<const BlockSymPattern> pattern)
    : m_pattern(std::move(pattern)), m_values(9 * static_cast<size_t>(m_pattern->num_blocks()), Real(0)) {}

template <typename Real>
void BlockSymMatrix<Real>::set_zero() {
    std::fill(m_values.begin(), m_values.end(), Real(0));
}

template <typename Real>
void BlockSymMatrix<Real>::multiply(const VecX& x, VecX& y, const Parallelism& par) const {
    const auto& P = *m_pattern;
    const auto& rb = P.row_begin();
    const auto& cols = P.cols();
    const auto& lb = P.lower_begin();
    const auto& ls = P.lower_slots();
    const auto& lr = P.lower_rows();
    y.resize(x.size());
    parallel_for(P.num_rows(), par, [&](Index r0, Index r1) {
        for (Index r = r0; r < r1; ++r) {
            Vec3 acc = Vec3::Zero();
            for (Index s = rb[r]; s < rb[r + 1]; ++s)
                acc.noalias() += block(s).template cast<double>() * x.segment<3>(3 * cols[s]);
            for (Index k = lb[r]; k < lb[r + 1]; ++k)
                acc.noalias() += block(ls[k]).template cast<double>().transpose() * x.segment<3>(3 * lr[k]);
            y.segment<3>(3 * r) = acc;
        }
    });
}

template <typename Real>
Eigen::MatrixXd BlockSymMatrix<Real>::to_dense() const {
    const auto& P = *m_pattern;
    Eigen::MatrixXd dense = Eigen::MatrixXd::Zero(3 * P.num_rows(), 3 * P.num_rows());
    for (Index i = 0; i < P.num_rows(); ++i)
        for (Index s = P.row_begin()[i]; s < P.row_begin()[i + 1]; ++s) {
            const Index j = P.cols()[s];
            const Eigen::Matrix3d b = block(s).template cast<double>();
            dense.block<3, 3>(3 * i, 3 * j) = b;
            if (i != j) dense.block<3, 3>(3 * j, 3 * i) = b.transpose();
        }
    return dense;
}

template class BlockSymMatrix<float>;
template class BlockSymMatrix<double>;

}  // namespace muslin
