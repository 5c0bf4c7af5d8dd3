#include "muslin/linalg/amg.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <cmath>
#include <stdexcept>
#include <functional>
#include <string>

#include "muslin/linalg/block_inverse.hpp"
#include "muslin/linalg/block_kernels.hpp"

namespace muslin {

namespace {

/// MUSLIN_AMG_PROFILE=1 prints the setup phases' seconds to stderr (measurements).
struct SetupProfile {
    bool on = std::getenv("MUSLIN_AMG_PROFILE") != nullptr;
    std::chrono::steady_clock::time_point last = std::chrono::steady_clock::now();
    void lap(const char* what) {
        if (!on) return;
        const auto now = std::chrono::steady_clock::now();
        std::fprintf(stderr, "  amg %-22s %.4f s\n", what, std::chrono::duration<double>(now - last).count());
        last = now;
    }
};

/// Relative rank threshold of the per-aggregate QR (|R_kk| against the largest pivot).
constexpr double kRankThreshold = 1e-8;

Mat3 inverse_or_throw(const Mat3& block, Index row, const char* what) {
    Mat3 inv;
    if (!invert_spd_block(block, inv))
        throw NonSpdBlockError(row, std::string("AMG: the 3x3 diagonal block of row ") + std::to_string(row) + " of " +
                                        what + " is not symmetric positive definite");
    return inv;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Level kernels

template <typename Real>
void AmgLevelMatrix<Real>::residual_rows(Index begin, Index end, const VecX& b, const VecX& x, VecX& r) const {
    const Real* v = values.data();
    const double* xd = x.data();
    for (Index i = begin; i < end; ++i) {
        detail::RowAccumulator<Real> acc;
        for (Index s = row_begin[i]; s < row_begin[i + 1]; ++s) acc.add(v + 9 * size_t(s), xd + 3 * size_t(cols[s]));
        detail::store3(r.data() + 3 * size_t(i), detail::load3(b.data() + 3 * size_t(i)) - acc.result());
    }
}

template <typename Real>
Eigen::MatrixXd AmgLevelMatrix<Real>::to_dense() const {
    Eigen::MatrixXd dense = Eigen::MatrixXd::Zero(3 * num_rows, 3 * num_rows);
    for (Index i = 0; i < num_rows; ++i)
        for (Index s = row_begin[i]; s < row_begin[i + 1]; ++s)
            dense.block<3, 3>(3 * i, 3 * cols[s]) =
                Eigen::Map<const Eigen::Matrix<Real, 3, 3, Eigen::RowMajor>>(values.data() + 9 * size_t(s))
                    .template cast<double>();
    return dense;
}

template <typename Real>
Eigen::MatrixXd AmgBlockCsr<Real>::to_dense(Index num_cols) const {
    Eigen::MatrixXd dense = Eigen::MatrixXd::Zero(3 * num_rows(), num_cols);
    for (Index i = 0; i < num_rows(); ++i)
        for (Index s = row_begin[i]; s < row_begin[i + 1]; ++s)
            dense.block<3, 3>(3 * i, 3 * cols[s]) =
                Eigen::Map<const Eigen::Matrix<Real, 3, 3, Eigen::RowMajor>>(values.data() + 9 * size_t(s))
                    .template cast<double>();
    return dense;
}

template <typename Real>
void AmgBlockCsr<Real>::multiply_add_rows(Index begin, Index end, const VecX& x, VecX& y) const {
    const Real* v = values.data();
    const double* xd = x.data();
    for (Index i = begin; i < end; ++i) {
        detail::RowAccumulator<Real> acc;
        for (Index s = row_begin[i]; s < row_begin[i + 1]; ++s) acc.add(v + 9 * size_t(s), xd + 3 * size_t(cols[s]));
        double* yi = y.data() + 3 * size_t(i);
        detail::store3(yi, detail::load3(yi) + acc.result());
    }
}

namespace {

/// Forward block Gauss-Seidel on rows [begin, end) of one part, zero initial guess: d = (D~ + L)^-1 r,
/// L the in-part blocks below the diagonal (the part's rows are contiguous, its columns are in range).
template <typename Real>
void forward_sweep(const AmgLevelMatrix<Real>& A, const std::vector<Mat3>& inverse, Index begin, Index end,
                   const VecX& r, VecX& d) {
    const Real* v = A.values.data();
    for (Index i = begin; i < end; ++i) {
        detail::RowAccumulator<Real> acc;
        for (Index s = A.row_begin[i] + 1; s < A.loc_end[i]; ++s)
            if (A.cols[s] < i) acc.add(v + 9 * size_t(s), d.data() + 3 * size_t(A.cols[s]));
        detail::store3(d.data() + 3 * size_t(i),
                       detail::column_major_product(inverse[i].data(), detail::load3(r.data() + 3 * size_t(i)) - acc.result()));
    }
}

/// r = b - A x right after a zero-guess forward_sweep produced x: there b_i - (L x)_i = D~_i x_i,
/// so r_i = (D~_i - A_ii) x_i - (U x)_i - (A_ext x)_i, which reads only the blocks right of the
/// diagonal (the l1 term D~_i - A_ii is zero on interior rows).
template <typename Real>
void residual_after_forward_sweep(const AmgLevelMatrix<Real>& A, const std::vector<Mat3>& l1_term, Index begin,
                                  Index end, const VecX& x, VecX& r) {
    const Real* v = A.values.data();
    const double* xd = x.data();
    for (Index i = begin; i < end; ++i) {
        detail::RowAccumulator<Real> acc;
        for (Index s = A.row_begin[i] + 1; s < A.loc_end[i]; ++s)
            if (A.cols[s] > i) acc.add(v + 9 * size_t(s), xd + 3 * size_t(A.cols[s]));
        for (Index s = A.loc_end[i]; s < A.row_begin[i + 1]; ++s) acc.add(v + 9 * size_t(s), xd + 3 * size_t(A.cols[s]));
        detail::Triple ri = -1.0 * acc.result();
        if (A.loc_end[i] != A.row_begin[i + 1])
            ri = ri + detail::column_major_product(l1_term[i].data(), detail::load3(xd + 3 * size_t(i)));
        detail::store3(r.data() + 3 * size_t(i), ri);
    }
}

/// ext_i = (A_ext x)_i, the blocks to other parts (zero on interior rows).
template <typename Real>
void external_products(const AmgLevelMatrix<Real>& A, Index begin, Index end, const VecX& x, VecX& ext) {
    const Real* v = A.values.data();
    for (Index i = begin; i < end; ++i) {
        detail::RowAccumulator<Real> acc;
        for (Index s = A.loc_end[i]; s < A.row_begin[i + 1]; ++s) acc.add(v + 9 * size_t(s), x.data() + 3 * size_t(A.cols[s]));
        detail::store3(ext.data() + 3 * size_t(i), acc.result());
    }
}

/// Backward block Gauss-Seidel in place, x += (D~ + U)^-1 (b - A x) with A x's external part `ext`
/// taken before any part changed x: row i reads the rows below it already updated, so the
/// correction and the residual are one pass over the part's blocks.
template <typename Real>
void backward_sweep_in_place(const AmgLevelMatrix<Real>& A, const std::vector<Mat3>& inverse, Index begin, Index end,
                             const VecX& b, const VecX& ext, VecX& x) {
    const Real* v = A.values.data();
    for (Index i = end - 1; i >= begin; --i) {
        detail::RowAccumulator<Real, detail::Walk::backward> acc;
        for (Index s = A.row_begin[i]; s < A.loc_end[i]; ++s) acc.add(v + 9 * size_t(s), x.data() + 3 * size_t(A.cols[s]));
        const detail::Triple rhs =
            detail::load3(b.data() + 3 * size_t(i)) - detail::load3(ext.data() + 3 * size_t(i)) - acc.result();
        double* xi = x.data() + 3 * size_t(i);
        detail::store3(xi, detail::load3(xi) + detail::column_major_product(inverse[i].data(), rhs));
    }
}

/// The node graph of a level for aggregation: nodes of `rows_per_node` consecutive block rows.
template <typename Real>
AmgNodeGraph node_graph(const AmgLevelMatrix<Real>& A, Index rows_per_node) {
    AmgNodeGraph g;
    const Index nodes = A.num_rows / rows_per_node;
    g.begin.assign(1, 0);
    g.diagonal_norm.assign(nodes, 0.0);
    for (Index p = 0; p <= A.num_parts(); ++p) g.part_begin.push_back(A.part_begin[p] / rows_per_node);
    std::vector<std::pair<Index, double>> entries;
    for (Index I = 0; I < nodes; ++I) {
        entries.clear();
        for (Index i = I * rows_per_node; i < (I + 1) * rows_per_node; ++i)
            for (Index s = A.row_begin[i]; s < A.row_begin[i + 1]; ++s) {
                const double f2 = Eigen::Map<const Eigen::Matrix<Real, 9, 1>>(A.values.data() + 9 * size_t(s))
                                      .template cast<double>()
                                      .squaredNorm();
                entries.emplace_back(A.cols[s] / rows_per_node, f2);
            }
        std::sort(entries.begin(), entries.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
        for (size_t k = 0; k < entries.size();) {
            const Index J = entries[k].first;
            double sum = 0.0;
            for (; k < entries.size() && entries[k].first == J; ++k) sum += entries[k].second;
            if (J == I) {
                g.diagonal_norm[I] = std::sqrt(sum);
            } else {
                g.adjacent.push_back(J);
                g.coupling_norm.push_back(std::sqrt(sum));
            }
        }
        g.begin.push_back(static_cast<Index>(g.adjacent.size()));
    }
    return g;
}

/// Which blocks of A smooth the prolongator: the diagonal and the couplings between nodes that pass
/// the aggregation's strength test at `theta` (every block for theta 0).  Fixed at setup, so P's
/// pattern is; the weak ones are the bending stencils' second ring, whose inclusion tripled the
/// blocks of P and doubled those of the first coarse operator.
template <typename Real>
std::vector<char> smoothing_blocks(const AmgLevelMatrix<Real>& A, Index rows_per_node, const AmgNodeGraph& graph,
                                   double theta) {
    std::vector<char> keep(A.cols.size(), 1);
    if (!(theta > 0.0)) return keep;
    for (Index i = 0; i < A.num_rows; ++i) {
        const Index I = i / rows_per_node;
        const auto first = graph.adjacent.begin() + graph.begin[I], last = graph.adjacent.begin() + graph.begin[I + 1];
        for (Index s = A.row_begin[i]; s < A.row_begin[i + 1]; ++s) {
            const Index J = A.cols[s] / rows_per_node;
            if (J == I) continue;
            const auto pos = std::lower_bound(first, last, J);
            const double norm = (pos != last && *pos == J) ? graph.coupling_norm[pos - graph.adjacent.begin()] : 0.0;
            keep[s] = norm >= theta * std::sqrt(graph.diagonal_norm[I] * graph.diagonal_norm[J]);
        }
    }
    return keep;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Setup

namespace {

using Block = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;

template <typename Real>
Block load_block(const std::vector<Real>& values, Index s) {
    return Eigen::Map<const Eigen::Matrix<Real, 3, 3, Eigen::RowMajor>>(values.data() + 9 * size_t(s)).template cast<double>();
}

template <typename Real>
void store_block(std::vector<Real>& values, Index s, const Block& B) {
    Eigen::Map<Eigen::Matrix<Real, 3, 3, Eigen::RowMajor>>(values.data() + 9 * size_t(s)) = B.cast<Real>();
}

/// Sorted union of the columns of `rows` of a block CSR; `seen` (one flag per column, all zero) is
/// left all zero.
template <typename Real>
void union_of_rows(const AmgBlockCsr<Real>& M, const Index* rows, Index count, std::vector<Index>& out,
                   std::vector<char>& seen) {
    out.clear();
    for (Index k = 0; k < count; ++k)
        for (Index s = M.row_begin[rows[k]]; s < M.row_begin[rows[k] + 1]; ++s)
            if (!seen[M.cols[s]]) {
                seen[M.cols[s]] = 1;
                out.push_back(M.cols[s]);
            }
    for (Index c : out) seen[c] = 0;
    std::sort(out.begin(), out.end());
}

/// Position of each column of a block CSR row in a dense marker (reset by the caller).
struct RowMarker {
    std::vector<Index> where;
    explicit RowMarker(Index n) : where(n, -1) {}
    template <typename Real>
    void mark(const AmgBlockCsr<Real>& M, Index row) {
        for (Index s = M.row_begin[row]; s < M.row_begin[row + 1]; ++s) where[M.cols[s]] = s;
    }
    template <typename Real>
    void clear(const AmgBlockCsr<Real>& M, Index row) {
        for (Index s = M.row_begin[row]; s < M.row_begin[row + 1]; ++s) where[M.cols[s]] = -1;
    }
};

/// Runs body(begin_row, end_row) once per part, parts in parallel.  An exception (a non-SPD block)
/// must not leave an OpenMP region: the first one in part order is rethrown afterwards, so the
/// error does not depend on the thread count either.
void for_rows_of_parts(const std::vector<Index>& part_begin, const Parallelism& par,
                       const std::function<void(Index, Index)>& body) {
    const Index num_parts = static_cast<Index>(part_begin.size()) - 1;
    std::vector<std::exception_ptr> errors(num_parts);
    parallel_for(
        num_parts, par,
        [&](Index p0, Index p1) {
            for (Index p = p0; p < p1; ++p) {
                try {
                    body(part_begin[p], part_begin[p + 1]);
                } catch (...) {
                    errors[p] = std::current_exception();
                }
            }
        },
        1);
    for (const auto& e : errors)
        if (e) std::rethrow_exception(e);
}

}  // namespace

template <typename Real>
void AmgPreconditioner<Real>::build_fine_pattern(const PartitionedMatrix<Real>& A) {
    // Level 0 = A^ = S A S + (I - S) in full (both triangles) storage: the couplings of constrained
    // vertices are left out of the pattern, their diagonal blocks are the identity.
    const PartitionedPattern& P = A.pattern();
    const Index n = P.num_rows();
    AmgLevelMatrix<Real>& L = m_levels[0].A;
    L.num_rows = n;
    std::vector<std::vector<std::pair<Index, Index>>> lower(n);  // (column, source slot), transposed
    for (Index i = 0; i < n; ++i)
        for (Index s = P.loc_begin(i) + 1; s < P.loc_end(i); ++s) {
            const Index j = P.cols()[s];
            if (m_free[i] && m_free[j]) lower[j].emplace_back(i, s);
        }
    L.row_begin.assign(1, 0);
    L.loc_end.assign(n, 0);
    L.cols.clear();
    m_fine_source.clear();
    m_fine_transposed.clear();
    std::vector<std::pair<Index, std::pair<Index, char>>> row;
    for (Index i = 0; i < n; ++i) {
        L.cols.push_back(i);
        m_fine_source.push_back(m_free[i] ? P.loc_begin(i) : -1);
        m_fine_transposed.push_back(0);
        row.clear();
        if (m_free[i]) {
            for (const auto& [j, s] : lower[i]) row.push_back({j, {s, 1}});
            for (Index s = P.loc_begin(i) + 1; s < P.loc_end(i); ++s)
                if (m_free[P.cols()[s]]) row.push_back({P.cols()[s], {s, 0}});
        }
        std::sort(row.begin(), row.end());
        for (const auto& e : row) {
            L.cols.push_back(e.first);
            m_fine_source.push_back(e.second.first);
            m_fine_transposed.push_back(e.second.second);
        }
        L.loc_end[i] = static_cast<Index>(L.cols.size());
        if (m_free[i])
            for (Index s = P.loc_end(i); s < P.ext_end(i); ++s)
                if (m_free[P.cols()[s]]) {
                    L.cols.push_back(P.cols()[s]);
                    m_fine_source.push_back(s);
                    m_fine_transposed.push_back(0);
                }
        L.row_begin.push_back(static_cast<Index>(L.cols.size()));
    }
}

template <typename Real>
void AmgPreconditioner<Real>::filter_fine_level(const std::vector<char>& kept) {
    // Level 0 becomes A^F: the diagonal and the kept couplings; each dropped block's source is
    // remembered so that set_fine_values lumps it.  The mask is symmetric, so the pattern stays so.
    AmgLevelMatrix<Real>& L = m_levels[0].A;
    AmgLevelMatrix<Real> filtered;
    filtered.num_rows = L.num_rows;
    filtered.part_begin = L.part_begin;
    filtered.row_begin.assign(1, 0);
    filtered.loc_end.assign(L.num_rows, 0);
    std::vector<Index> source;
    std::vector<char> transposed;
    m_lumped_begin.assign(1, 0);
    m_lumped_source.clear();
    for (Index i = 0; i < L.num_rows; ++i) {
        for (Index s = L.row_begin[i]; s < L.row_begin[i + 1]; ++s) {
            if (s == L.loc_end[i]) filtered.loc_end[i] = static_cast<Index>(filtered.cols.size());
            if (kept[s]) {
                filtered.cols.push_back(L.cols[s]);
                source.push_back(m_fine_source[s]);
                transposed.push_back(m_fine_transposed[s]);
            } else {
                m_lumped_source.push_back(m_fine_source[s]);  // |B^T|'s bound equals |B|'s
            }
        }
        if (L.loc_end[i] == L.row_begin[i + 1]) filtered.loc_end[i] = static_cast<Index>(filtered.cols.size());
        filtered.row_begin.push_back(static_cast<Index>(filtered.cols.size()));
        m_lumped_begin.push_back(static_cast<Index>(m_lumped_source.size()));
    }
    L = std::move(filtered);
    m_fine_source = std::move(source);
    m_fine_transposed = std::move(transposed);
}

template <typename Real>
void AmgPreconditioner<Real>::set_fine_values(const PartitionedMatrix<Real>& A) {
    AmgLevelMatrix<Real>& L = m_levels[0].A;
    L.values.assign(9 * L.cols.size(), Real(0));
    for (size_t s = 0; s < L.cols.size(); ++s) {
        Real* dst = L.values.data() + 9 * s;
        const Index src = m_fine_source[s];
        if (src < 0) {
            dst[0] = dst[4] = dst[8] = Real(1);
            continue;
        }
        const Real* B = A.data() + 9 * size_t(src);
        if (m_fine_transposed[s]) {
            for (int a = 0; a < 3; ++a)
                for (int c = 0; c < 3; ++c) dst[3 * a + c] = B[3 * c + a];
        } else {
            std::copy(B, B + 9, dst);
        }
    }
    // A^F's diagonal gains c_ij I per dropped coupling, c_ij = (||A_ij||_1 ||A_ij||_inf)^(1/2) >=
    // sigma_max(A_ij).  [[c I, -B], [-B^T, c I]] is PSD for c >= sigma_max(B), so A^F - A^ is a sum
    // of PSD pairs and A^F >= A^ > 0.  The bound is exact for the bending stencils' blocks, multiples
    // of the identity; the Frobenius norm (sqrt(3) too large on them) cost the ribbon 10% more iterations.
    if (m_lumped_begin.empty()) return;
    for (Index i = 0; i < L.num_rows; ++i) {
        double lump = 0.0;
        for (Index k = m_lumped_begin[i]; k < m_lumped_begin[i + 1]; ++k) {
            const auto B = Eigen::Map<const Eigen::Matrix<Real, 3, 3>>(A.data() + 9 * size_t(m_lumped_source[k]))
                               .template cast<double>()
                               .cwiseAbs()
                               .eval();
            lump += std::sqrt(B.colwise().sum().maxCoeff() * B.rowwise().sum().maxCoeff());
        }
        Real* diagonal = L.values.data() + 9 * size_t(L.row_begin[i]);
        for (int d = 0; d < 3; ++d) diagonal[4 * d] += static_cast<Real>(lump);
    }
}

template <typename Real>
void AmgPreconditioner<Real>::build_tentative(int l, const MatX3* positions) {
    Level& L = m_levels[l];
    const AmgAggregation& agg = L.aggregation;
    const Index m = agg.num_aggregates();
    const Index rpn = L.rows_per_node;
    const Index nodes = L.A.num_rows / rpn;
    const Index node_dofs = 3 * rpn;
    std::vector<std::vector<Index>> members(m);
    for (Index i = 0; i < nodes; ++i)
        if (agg.aggregate_of_node[i] >= 0) members[agg.aggregate_of_node[i]].push_back(i);
    if (positions) {  // fine level: rigid modes about each aggregate's centroid, scaled by its radius
        L.B = Eigen::MatrixXd::Zero(3 * L.A.num_rows, 6);
        for (Index a = 0; a < m; ++a) {
            Vec3 c = Vec3::Zero();
            for (Index i : members[a]) c += positions->row(i).transpose();
            c /= double(members[a].size());
            double radius = 0.0;
            for (Index i : members[a]) radius = std::max(radius, (positions->row(i).transpose() - c).norm());
            const double scale = radius > 0.0 ? 1.0 / radius : 1.0;
            for (Index i : members[a]) {
                const Vec3 d = scale * (positions->row(i).transpose() - c);
                Eigen::Matrix<double, 3, 6> rows;
                rows << 1, 0, 0, 0, d.z(), -d.y(),  //
                    0, 1, 0, -d.z(), 0, d.x(),      //
                    0, 0, 1, d.y(), -d.x(), 0;
                if (!m_settings.rotations) rows.rightCols<3>().setZero();
                L.B.middleRows(3 * i, 3) = rows;
            }
        }
    }
    Eigen::MatrixXd B_next = Eigen::MatrixXd::Zero(6 * m, 6);
    L.coarse_dof_active.assign(6 * size_t(m), 0);
    // T: block row r of node i (aggregate a) has the blocks of coarse rows 2a and 2a + 1.
    Eigen::MatrixXd T_rows = Eigen::MatrixXd::Zero(3 * L.A.num_rows, 6);
    for (Index a = 0; a < m; ++a) {
        const Index k = static_cast<Index>(members[a].size());
        Eigen::MatrixXd local(node_dofs * k, 6);
        for (Index q = 0; q < k; ++q)
            local.middleRows(node_dofs * q, node_dofs) = L.B.middleRows(node_dofs * members[a][q], node_dofs);
        Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(local);
        qr.setThreshold(kRankThreshold);
        const Index rank = static_cast<Index>(qr.rank());
        const Eigen::MatrixXd Q = qr.householderQ() * Eigen::MatrixXd::Identity(local.rows(), rank);
        const Eigen::MatrixXd R = qr.matrixR().topRows(rank).template triangularView<Eigen::Upper>();
        B_next.middleRows(6 * a, rank) = R * qr.colsPermutation().transpose();
        for (Index c = 0; c < rank; ++c) L.coarse_dof_active[6 * a + c] = 1;
        for (Index q = 0; q < k; ++q)
            T_rows.block(node_dofs * members[a][q], 0, node_dofs, rank) = Q.middleRows(node_dofs * q, node_dofs);
    }
    L.T = AmgBlockCsr<double>();
    L.T.row_begin.assign(1, 0);
    for (Index i = 0; i < L.A.num_rows; ++i) {
        const Index a = agg.aggregate_of_node[i / rpn];
        if (a >= 0)
            for (Index h = 0; h < 2; ++h) {
                L.T.cols.push_back(2 * a + h);
                Block blk = T_rows.block<3, 3>(3 * i, 3 * h);
                L.T.values.insert(L.T.values.end(), blk.data(), blk.data() + 9);
            }
        L.T.row_begin.push_back(static_cast<Index>(L.T.cols.size()));
    }
    Level next;
    next.rows_per_node = 2;
    next.B = std::move(B_next);
    next.A.part_begin.resize(agg.part_begin.size());
    for (size_t p = 0; p < agg.part_begin.size(); ++p) next.A.part_begin[p] = 2 * agg.part_begin[p];
    next.A.num_rows = 2 * m;
    m_levels.push_back(std::move(next));
}

template <typename Real>
void AmgPreconditioner<Real>::build_coarse_patterns(int l) {
    // Symbolic products: P = pattern(T) + pattern(A^ T), A^ P, R = P^T, A_c = R (A^ P).
    Level& L = m_levels[l];
    Level& C = m_levels[l + 1];
    const AmgLevelMatrix<Real>& A = L.A;
    const Index n = A.num_rows, nc = C.A.num_rows;
    std::vector<char> seen(nc, 0);
    auto build = [&](AmgBlockCsr<double>& out, auto&& row_cols) {
        out = AmgBlockCsr<double>();
        out.row_begin.assign(1, 0);
        std::vector<Index> cols;
        for (Index i = 0; i < n; ++i) {
            row_cols(i, cols);
            out.cols.insert(out.cols.end(), cols.begin(), cols.end());
            out.row_begin.push_back(static_cast<Index>(out.cols.size()));
        }
        out.values.assign(9 * out.cols.size(), 0.0);
    };
    // The smoothing blocks of a row include its diagonal, so pattern(T) is inside pattern(A^ T).
    std::vector<Index> smoothing_cols;
    build(L.P, [&](Index i, std::vector<Index>& cols) {
        smoothing_cols.clear();
        for (Index s = A.row_begin[i]; s < A.row_begin[i + 1]; ++s)
            if (L.smoothing_block[s]) smoothing_cols.push_back(A.cols[s]);
        union_of_rows(L.T, smoothing_cols.data(), static_cast<Index>(smoothing_cols.size()), cols, seen);
    });
    build(L.AP, [&](Index i, std::vector<Index>& cols) {
        union_of_rows(L.P, A.cols.data() + A.row_begin[i], A.row_begin[i + 1] - A.row_begin[i], cols, seen);
    });
    // R = P^T, rows in fine order within each coarse row.
    AmgBlockCsr<Real>& R = L.R_blocks;
    R = AmgBlockCsr<Real>();
    R.row_begin.assign(nc + 1, 0);
    for (Index c : L.P.cols) ++R.row_begin[c + 1];
    for (Index c = 0; c < nc; ++c) R.row_begin[c + 1] += R.row_begin[c];
    R.cols.assign(L.P.cols.size(), 0);
    R.values.assign(9 * L.P.cols.size(), Real(0));
    L.r_slot_of_p.assign(L.P.cols.size(), 0);
    std::vector<Index> fill(R.row_begin.begin(), R.row_begin.end() - 1);
    for (Index i = 0; i < n; ++i)
        for (Index s = L.P.row_begin[i]; s < L.P.row_begin[i + 1]; ++s) {
            const Index t = fill[L.P.cols[s]]++;
            R.cols[t] = i;
            L.r_slot_of_p[s] = t;
        }
    L.P_blocks = AmgBlockCsr<Real>();
    L.P_blocks.row_begin = L.P.row_begin;
    L.P_blocks.cols = L.P.cols;
    L.P_blocks.values.assign(9 * L.P.cols.size(), Real(0));
    // A_c: diagonal first, then in-part columns, then other parts' columns.
    AmgLevelMatrix<Real>& Ac = C.A;
    std::vector<Index> part_of(nc);
    for (Index p = 0; p < Ac.num_parts(); ++p)
        for (Index i = Ac.part_begin[p]; i < Ac.part_begin[p + 1]; ++i) part_of[i] = p;
    Ac.row_begin.assign(1, 0);
    Ac.loc_end.assign(nc, 0);
    Ac.cols.clear();
    std::vector<Index> cols, local, external;
    for (Index I = 0; I < nc; ++I) {
        union_of_rows(L.AP, R.cols.data() + R.row_begin[I], R.row_begin[I + 1] - R.row_begin[I], cols, seen);
        local.assign(1, I);
        external.clear();
        for (Index J : cols)
            if (J != I) (part_of[J] == part_of[I] ? local : external).push_back(J);
        Ac.cols.insert(Ac.cols.end(), local.begin(), local.end());
        Ac.loc_end[I] = static_cast<Index>(Ac.cols.size());
        Ac.cols.insert(Ac.cols.end(), external.begin(), external.end());
        Ac.row_begin.push_back(static_cast<Index>(Ac.cols.size()));
    }
    Ac.values.assign(9 * Ac.cols.size(), Real(0));
    // Transpose slots (the pattern is symmetric: A^ is, and A_c = P^T A^ P).
    auto find = [&](Index I, Index J) {
        if (I == J) return Ac.row_begin[I];
        for (auto [b, e] : {std::pair{Ac.row_begin[I] + 1, Ac.loc_end[I]}, std::pair{Ac.loc_end[I], Ac.row_begin[I + 1]}}) {
            const auto f = Ac.cols.begin() + b, last = Ac.cols.begin() + e;
            const auto pos = std::lower_bound(f, last, J);
            if (pos != last && *pos == J) return static_cast<Index>(pos - Ac.cols.begin());
        }
        throw std::logic_error("AMG: coarse pattern is not symmetric");
    };
    C.transpose_slot.assign(Ac.cols.size(), 0);
    for (Index I = 0; I < nc; ++I)
        for (Index s = Ac.row_begin[I]; s < Ac.row_begin[I + 1]; ++s) C.transpose_slot[s] = find(Ac.cols[s], I);
}

template <typename Real>
void AmgPreconditioner<Real>::coarsen_values(int l, const Parallelism& par, bool estimate_rho) {
    SetupProfile prof;
    Level& L = m_levels[l];
    Level& C = m_levels[l + 1];
    const AmgLevelMatrix<Real>& A = L.A;
    const Index n = A.num_rows, nc = C.A.num_rows;
    std::vector<Mat3> Dinv(n);
    for_rows_of_parts(A.part_begin, par, [&](Index b, Index e) {
        for (Index i = b; i < e; ++i) Dinv[i] = inverse_or_throw(load_block(A.values, A.row_begin[i]), i, "an AMG level");
    });
    // rho(D^-1 A^) by power iterations from a fixed start (serial sums: deterministic);
    // the Rayleigh quotient v^T A v / v^T D v, which D^-1 A's eigenvalues make a lower bound.
    VecX v(3 * n), w(3 * n), zero = VecX::Zero(3 * n);
    for (Index k = 0; k < v.size(); ++k) v[k] = 1.0 + 0.5 * std::sin(0.7 * double(k) + 0.3);
    double rho = L.rho;
    for (int it = 0; estimate_rho && it < std::max(1, m_settings.power_iterations); ++it) {
        for_rows_of_parts(A.part_begin, par, [&](Index b, Index e) { A.residual_rows(b, e, zero, v, w); });  // w = -A v
        double vAv = 0.0, vDv = 0.0;
        for (Index i = 0; i < n; ++i) {
            const Vec3 vi = v.segment<3>(3 * i);
            vAv -= vi.dot(w.segment<3>(3 * i));
            vDv += vi.dot(load_block(A.values, A.row_begin[i]) * vi);
        }
        if (vDv > 0.0) rho = vAv / vDv;
        for (Index i = 0; i < n; ++i) w.segment<3>(3 * i) = -(Dinv[i] * w.segment<3>(3 * i));
        const double norm = w.norm();
        if (!(norm > 0.0)) break;
        v = w / norm;
    }
    L.omega = m_settings.prolongator_weight / rho;
    L.rho = rho;
    L.diagonal_inverse = Dinv;
    prof.lap("power iterations");
    // P = T - omega D^-1 (A^ T), then A^ P, row by row.
    for_rows_of_parts(A.part_begin, par, [&](Index b, Index e) {
        RowMarker mark(nc);
        std::vector<Block> acc;
        for (Index i = b; i < e; ++i) {
            mark.mark(L.P, i);
            const Index p0 = L.P.row_begin[i];
            acc.assign(L.P.row_begin[i + 1] - p0, Block::Zero());
            // The weak couplings are lumped onto the diagonal (Vanek, Mandel, Brezina 1996's filtered
            // matrix): the filtered rows still map the near-nullspace as A^'s rows do to first order.
            Block lumped = Block::Zero();
            for (Index s = A.row_begin[i]; s < A.row_begin[i + 1]; ++s)
                if (!L.smoothing_block[s]) lumped += load_block(A.values, s);
            for (Index s = A.row_begin[i]; s < A.row_begin[i + 1]; ++s) {
                if (!L.smoothing_block[s]) continue;
                const Index j = A.cols[s];
                const Block Aij = j == i ? Block(load_block(A.values, s) + lumped) : load_block(A.values, s);
                for (Index t = L.T.row_begin[j]; t < L.T.row_begin[j + 1]; ++t)
                    acc[mark.where[L.T.cols[t]] - p0] += Aij * load_block(L.T.values, t);
            }
            for (Index s = p0; s < L.P.row_begin[i + 1]; ++s) store_block(L.P.values, s, -L.omega * Dinv[i] * acc[s - p0]);
            for (Index t = L.T.row_begin[i]; t < L.T.row_begin[i + 1]; ++t) {
                const Index s = mark.where[L.T.cols[t]];
                store_block(L.P.values, s, load_block(L.P.values, s) + load_block(L.T.values, t));
            }
            mark.clear(L.P, i);
        }
    });
    prof.lap("smoothed P");
    for_rows_of_parts(A.part_begin, par, [&](Index b, Index e) {
        RowMarker mark(nc);
        std::vector<Block> acc;
        for (Index i = b; i < e; ++i) {
            mark.mark(L.AP, i);
            const Index p0 = L.AP.row_begin[i];
            acc.assign(L.AP.row_begin[i + 1] - p0, Block::Zero());
            for (Index s = A.row_begin[i]; s < A.row_begin[i + 1]; ++s) {
                const Block Aij = load_block(A.values, s);
                const Index j = A.cols[s];
                for (Index t = L.P.row_begin[j]; t < L.P.row_begin[j + 1]; ++t)
                    acc[mark.where[L.P.cols[t]] - p0] += Aij * load_block(L.P.values, t);
            }
            for (Index s = p0; s < L.AP.row_begin[i + 1]; ++s) store_block(L.AP.values, s, acc[s - p0]);
            mark.clear(L.AP, i);
            for (Index s = L.P.row_begin[i]; s < L.P.row_begin[i + 1]; ++s) {
                store_block(L.P_blocks.values, s, load_block(L.P.values, s));
                store_block(L.R_blocks.values, L.r_slot_of_p[s], load_block(L.P.values, s).transpose());
            }
        }
    });
    prof.lap("A P");
    // A_c = P^T (A^ P), coarse row by coarse row (R's rows list the fine rows in ascending order).
    AmgLevelMatrix<Real>& Ac = C.A;
    std::vector<Block> coarse(Ac.cols.size());
    for_rows_of_parts(Ac.part_begin, par, [&](Index b, Index e) {
        std::vector<Index> where(nc, -1);
        for (Index I = b; I < e; ++I) {
            for (Index s = Ac.row_begin[I]; s < Ac.row_begin[I + 1]; ++s) where[Ac.cols[s]] = s, coarse[s].setZero();
            for (Index r = L.R_blocks.row_begin[I]; r < L.R_blocks.row_begin[I + 1]; ++r) {
                const Index i = L.R_blocks.cols[r];
                // P_iI^T from the double P (not the Real copy in R)
                Block PiI_T;
                for (Index s = L.P.row_begin[i]; s < L.P.row_begin[i + 1]; ++s)
                    if (L.P.cols[s] == I) PiI_T = load_block(L.P.values, s).transpose();
                // Only the upper triangle (J >= I): the lower is its transpose (below).
                for (Index t = L.AP.row_begin[i]; t < L.AP.row_begin[i + 1]; ++t)
                    if (L.AP.cols[t] >= I) coarse[where[L.AP.cols[t]]] += PiI_T * load_block(L.AP.values, t);
            }
            for (Index s = Ac.row_begin[I]; s < Ac.row_begin[I + 1]; ++s) where[Ac.cols[s]] = -1;
        }
    });
    prof.lap("P^T (A P)");
    // The lower triangle as the upper's transpose (exactly symmetric), the identity on dofs without
    // a column (rank-deficient aggregates), then storage.
    for_rows_of_parts(Ac.part_begin, par, [&](Index b, Index e) {
        for (Index I = b; I < e; ++I)
            for (Index s = Ac.row_begin[I]; s < Ac.row_begin[I + 1]; ++s) {
                const Index J = Ac.cols[s];
                Block sym = J > I ? coarse[s] : J < I ? Block(coarse[C.transpose_slot[s]].transpose())
                                                      : Block(0.5 * (coarse[s] + coarse[s].transpose()));
                if (s == Ac.row_begin[I])
                    for (int c = 0; c < 3; ++c)
                        if (!L.coarse_dof_active[3 * size_t(I) + c]) sym(c, c) = 1.0;
                store_block(Ac.values, s, sym);
            }
    });
    prof.lap("symmetrize, store");
}

template <typename Real>
void AmgPreconditioner<Real>::finish_setup(const Parallelism& par) {
    for (size_t l = 0; l < m_levels.size(); ++l) {
        Level& L = m_levels[l];
        const Index n3 = 3 * L.A.num_rows;
        L.x.setZero(n3), L.b.setZero(n3), L.r.setZero(n3), L.d.setZero(n3);
        if (m_settings.cycle_index > 1) L.saved_x.setZero(n3), L.saved_b.setZero(n3);
        if (l + 1 == m_levels.size()) {
            // The Galerkin product of an SPD matrix is SPD, but stored in float32 a badly conditioned
            // one (sub-millimetre edges, where bending's 1/h^4 dwarfs the mass) can round to
            // indefinite: a diagonal shift, grown until the Cholesky succeeds, keeps the coarse solve
            // SPD (a larger coarse operator is still a valid, if weaker, correction).
            Eigen::MatrixXd coarse = L.A.to_dense();
            m_coarse_solver.compute(coarse);
            const double scale = coarse.diagonal().cwiseAbs().maxCoeff();
            for (double shift = 1e-12; m_coarse_solver.info() != Eigen::Success && shift <= 1e-4; shift *= 10.0)
                m_coarse_solver.compute(coarse + (shift * scale) * Eigen::MatrixXd::Identity(coarse.rows(), coarse.cols()));
            if (m_coarse_solver.info() != Eigen::Success)
                throw std::domain_error("AMG: the coarsest operator is not positive definite even with a diagonal shift "
                                        "(a very badly conditioned system: check the mesh scale and material, or use "
                                        "preconditioner='ssor')");
            continue;
        }
        // Block l1 Gauss-Seidel: D~_i = A_ii + 1/2 sum_j |A_ij| over the blocks to other parts, with
        // |B| = (B B^T)^(1/2).  The blocks [[|A_ij|, -A_ij], [-A_ji, |A_ji|]] are PSD (polar
        // decomposition), so M + M^T - A = D + sum |A_ext| - A_ext >= D > 0: the smoother converges and
        // the V-cycle is SPD.  (A scalar l1 term, sum ||A_ij||_F I, is also safe but damps the
        // interface rows so much that a 21x21 sheet in 4 parts went from cond 2.6 to 171.)
        set_smoother(static_cast<int>(l), par);
    }
}

template <typename Real>
void AmgPreconditioner<Real>::set_smoother(int l, const Parallelism& par) {
    Level& L = m_levels[l];
    L.smoother_inverse.resize(L.A.num_rows);
    L.l1_term.resize(L.A.num_rows);
    for_rows_of_parts(L.A.part_begin, par, [&](Index b, Index e) {
        for (Index i = b; i < e; ++i) {
            Mat3 d = load_block(L.A.values, L.A.row_begin[i]);
            for (Index s = L.A.loc_end[i]; s < L.A.row_begin[i + 1]; ++s) {
                const Mat3 B = load_block(L.A.values, s);
                // The closed form (a tenth of the iterative solver's time, 2% of a collision scene's
                // step); its error, rounding against the largest eigenvalue, is far below float storage.
                Eigen::SelfAdjointEigenSolver<Mat3> eig;
                eig.computeDirect(B * B.transpose());
                const Vec3 root = eig.eigenvalues().cwiseMax(0.0).cwiseSqrt();
                d += 0.5 * eig.eigenvectors() * root.asDiagonal() * eig.eigenvectors().transpose();
            }
            L.l1_term[i] = d - load_block(L.A.values, L.A.row_begin[i]);
            L.smoother_inverse[i] = inverse_or_throw(d, i, l == 0 ? "the filtered matrix" : "an AMG coarse level");
        }
    });
}

template <typename Real>
AmgPreconditioner<Real>::AmgPreconditioner(const PartitionedMatrix<Real>& A, const std::vector<char>& free_mask,
                                           const MatX3& positions, const AmgSettings& settings, const Parallelism& par,
                                           const std::vector<char>* filterable)
    : m_settings(settings), m_pattern(A.pattern_ptr()), m_free(free_mask) {
    if (filterable && static_cast<Index>(filterable->size()) != A.pattern().num_blocks())
        throw std::invalid_argument("AmgPreconditioner: filterable needs one flag per block of the matrix");
    const Index n = A.num_rows();
    if (Index(free_mask.size()) != n || positions.rows() != n)
        throw std::invalid_argument("AmgPreconditioner: free_mask and positions need one entry per vertex");
    const DomainDecomposition& dd = A.pattern().decomposition();
    m_num_parts = dd.num_parts();
    m_levels.reserve(size_t(std::max(1, m_settings.max_levels)) + 1);
    m_levels.emplace_back();
    m_levels[0].rows_per_node = 1;
    for (Index p = 0; p <= m_num_parts; ++p) m_levels[0].A.part_begin.push_back(p < m_num_parts ? dd.part_begin(p) : n);
    SetupProfile prof;
    build_fine_pattern(A);
    set_fine_values(A);
    prof.lap("fine pattern, values");
    for (int l = 0;; ++l) {
        Level& L = m_levels[l];
        if (3 * L.A.num_rows <= m_settings.coarse_dofs || l + 1 >= m_settings.max_levels) break;
        std::vector<char> active(L.A.num_rows / L.rows_per_node, 1);
        if (l == 0) active = m_free;
        const AmgNodeGraph graph = node_graph(L.A, L.rows_per_node);
        prof.lap("node graph");
        AmgAggregation agg = aggregate_nodes(graph, active, m_settings.strength_threshold);
        prof.lap("aggregation");
        const Index m = agg.num_aggregates();
        if (m == 0 || 6 * m > 0.8 * 3 * L.A.num_rows) break;  // no coarsening left: this is the coarsest level
        L.aggregation = std::move(agg);
        if (l == 0 && m_settings.filtered_operator && m_settings.smoother == AmgSmoother::gauss_seidel) {
            // Its own threshold, far below the aggregation's: each lump adds a membrane-like stiffness
            // to smooth bending modes that grows as 1/h^2 (docs/benchmarks.md, "AMG iterations under
            // refinement"); a negative filter_threshold falls back to the strength threshold.
            const double filter = m_settings.filter_threshold >= 0.0 ? m_settings.filter_threshold
                                                                      : m_settings.strength_threshold;
            std::vector<char> kept = smoothing_blocks(L.A, L.rows_per_node, graph, filter);
            if (filterable)
                for (size_t s = 0; s < kept.size(); ++s)
                    if (m_fine_source[s] >= 0 && !(*filterable)[m_fine_source[s]]) kept[s] = 1;
            filter_fine_level(kept);
            set_fine_values(A);
            L.smoothing_block = smoothing_blocks(L.A, L.rows_per_node, node_graph(L.A, L.rows_per_node),
                                                 m_settings.filtered_smoothing ? m_settings.strength_threshold : 0.0);
        } else {
            L.smoothing_block = smoothing_blocks(L.A, L.rows_per_node, graph,
                                                 m_settings.filtered_smoothing ? m_settings.strength_threshold : 0.0);
        }
        build_tentative(l, l == 0 ? &positions : nullptr);
        prof.lap("tentative (QR)");
        build_coarse_patterns(l);
        prof.lap("symbolic patterns");
        coarsen_values(l, par, true);
        prof.last = std::chrono::steady_clock::now();
    }
    finish_setup(par);
    prof.lap("smoothers, coarse LLT");
}

template <typename Real>
void AmgPreconditioner<Real>::refresh_fine_values(const PartitionedMatrix<Real>& A, const Parallelism& par) {
    if (num_levels() == 1) return refresh_values(A, par);  // the fine level is the direct solve
    set_fine_values(A);
    set_smoother(0, par);
    if (m_settings.smoother == AmgSmoother::chebyshev) {
        Level& L = m_levels[0];
        for_rows_of_parts(L.A.part_begin, par, [&](Index b, Index e) {
            for (Index i = b; i < e; ++i)
                L.diagonal_inverse[i] = inverse_or_throw(load_block(L.A.values, L.A.row_begin[i]), i, "the filtered matrix");
        });
    }
}

template <typename Real>
void AmgPreconditioner<Real>::refresh_values(const PartitionedMatrix<Real>& A, const Parallelism& par,
                                             bool reuse_spectral_radius) {
    // The same pattern object, or an equal pattern (a copy built for the same mesh and decomposition).
    const PartitionedPattern& P = A.pattern();
    const PartitionedPattern& Q = *m_pattern;
    const bool same = A.pattern_ptr() == m_pattern ||
                      (P.num_rows() == Q.num_rows() && P.num_parts() == Q.num_parts() && P.cols() == Q.cols() &&
                       P.decomposition().old_of_new() == Q.decomposition().old_of_new() && [&] {
                           for (Index i = 0; i < P.num_rows(); ++i)
                               if (P.loc_begin(i) != Q.loc_begin(i) || P.loc_end(i) != Q.loc_end(i)) return false;
                           return true;
                       }());
    if (!same) throw std::invalid_argument("AMG refresh: the matrix has another pattern than at setup");
    SetupProfile prof;
    set_fine_values(A);
    prof.lap("fine level values");
    for (int l = 0; l + 1 < num_levels(); ++l) coarsen_values(l, par, !reuse_spectral_radius);
    prof.last = std::chrono::steady_clock::now();
    finish_setup(par);
    prof.lap("smoothers, coarse LLT");
}

// ---------------------------------------------------------------------------------------------
// V-cycle

template <typename Real>
void AmgPreconditioner<Real>::vcycle(const Team& team, int l) const {
    const Level& L = m_levels[l];
    if (l + 1 == num_levels()) {
        team.barrier();
        if (team.thread() == 0) L.x = m_coarse_solver.solve(L.b);
        team.barrier();
        return;
    }
    const auto [part_first, part_last] = team.share(m_num_parts);
    auto for_parts = [&](const AmgLevelMatrix<Real>& A, auto&& body) {
        for (Index p = part_first; p < part_last; ++p) body(A.part_begin[p], A.part_begin[p + 1]);
    };
    auto add_correction = [&](Index begin, Index end) {
        L.x.segment(3 * begin, 3 * (end - begin)) += L.d.segment(3 * begin, 3 * (end - begin));
    };
    const bool cheb = m_settings.smoother == AmgSmoother::chebyshev;
    if (cheb)
        for (int s = 0; s < m_settings.sweeps; ++s) {
            if (s > 0) team.barrier();  // x complete
            chebyshev(team, L, s == 0);
        }
    // Pre-smoothing: forward sweeps, x = 0 initially.
    for (int s = 0; s < (cheb ? 0 : m_settings.sweeps); ++s) {
        if (s == 0) {
            for_parts(L.A, [&](Index b, Index e) { forward_sweep(L.A, L.smoother_inverse, b, e, L.b, L.x); });
            continue;
        }
        team.barrier();
        for_parts(L.A, [&](Index b, Index e) {
            L.A.residual_rows(b, e, L.b, L.x, L.r);
            forward_sweep(L.A, L.smoother_inverse, b, e, L.r, L.d);
        });
        team.barrier();  // every residual read x before it changes
        for_parts(L.A, add_correction);
    }
    team.barrier();
    if (!cheb && m_settings.sweeps == 1)
        for_parts(L.A, [&](Index b, Index e) { residual_after_forward_sweep(L.A, L.l1_term, b, e, L.x, L.r); });
    else
        for_parts(L.A, [&](Index b, Index e) { L.A.residual_rows(b, e, L.b, L.x, L.r); });
    team.barrier();
    const Level& C = m_levels[l + 1];
    for_parts(C.A, [&](Index b, Index e) {
        C.b.segment(3 * b, 3 * (e - b)).setZero();
        L.R_blocks.multiply_add_rows(b, e, L.r, C.b);
    });
    vcycle(team, l + 1);
    // W-cycle: iterate the coarse cycle, x_c += B_c (b_c - A_c x_c); with B_c symmetric, the
    // correction 2 B_c - B_c A_c B_c is too.  Not below the direct solve (exact already).
    for (int g = 1; g < m_settings.cycle_index && l + 2 < num_levels(); ++g) {
        team.barrier();  // x_c complete
        for_parts(C.A, [&](Index b, Index e) { C.A.residual_rows(b, e, C.b, C.x, C.r); });
        for_parts(C.A, [&](Index b, Index e) {
            const Index o = 3 * b, len = 3 * (e - b);
            C.saved_x.segment(o, len) = C.x.segment(o, len);
            C.saved_b.segment(o, len) = C.b.segment(o, len);
            C.b.segment(o, len) = C.r.segment(o, len);
        });
        team.barrier();  // every residual read x_c before the cycle rewrites it
        vcycle(team, l + 1);
        team.barrier();  // the cycle's last writes (a direct solve on thread 0) are complete
        for_parts(C.A, [&](Index b, Index e) {
            const Index o = 3 * b, len = 3 * (e - b);
            C.x.segment(o, len) += C.saved_x.segment(o, len);
            C.b.segment(o, len) = C.saved_b.segment(o, len);
        });
    }
    team.barrier();
    for_parts(L.A, [&](Index b, Index e) { L.P_blocks.multiply_add_rows(b, e, C.x, L.x); });
    if (cheb)
        for (int s = 0; s < m_settings.sweeps; ++s) {
            team.barrier();  // x complete
            chebyshev(team, L, false);
        }
    // Post-smoothing: backward sweeps (the adjoint of the pre-smoother), in place.
    for (int s = 0; s < (cheb ? 0 : m_settings.sweeps); ++s) {
        team.barrier();  // x complete
        for_parts(L.A, [&](Index b, Index e) { external_products(L.A, b, e, L.x, L.r); });
        team.barrier();  // every part read the others' x before any changes it
        for_parts(L.A, [&](Index b, Index e) { backward_sweep_in_place(L.A, L.smoother_inverse, b, e, L.b, L.r, L.x); });
    }
}

template <typename Real>
void AmgPreconditioner<Real>::chebyshev(const Team& team, const Level& L, bool zero_initial) const {
    // x += p(D^-1 A) D^-1 (b - A x), the Chebyshev iteration on [lo, hi] (Saad, Iterative Methods,
    // alg. 12.1 with the block Jacobi preconditioner).  Needs x complete on entry (unless zero).
    const double hi = 1.1 * L.rho, lo = hi / 30.0;
    const double theta = 0.5 * (hi + lo), delta = 0.5 * (hi - lo), sigma = theta / delta;
    const auto [part_first, part_last] = team.share(m_num_parts);
    auto for_parts = [&](auto&& body) {
        for (Index p = part_first; p < part_last; ++p) body(L.A.part_begin[p], L.A.part_begin[p + 1]);
    };
    for_parts([&](Index b, Index e) {
        if (zero_initial) {
            L.r.segment(3 * b, 3 * (e - b)) = L.b.segment(3 * b, 3 * (e - b));
            L.x.segment(3 * b, 3 * (e - b)).setZero();
        } else {
            L.A.residual_rows(b, e, L.b, L.x, L.r);
        }
    });
    if (!zero_initial) team.barrier();  // every residual read x before it changes
    for_parts([&](Index b, Index e) {
        for (Index i = b; i < e; ++i) {
            L.d.segment(3 * i, 3) = (1.0 / theta) * (L.diagonal_inverse[i] * L.r.segment(3 * i, 3));
            L.x.segment(3 * i, 3) += L.d.segment(3 * i, 3);
        }
    });
    double rho_old = 1.0 / sigma;
    for (int k = 1; k < m_settings.chebyshev_degree; ++k) {
        team.barrier();  // d complete
        for_parts([&](Index b, Index e) { L.A.residual_rows(b, e, L.r, L.d, L.r); });  // r -= A d
        team.barrier();  // every product read d before it changes
        const double rho_new = 1.0 / (2.0 * sigma - rho_old);
        for_parts([&](Index b, Index e) {
            for (Index i = b; i < e; ++i) {
                L.d.segment(3 * i, 3) = rho_new * rho_old * L.d.segment(3 * i, 3) +
                                        (2.0 * rho_new / delta) * (L.diagonal_inverse[i] * L.r.segment(3 * i, 3));
                L.x.segment(3 * i, 3) += L.d.segment(3 * i, 3);
            }
        });
        rho_old = rho_new;
    }
}

template <typename Real>
void AmgPreconditioner<Real>::apply(const Team& team, const VecX& r, VecX& z) const {
    const Level& F = m_levels[0];
    const auto [part_first, part_last] = team.share(m_num_parts);
    for (Index p = part_first; p < part_last; ++p)
        for (Index i = F.A.part_begin[p]; i < F.A.part_begin[p + 1]; ++i)
            F.b.segment(3 * i, 3) = m_free[i] ? Vec3(r.segment(3 * i, 3)) : Vec3::Zero();
    vcycle(team, 0);
    for (Index p = part_first; p < part_last; ++p)
        for (Index i = F.A.part_begin[p]; i < F.A.part_begin[p + 1]; ++i)
            z.segment(3 * i, 3) = m_free[i] ? Vec3(F.x.segment(3 * i, 3)) : Vec3::Zero();
}

template struct AmgLevelMatrix<float>;
template struct AmgLevelMatrix<double>;
template struct AmgBlockCsr<float>;
template struct AmgBlockCsr<double>;
template class AmgPreconditioner<float>;
template class AmgPreconditioner<double>;

}  // namespace muslin
