#include "muslin/linalg/partitioned_matrix.hpp"

#include <algorithm>
#include <type_traits>

#include "muslin/linalg/block_kernels.hpp"

namespace muslin {

PartitionedPattern::PartitionedPattern(std::shared_ptr<const DomainDecomposition> decomposition,
                                       const std::vector<std::array<Index, 2>>& pairs)
    : m_decomposition(std::move(decomposition)) {
    const DomainDecomposition& dd = *m_decomposition;
    const Index n = dd.num_vertices();
    const auto& new_of_old = dd.new_of_old();
    const auto& part = dd.part_of_new();
    std::vector<std::vector<Index>> upper(n), external(n);
    for (Index i = 0; i < n; ++i) upper[i].push_back(i);
    for (const auto& pr : pairs) {
        const Index a = new_of_old[pr[0]], b = new_of_old[pr[1]];
        if (a == b) continue;
        if (part[a] == part[b]) {
            upper[std::min(a, b)].push_back(std::max(a, b));
        } else {
            external[a].push_back(b);
            external[b].push_back(a);
        }
    }
    m_row_begin.assign(n + 1, 0);
    m_loc_end.assign(n, 0);
    m_part_block_begin.assign(1, 0);
    for (Index p = 0; p < dd.num_parts(); ++p) {
        for (Index i = dd.part_begin(p); i < dd.part_end(p); ++i) {
            auto& u = upper[i];
            std::sort(u.begin() + 1, u.end());
            u.erase(std::unique(u.begin() + 1, u.end()), u.end());
            auto& e = external[i];
            std::sort(e.begin(), e.end());
            e.erase(std::unique(e.begin(), e.end()), e.end());
            m_row_begin[i] = static_cast<Index>(m_cols.size());
            m_cols.insert(m_cols.end(), u.begin(), u.end());
            m_loc_end[i] = static_cast<Index>(m_cols.size());
            m_cols.insert(m_cols.end(), e.begin(), e.end());
        }
        m_part_block_begin.push_back(static_cast<Index>(m_cols.size()));
    }
    m_row_begin[n] = static_cast<Index>(m_cols.size());
}

Index PartitionedPattern::find(Index col, Index begin, Index end) const {
    const auto first = m_cols.begin() + begin, last = m_cols.begin() + end;
    const auto it = std::lower_bound(first, last, col);
    return (it != last && *it == col) ? static_cast<Index>(it - m_cols.begin()) : -1;
}

int PartitionedPattern::slots(Index i, Index j, std::array<Index, 2>& slot, std::array<bool, 2>& transposed) const {
    const auto& part = m_decomposition->part_of_new();
    if (i == j) {
        slot[0] = m_row_begin[i];
        transposed[0] = false;
        return 1;
    }
    if (part[i] == part[j]) {
        const Index lo = std::min(i, j), hi = std::max(i, j);
        slot[0] = find(hi, m_row_begin[lo] + 1, m_loc_end[lo]);
        transposed[0] = i > j;
        return slot[0] < 0 ? 0 : 1;
    }
    slot[0] = find(j, m_loc_end[i], m_row_begin[i + 1]);
    transposed[0] = false;
    slot[1] = find(i, m_loc_end[j], m_row_begin[j + 1]);
    transposed[1] = true;
    return (slot[0] < 0 || slot[1] < 0) ? 0 : 2;
}

template <typename Real>
PartitionedMatrix<Real>::PartitionedMatrix(std::shared_ptr<const PartitionedPattern> pattern)
    : m_pattern(std::move(pattern)), m_values(9 * size_t(m_pattern->num_blocks()), Real(0)) {}

template <typename Real>
void PartitionedMatrix<Real>::multiply_part(Index p, const VecX& x, VecX& y) const {
    const DomainDecomposition& dd = m_pattern->decomposition();
    const Index begin = dd.part_begin(p), end = dd.part_end(p);
    std::fill(y.data() + 3 * size_t(begin), y.data() + 3 * size_t(end), 0.0);
    multiply_add_rows(begin, end, true, true, x, y);
}

template <typename Real>
void PartitionedMatrix<Real>::multiply_add_rows(Index begin, Index end, bool diagonal, bool local, const VecX& x,
                                                VecX& y) const {
    const PartitionedPattern& P = *m_pattern;
    const Index* cols = P.cols().data();
    const Real* values = m_values.data();
    const double* xd = x.data();
    double* yd = y.data();
    for (Index i = begin; i < end; ++i) {
        const double* xi = xd + 3 * size_t(i);
        const Index s0 = P.loc_begin(i), s1 = P.loc_end(i), s2 = P.ext_end(i);
        detail::RowAccumulator<Real> acc;
        if (diagonal) acc.add(values + 9 * size_t(s0), xi);
        if (local) {
            const detail::Broadcast xi_lanes(xi);
            for (Index s = s0 + 1; s < s1; ++s) {  // each upper block also gives its row's lower block, same part
                const size_t j = 3 * size_t(cols[s]);
                acc.add_and_scatter(values + 9 * size_t(s), xd + j, xi_lanes, yd + j);
            }
        }
        for (Index s = s1; s < s2; ++s) acc.add(values + 9 * size_t(s), xd + 3 * size_t(cols[s]));
        double* yi = yd + 3 * size_t(i);
        detail::store3(yi, detail::load3(yi) + acc.result());
    }
}

template <typename Real>
Eigen::MatrixXd PartitionedMatrix<Real>::to_dense() const {
    const PartitionedPattern& P = *m_pattern;
    const Index n = P.num_rows();
    Eigen::MatrixXd dense = Eigen::MatrixXd::Zero(3 * n, 3 * n);
    for (Index i = 0; i < n; ++i) {
        for (Index s = P.loc_begin(i); s < P.loc_end(i); ++s) {
            const Index j = P.cols()[s];
            const Eigen::Matrix3d B = block(s).template cast<double>();
            dense.block<3, 3>(3 * i, 3 * j) = B;
            if (i != j) dense.block<3, 3>(3 * j, 3 * i) = B.transpose();
        }
        for (Index s = P.loc_end(i); s < P.ext_end(i); ++s)
            dense.block<3, 3>(3 * i, 3 * P.cols()[s]) = block(s).template cast<double>();
    }
    return dense;
}

template <typename Real>
void PartitionedMatrix<Real>::set_from_dense_user_order(const Eigen::MatrixXd& dense) {
    const PartitionedPattern& P = *m_pattern;
    const auto& old_of_new = P.decomposition().old_of_new();
    for (Index i = 0; i < P.num_rows(); ++i)
        for (Index s = P.loc_begin(i); s < P.ext_end(i); ++s) {
            const Index j = P.cols()[s];
            Eigen::Map<Block>(m_values.data() + 9 * size_t(s)) =
                dense.block<3, 3>(3 * old_of_new[i], 3 * old_of_new[j]).template cast<Real>();
        }
}

template class PartitionedMatrix<float>;
template class PartitionedMatrix<double>;

}  // namespace muslin
