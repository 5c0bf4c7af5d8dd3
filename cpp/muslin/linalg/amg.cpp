#include "muslin/linalg/amg.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cmath>
#include <stdexcept>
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

using Triplet = Eigen::Triplet<double>;

/// Relative rank threshold of the per-aggregate QR (|R_kk| against the largest pivot).
constexpr double kRankThreshold = 1e-8;

Mat3 inverse_or_throw(const Mat3& block, Index row, const char* what) {
    Mat3 inv;
    if (!invert_spd_block(block, inv))
        throw NonSpdBlockError(row, std::string("AMG: the 3x3 diagonal block of row ") + std::to_string(row) + " of " +
                                        what + " is not symmetric positive definite");
    return inv;
}

/// 3x3 block (I, J) of a scalar row-major sparse matrix's rows 3I..3I+2 (entries absent are zero).
Mat3 scalar_block(const AmgSparse& S, Index I, Index J) {
    Mat3 B = Mat3::Zero();
    for (int a = 0; a < 3; ++a)
        for (AmgSparse::InnerIterator it(S, 3 * I + a); it; ++it)
            if (it.col() / 3 == J) B(a, it.col() % 3) = it.value();
    return B;
}

AmgSparse block_diagonal(const std::vector<Mat3>& blocks) {
    std::vector<Triplet> t;
    t.reserve(9 * blocks.size());
    for (size_t i = 0; i < blocks.size(); ++i)
        for (int a = 0; a < 3; ++a)
            for (int c = 0; c < 3; ++c) t.emplace_back(3 * Index(i) + a, 3 * Index(i) + c, blocks[i](a, c));
    AmgSparse D(3 * Index(blocks.size()), 3 * Index(blocks.size()));
    D.setFromTriplets(t.begin(), t.end());
    return D;
}

/// Block CRS (3x3 blocks, Real) of a scalar sparse matrix with 3r rows and 3c columns.
template <typename Real>
AmgBlockCsr<Real> to_block_csr(const AmgSparse& S) {
    AmgBlockCsr<Real> out;
    const Index rows = static_cast<Index>(S.rows() / 3);
    out.row_begin.assign(1, 0);
    std::vector<Index> cols;
    for (Index I = 0; I < rows; ++I) {
        cols.clear();
        for (int a = 0; a < 3; ++a)
            for (AmgSparse::InnerIterator it(S, 3 * I + a); it; ++it) cols.push_back(static_cast<Index>(it.col() / 3));
        std::sort(cols.begin(), cols.end());
        cols.erase(std::unique(cols.begin(), cols.end()), cols.end());
        const size_t first = out.cols.size();
        out.cols.insert(out.cols.end(), cols.begin(), cols.end());
        out.values.resize(9 * out.cols.size(), Real(0));
        for (int a = 0; a < 3; ++a)
            for (AmgSparse::InnerIterator it(S, 3 * I + a); it; ++it) {
                const Index J = static_cast<Index>(it.col() / 3);
                const size_t k = first + size_t(std::lower_bound(cols.begin(), cols.end(), J) - cols.begin());
                out.values[9 * k + 3 * a + it.col() % 3] = static_cast<Real>(it.value());
            }
        out.row_begin.push_back(static_cast<Index>(out.cols.size()));
    }
    return out;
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
        double rhs[3];
        detail::store3(rhs, detail::load3(r.data() + 3 * size_t(i)) - acc.result());
        Eigen::Map<Vec3>(d.data() + 3 * size_t(i)) = inverse[i] * Eigen::Map<const Vec3>(rhs);
    }
}

/// Backward sweep, the adjoint of forward_sweep: d = (D~ + U)^-1 r.
template <typename Real>
void backward_sweep(const AmgLevelMatrix<Real>& A, const std::vector<Mat3>& inverse, Index begin, Index end,
                    const VecX& r, VecX& d) {
    const Real* v = A.values.data();
    for (Index i = end - 1; i >= begin; --i) {
        detail::RowAccumulator<Real> acc;
        for (Index s = A.row_begin[i] + 1; s < A.loc_end[i]; ++s)
            if (A.cols[s] > i) acc.add(v + 9 * size_t(s), d.data() + 3 * size_t(A.cols[s]));
        double rhs[3];
        detail::store3(rhs, detail::load3(r.data() + 3 * size_t(i)) - acc.result());
        Eigen::Map<Vec3>(d.data() + 3 * size_t(i)) = inverse[i] * Eigen::Map<const Vec3>(rhs);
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

}  // namespace

// ---------------------------------------------------------------------------------------------
// Setup

template <typename Real>
AmgSparse AmgPreconditioner<Real>::filtered_scalar(const PartitionedMatrix<Real>& A) const {
    // A^ = S A S + (I - S): constrained rows and columns replaced by the identity.
    const PartitionedPattern& P = A.pattern();
    const Index n = P.num_rows();
    std::vector<Triplet> t;
    t.reserve(size_t(2 * 9) * P.num_blocks());
    auto add = [&](Index i, Index j, const Mat3& B) {
        for (int a = 0; a < 3; ++a)
            for (int c = 0; c < 3; ++c) t.emplace_back(3 * i + a, 3 * j + c, B(a, c));
    };
    for (Index i = 0; i < n; ++i) {
        for (Index s = P.loc_begin(i); s < P.loc_end(i); ++s) {
            const Index j = P.cols()[s];
            const Mat3 B = A.block(s).template cast<double>();
            if (i == j) add(i, i, m_free[i] ? B : Mat3::Identity());
            else if (m_free[i] && m_free[j]) add(i, j, B), add(j, i, B.transpose());
        }
        for (Index s = P.loc_end(i); s < P.ext_end(i); ++s) {
            const Index j = P.cols()[s];
            if (m_free[i] && m_free[j]) add(i, j, A.block(s).template cast<double>());
        }
    }
    AmgSparse S(3 * n, 3 * n);
    S.setFromTriplets(t.begin(), t.end());
    return S;
}

template <typename Real>
void AmgPreconditioner<Real>::set_level_values(Level& level, const AmgSparse& S, bool create_pattern) {
    AmgLevelMatrix<Real>& A = level.A;
    const Index rows = static_cast<Index>(S.rows() / 3);
    if (create_pattern) {
        A.num_rows = rows;
        A.row_begin.assign(1, 0);
        A.loc_end.assign(rows, 0);
        A.cols.clear();
        std::vector<Index> part_of(rows);
        for (Index p = 0; p < A.num_parts(); ++p)
            for (Index i = A.part_begin[p]; i < A.part_begin[p + 1]; ++i) part_of[i] = p;
        std::vector<Index> local, external;
        for (Index I = 0; I < rows; ++I) {
            local.assign(1, I);
            external.clear();
            for (int a = 0; a < 3; ++a)
                for (AmgSparse::InnerIterator it(S, 3 * I + a); it; ++it) {
                    const Index J = static_cast<Index>(it.col() / 3);
                    if (J == I) continue;
                    (part_of[J] == part_of[I] ? local : external).push_back(J);
                }
            std::sort(local.begin() + 1, local.end());
            local.erase(std::unique(local.begin() + 1, local.end()), local.end());
            std::sort(external.begin(), external.end());
            external.erase(std::unique(external.begin(), external.end()), external.end());
            A.cols.insert(A.cols.end(), local.begin(), local.end());
            A.loc_end[I] = static_cast<Index>(A.cols.size());
            A.cols.insert(A.cols.end(), external.begin(), external.end());
            A.row_begin.push_back(static_cast<Index>(A.cols.size()));
        }
    } else if (rows != A.num_rows) {
        throw std::invalid_argument("AMG refresh: the matrix has another size than at setup");
    }
    A.values.assign(9 * A.cols.size(), Real(0));
    for (Index I = 0; I < rows; ++I)
        for (int a = 0; a < 3; ++a)
            for (AmgSparse::InnerIterator it(S, 3 * I + a); it; ++it) {
                const Index J = static_cast<Index>(it.col() / 3);
                Index slot = -1;
                if (J == I) {
                    slot = A.row_begin[I];
                } else {
                    auto find = [&](Index b, Index e) {
                        const auto f = A.cols.begin() + b, l = A.cols.begin() + e;
                        const auto pos = std::lower_bound(f, l, J);
                        return (pos != l && *pos == J) ? static_cast<Index>(pos - A.cols.begin()) : -1;
                    };
                    slot = find(A.row_begin[I] + 1, A.loc_end[I]);
                    if (slot < 0) slot = find(A.loc_end[I], A.row_begin[I + 1]);
                }
                if (slot < 0) throw std::invalid_argument("AMG refresh: the matrix pattern changed since setup");
                A.values[9 * size_t(slot) + 3 * a + it.col() % 3] = static_cast<Real>(it.value());
            }
}

template <typename Real>
void AmgPreconditioner<Real>::build_tentative(int l, const MatX3* positions) {
    Level& L = m_levels[l];
    const AmgAggregation& agg = L.aggregation;
    const Index m = agg.num_aggregates();
    const Index nodes = L.A.num_rows / L.rows_per_node;
    const Index node_dofs = 3 * L.rows_per_node;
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
                L.B.middleRows(3 * i, 3) = rows;
            }
        }
    }
    Eigen::MatrixXd B_next = Eigen::MatrixXd::Zero(6 * m, 6);
    L.coarse_dof_active.assign(6 * size_t(m), 0);
    std::vector<Triplet> t;
    for (Index a = 0; a < m; ++a) {
        const Index k = static_cast<Index>(members[a].size());
        Eigen::MatrixXd local(node_dofs * k, 6);
        for (Index q = 0; q < k; ++q) local.middleRows(node_dofs * q, node_dofs) = L.B.middleRows(node_dofs * members[a][q], node_dofs);
        Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(local);
        qr.setThreshold(kRankThreshold);
        const Index rank = static_cast<Index>(qr.rank());
        const Eigen::MatrixXd Q = qr.householderQ() * Eigen::MatrixXd::Identity(local.rows(), rank);
        const Eigen::MatrixXd R = qr.matrixR().topRows(rank).template triangularView<Eigen::Upper>();
        B_next.middleRows(6 * a, rank) = R * qr.colsPermutation().transpose();
        for (Index c = 0; c < rank; ++c) L.coarse_dof_active[6 * a + c] = 1;
        for (Index q = 0; q < k; ++q)
            for (Index r = 0; r < node_dofs; ++r)
                for (Index c = 0; c < rank; ++c)
                    t.emplace_back(node_dofs * members[a][q] + r, 6 * a + c, Q(node_dofs * q + r, c));
    }
    L.T = AmgSparse(3 * L.A.num_rows, 6 * m);
    L.T.setFromTriplets(t.begin(), t.end());
    Level next;
    next.rows_per_node = 2;
    next.B = std::move(B_next);
    next.A.part_begin.resize(agg.part_begin.size());
    for (size_t p = 0; p < agg.part_begin.size(); ++p) next.A.part_begin[p] = 2 * agg.part_begin[p];
    m_levels.push_back(std::move(next));
}

template <typename Real>
void AmgPreconditioner<Real>::coarsen_values(int l, bool create_pattern) {
    SetupProfile prof;
    Level& L = m_levels[l];
    const AmgSparse& A = L.scalar;
    const Index rows = L.A.num_rows;
    std::vector<Mat3> D(rows), Dinv(rows);
    for (Index i = 0; i < rows; ++i) {
        D[i] = scalar_block(A, i, i);
        Dinv[i] = inverse_or_throw(D[i], i, "an AMG level");
    }
    const AmgSparse Dinv_sparse = block_diagonal(Dinv), D_sparse = block_diagonal(D);
    const AmgSparse DA = Dinv_sparse * A;
    prof.lap("D^-1 A");
    // rho(D^-1 A) by power iterations from a fixed start; Rayleigh quotient in the D inner product.
    VecX v(A.rows());
    for (Index k = 0; k < v.size(); ++k) v[k] = 1.0 + 0.5 * std::sin(0.7 * double(k) + 0.3);
    double rho = 1.0;
    for (int it = 0; it < std::max(1, m_settings.power_iterations); ++it) {
        const VecX w = DA * v;
        const double vDv = v.dot(D_sparse * v), vAv = v.dot(A * v);
        if (vDv > 0.0) rho = vAv / vDv;
        const double norm = w.norm();
        if (!(norm > 0.0)) break;
        v = w / norm;
    }
    L.omega = 4.0 / (3.0 * rho);
    prof.lap("power iterations");
    L.P = L.T - L.omega * AmgSparse(DA * L.T);
    prof.lap("smoothed P");
    L.P_blocks = to_block_csr<Real>(L.P);
    const AmgSparse Pt = L.P.transpose();
    L.R_blocks = to_block_csr<Real>(Pt);
    prof.lap("P, R blocks");
    const AmgSparse AP = A * L.P;
    prof.lap("A P");
    AmgSparse Ac = Pt * AP;
    prof.lap("P^T (A P)");
    Ac = 0.5 * (Ac + AmgSparse(Ac.transpose()));
    // Dofs of rank-deficient aggregates: no column in P, identity on the diagonal (decoupled).
    std::vector<Triplet> id;
    for (size_t k = 0; k < L.coarse_dof_active.size(); ++k)
        if (!L.coarse_dof_active[k]) id.emplace_back(Index(k), Index(k), 1.0);
    AmgSparse I(Ac.rows(), Ac.cols());
    I.setFromTriplets(id.begin(), id.end());
    Level& next = m_levels[l + 1];
    next.scalar = Ac + I;
    set_level_values(next, next.scalar, create_pattern);
    prof.lap("symmetrize, store");
}

template <typename Real>
void AmgPreconditioner<Real>::finish_setup() {
    for (size_t l = 0; l < m_levels.size(); ++l) {
        Level& L = m_levels[l];
        const Index n3 = 3 * L.A.num_rows;
        L.x.setZero(n3), L.b.setZero(n3), L.r.setZero(n3), L.d.setZero(n3);
        if (l + 1 == m_levels.size()) {
            m_coarse_solver.compute(L.A.to_dense());
            if (m_coarse_solver.info() != Eigen::Success)
                throw std::domain_error("AMG: the coarsest operator is not positive definite");
            L.scalar = AmgSparse();
            continue;
        }
        // Block l1 Gauss-Seidel: D~_i = A_ii + 1/2 sum_j |A_ij| over the blocks to other parts, with
        // |B| = (B B^T)^(1/2).  The blocks [[|A_ij|, -A_ij], [-A_ji, |A_ji|]] are PSD (polar
        // decomposition), so M + M^T - A = D + sum |A_ext| - A_ext >= D > 0: the smoother converges and
        // the V-cycle is SPD.  (A scalar l1 term, sum ||A_ij||_F I, is also safe but damps the
        // interface rows so much that a 21x21 sheet in 4 parts went from cond 2.6 to 171.)
        L.smoother_inverse.resize(L.A.num_rows);
        for (Index i = 0; i < L.A.num_rows; ++i) {
            Mat3 d = Eigen::Map<const Eigen::Matrix<Real, 3, 3, Eigen::RowMajor>>(
                         L.A.values.data() + 9 * size_t(L.A.row_begin[i])).template cast<double>();
            for (Index s = L.A.loc_end[i]; s < L.A.row_begin[i + 1]; ++s) {
                const Mat3 B = Eigen::Map<const Eigen::Matrix<Real, 3, 3, Eigen::RowMajor>>(
                                   L.A.values.data() + 9 * size_t(s)).template cast<double>();
                const Eigen::SelfAdjointEigenSolver<Mat3> eig(B * B.transpose());
                const Vec3 root = eig.eigenvalues().cwiseMax(0.0).cwiseSqrt();
                d += 0.5 * eig.eigenvectors() * root.asDiagonal() * eig.eigenvectors().transpose();
            }
            L.smoother_inverse[i] = inverse_or_throw(d, i, l == 0 ? "the filtered matrix" : "an AMG coarse level");
        }
        L.scalar = AmgSparse();  // setup only: rebuilt from A (fine) or by coarsen_values at each refresh
    }
}

template <typename Real>
AmgPreconditioner<Real>::AmgPreconditioner(const PartitionedMatrix<Real>& A, const std::vector<char>& free_mask,
                                           const MatX3& positions, const AmgSettings& settings)
    : m_settings(settings), m_pattern(A.pattern_ptr()), m_free(free_mask) {
    const Index n = A.num_rows();
    if (Index(free_mask.size()) != n || positions.rows() != n)
        throw std::invalid_argument("AmgPreconditioner: free_mask and positions need one entry per vertex");
    const DomainDecomposition& dd = A.pattern().decomposition();
    m_num_parts = dd.num_parts();
    m_levels.reserve(size_t(std::max(1, m_settings.max_levels)) + 1);
    Level fine;
    fine.rows_per_node = 1;
    for (Index p = 0; p <= m_num_parts; ++p) fine.A.part_begin.push_back(p < m_num_parts ? dd.part_begin(p) : n);
    fine.scalar = filtered_scalar(A);
    set_level_values(fine, fine.scalar, true);
    m_levels.push_back(std::move(fine));
    for (int l = 0;; ++l) {
        Level& L = m_levels[l];
        if (3 * L.A.num_rows <= m_settings.coarse_dofs || l + 1 >= m_settings.max_levels) break;
        std::vector<char> active(L.A.num_rows / L.rows_per_node, 1);
        if (l == 0) active = m_free;
        AmgAggregation agg = aggregate_nodes(node_graph(L.A, L.rows_per_node), active, m_settings.strength_threshold);
        const Index m = agg.num_aggregates();
        if (m == 0 || 6 * m > 0.8 * 3 * L.A.num_rows) break;  // no coarsening left: this is the coarsest level
        L.aggregation = std::move(agg);
        build_tentative(l, l == 0 ? &positions : nullptr);
        coarsen_values(l, true);
    }
    finish_setup();
}

template <typename Real>
void AmgPreconditioner<Real>::refresh_values(const PartitionedMatrix<Real>& A) {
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
    m_levels[0].scalar = filtered_scalar(A);
    prof.lap("filtered scalar");
    set_level_values(m_levels[0], m_levels[0].scalar, false);
    prof.lap("fine level values");
    for (int l = 0; l + 1 < num_levels(); ++l) coarsen_values(l, false);
    prof.last = std::chrono::steady_clock::now();
    finish_setup();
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
    // Pre-smoothing: forward sweeps, x = 0 initially.
    for (int s = 0; s < m_settings.sweeps; ++s) {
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
    for_parts(L.A, [&](Index b, Index e) { L.A.residual_rows(b, e, L.b, L.x, L.r); });
    team.barrier();
    const Level& C = m_levels[l + 1];
    for_parts(C.A, [&](Index b, Index e) {
        C.b.segment(3 * b, 3 * (e - b)).setZero();
        L.R_blocks.multiply_add_rows(b, e, L.r, C.b);
    });
    vcycle(team, l + 1);
    team.barrier();
    for_parts(L.A, [&](Index b, Index e) { L.P_blocks.multiply_add_rows(b, e, C.x, L.x); });
    // Post-smoothing: backward sweeps (the adjoint of the pre-smoother).
    for (int s = 0; s < m_settings.sweeps; ++s) {
        team.barrier();
        for_parts(L.A, [&](Index b, Index e) {
            L.A.residual_rows(b, e, L.b, L.x, L.r);
            backward_sweep(L.A, L.smoother_inverse, b, e, L.r, L.d);
        });
        team.barrier();
        for_parts(L.A, add_correction);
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
