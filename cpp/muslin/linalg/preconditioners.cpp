#include "muslin/linalg/preconditioners.hpp"

#include <algorithm>
#include <stdexcept>

#include "muslin/linalg/block_inverse.hpp"
#include "muslin/linalg/block_kernels.hpp"

namespace muslin {

PreconditionerKind preconditioner_from_name(const std::string& name) {
    if (name == "block_jacobi") return PreconditionerKind::block_jacobi;
    if (name == "ssor") return PreconditionerKind::partitioned_ssor;
    if (name == "global_ssor") return PreconditionerKind::global_ssor;
    if (name == "amg") return PreconditionerKind::amg;
    throw std::invalid_argument("unknown preconditioner '" + name + "': choose ssor, amg, block_jacobi or global_ssor");
}

std::string preconditioner_name(PreconditionerKind kind) {
    switch (kind) {
        case PreconditionerKind::block_jacobi: return "block_jacobi";
        case PreconditionerKind::partitioned_ssor: return "ssor";
        case PreconditionerKind::global_ssor: return "global_ssor";
        case PreconditionerKind::amg: return "amg";
    }
    return "?";
}

template <typename Real>
SsorSplitting<Real>::SsorSplitting(PreconditionerKind kind, double omega)
    : m_kind(kind), m_omega(kind == PreconditionerKind::block_jacobi ? 1.0 : omega) {
    if (!(omega > 0.0 && omega < 2.0)) throw std::invalid_argument("SSOR omega must be in (0, 2)");
    if (kind == PreconditionerKind::amg)
        throw std::invalid_argument("amg is not an SSOR splitting: use AmgPreconditioner with pcg_preconditioned");
}

template <typename Real>
void SsorSplitting<Real>::setup_part(const PartitionedMatrix<Real>& A, Index p) {
    const auto& P = A.pattern();
    const auto& dd = P.decomposition();
    for (Index i = dd.part_begin(p); i < dd.part_end(p); ++i) {
        const Mat3 d = A.block(P.loc_begin(i)).template cast<double>();
        Mat3 inv;
        if (!invert_spd_block(d, inv)) {
            // Recorded, not thrown: this runs inside a parallel region.  The lowest row wins, so the
            // reported vertex does not depend on the thread count.
            Index expected = m_non_spd_row.load();
            while ((expected < 0 || i < expected) && !m_non_spd_row.compare_exchange_weak(expected, i)) {
            }
            m_dtilde_inverse[i] = Mat3::Identity();
            continue;
        }
        m_dtilde_inverse[i] = m_omega * inv;
    }
}

template <typename Real>
void SsorSplitting<Real>::throw_if_not_spd() const {
    const Index row = m_non_spd_row.load();
    if (row >= 0)
        throw NonSpdBlockError(row, "the step matrix's 3x3 diagonal block of solver row " + std::to_string(row) +
                                        " is not symmetric positive definite");
}

namespace {

/// out_i = Dinv * in (3-vectors).
inline void apply_inverse(const Mat3& Dinv, detail::Triple in, double* out) {
    detail::store3(out, detail::column_major_product(Dinv.data(), in));
}

}  // namespace

template <typename Real>
void SsorSplitting<Real>::backward_solve(const PartitionedMatrix<Real>& A, Index begin, Index end, const VecX& in,
                                         VecX& out, const std::vector<char>& free_mask) const {
    const auto& P = A.pattern();
    const Index* cols = P.cols().data();
    const Real* values = A.data();
    double* dst = out.data();
    const bool triangular = m_kind != PreconditionerKind::block_jacobi;
    const bool global = m_kind == PreconditionerKind::global_ssor;
    // t_i = D~_i^-1 (p_i - sum_{j>i} U_ij t_j), rows descending; constrained t_j are zero.
    for (Index i = end - 1; i >= begin; --i) {
        double* ti = dst + 3 * size_t(i);
        if (!free_mask[i]) {
            ti[0] = ti[1] = ti[2] = 0.0;
            continue;
        }
        detail::RowAccumulator<Real, detail::Walk::backward> acc;
        if (triangular) {
            for (Index s = P.loc_begin(i) + 1; s < P.loc_end(i); ++s) acc.add(values + 9 * size_t(s), dst + 3 * size_t(cols[s]));
            if (global)
                for (Index s = P.loc_end(i); s < P.ext_end(i); ++s)
                    if (cols[s] > i) acc.add(values + 9 * size_t(s), dst + 3 * size_t(cols[s]));
        }
        apply_inverse(m_dtilde_inverse[i], detail::load3(in.data() + 3 * size_t(i)) - acc.result(), ti);
    }
}

template <typename Real>
void SsorSplitting<Real>::forward_solve(const PartitionedMatrix<Real>& A, Index begin, Index end, const VecX& in,
                                        VecX& out, const std::vector<char>& free_mask) const {
    const auto& P = A.pattern();
    const Index* cols = P.cols().data();
    const Real* values = A.data();
    double* dst = out.data();
    const bool triangular = m_kind != PreconditionerKind::block_jacobi;
    const bool global = m_kind == PreconditionerKind::global_ssor;
    // v_i = D~_i^-1 (w_i - sum_{k<i} L_ik v_k).  Lower blocks of a part are the transposed upper
    // blocks of earlier rows, scattered into `out` as a running sum; in the global sweep the lower
    // Aext blocks (columns k < i, final already) are gathered.
    std::copy(in.data() + 3 * size_t(begin), in.data() + 3 * size_t(end), dst + 3 * size_t(begin));
    for (Index i = begin; i < end; ++i) {
        double* vi = dst + 3 * size_t(i);
        if (!free_mask[i]) {
            vi[0] = vi[1] = vi[2] = 0.0;
            continue;
        }
        detail::RowAccumulator<Real> acc;
        if (global)
            for (Index s = P.loc_end(i); s < P.ext_end(i); ++s)
                if (cols[s] < i) acc.add(values + 9 * size_t(s), dst + 3 * size_t(cols[s]));
        apply_inverse(m_dtilde_inverse[i], detail::load3(vi) - acc.result(), vi);
        if (triangular) {
            const detail::Broadcast vi_lanes(vi);
            for (Index s = P.loc_begin(i) + 1; s < P.loc_end(i); ++s)
                detail::subtract_transpose_product(values + 9 * size_t(s), vi_lanes, dst + 3 * size_t(cols[s]));
        }
    }
}

template <typename Real>
void SsorSplitting<Real>::add_explicit_part(const PartitionedMatrix<Real>& A, Index p, const VecX& p_hat,
                                            const VecX& t, VecX& y) const {
    const auto& P = A.pattern();
    const auto& dd = P.decomposition();
    const double diagonal_factor = 1.0 - 2.0 / m_omega;  // D - 2 D~ = (1 - 2/w) D
    const Index begin = dd.part_begin(p), end = dd.part_end(p);
    for (Index i = begin; i < end; ++i) {
        double dt[3];
        detail::block_mul(A.data() + 9 * size_t(P.loc_begin(i)), t.data() + 3 * size_t(i), dt);
        detail::store3(y.data() + 3 * size_t(i),
                       detail::load3(p_hat.data() + 3 * size_t(i)) + diagonal_factor * detail::load3(dt));
    }
    // E: Aext (partitioned SSOR), every off-diagonal block (block Jacobi), nothing (global SSOR).
    if (m_kind != PreconditionerKind::global_ssor)
        A.multiply_add_rows(begin, end, false, m_kind == PreconditionerKind::block_jacobi, t, y);
}

template <typename Real>
void SsorSplitting<Real>::scale_by_dtilde(const PartitionedMatrix<Real>& A, Index begin, Index end, const VecX& x,
                                          VecX& y) const {
    const auto& P = A.pattern();
    const double inv_omega = 1.0 / m_omega;
    for (Index i = begin; i < end; ++i) {
        double d[3];
        detail::block_mul(A.data() + 9 * size_t(P.loc_begin(i)), x.data() + 3 * size_t(i), d);
        detail::store3(y.data() + 3 * size_t(i), inv_omega * detail::load3(d));
    }
}

template class SsorSplitting<float>;
template class SsorSplitting<double>;

}  // namespace muslin
