#include "muslin/linalg/preconditioners.hpp"

#include <stdexcept>

#include "muslin/linalg/block_kernels.hpp"

namespace muslin {

PreconditionerKind preconditioner_from_name(const std::string& name) {
    if (name == "block_jacobi") return PreconditionerKind::block_jacobi;
    if (name == "ssor") return PreconditionerKind::partitioned_ssor;
    if (name == "global_ssor") return PreconditionerKind::global_ssor;
    throw std::invalid_argument("unknown preconditioner '" + name + "': choose block_jacobi, ssor or global_ssor");
}

std::string preconditioner_name(PreconditionerKind kind) {
    switch (kind) {
        case PreconditionerKind::block_jacobi: return "block_jacobi";
        case PreconditionerKind::partitioned_ssor: return "ssor";
        case PreconditionerKind::global_ssor: return "global_ssor";
    }
    return "?";
}

template <typename Real>
SsorSplitting<Real>::SsorSplitting(PreconditionerKind kind, double omega)
    : m_kind(kind), m_omega(kind == PreconditionerKind::block_jacobi ? 1.0 : omega) {
    if (!(omega > 0.0 && omega < 2.0)) throw std::invalid_argument("SSOR omega must be in (0, 2)");
}

template <typename Real>
void SsorSplitting<Real>::setup_part(const PartitionedMatrix<Real>& A, Index p) {
    const auto& P = A.pattern();
    const auto& dd = P.decomposition();
    for (Index i = dd.part_begin(p); i < dd.part_end(p); ++i) {
        const Mat3 d = A.block(P.loc_begin(i)).template cast<double>();
        Mat3 inv;
        double det = 0.0;
        bool invertible = false;
        d.computeInverseAndDetWithCheck(inv, det, invertible);
        // Only constrained rows of a degenerate system can be singular; they are never used.
        m_dtilde_inverse[i] = invertible ? Mat3(m_omega * inv) : Mat3::Identity();
    }
}

template <typename Real>
void SsorSplitting<Real>::backward_solve(const PartitionedMatrix<Real>& A, Index begin, Index end, const VecX& in,
                                         VecX& out, const std::vector<char>& free_mask) const {
    const auto& P = A.pattern();
    const Index* cols = P.cols().data();
    const Real* values = A.data();
    const double* src = in.data();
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
        double acc[3] = {src[3 * size_t(i)], src[3 * size_t(i) + 1], src[3 * size_t(i) + 2]};
        if (triangular) {
            for (Index s = P.loc_begin(i) + 1; s < P.loc_end(i); ++s)
                detail::block_mul_sub(1.0, values + 9 * size_t(s), dst + 3 * size_t(cols[s]), acc);
            if (global)
                for (Index s = P.loc_end(i); s < P.ext_end(i); ++s)
                    if (cols[s] > i) detail::block_mul_sub(1.0, values + 9 * size_t(s), dst + 3 * size_t(cols[s]), acc);
        }
        Eigen::Map<Vec3> t_vec(ti);
        t_vec = m_dtilde_inverse[i] * Eigen::Map<const Vec3>(acc);
    }
}

template <typename Real>
void SsorSplitting<Real>::forward_solve(const PartitionedMatrix<Real>& A, Index begin, Index end, const VecX& in,
                                        VecX& out, const std::vector<char>& free_mask) const {
    const auto& P = A.pattern();
    const Index* cols = P.cols().data();
    const Real* values = A.data();
    const double* src = in.data();
    double* dst = out.data();
    const bool triangular = m_kind != PreconditionerKind::block_jacobi;
    const bool global = m_kind == PreconditionerKind::global_ssor;
    // v_i = D~_i^-1 (w_i - sum_{k<i} L_ik v_k).  Lower blocks of a part are the transposed upper
    // blocks of earlier rows, scattered into `out` as a running sum; in the global sweep the lower
    // Aext blocks (columns k < i, final already) are gathered.
    for (Index i = begin; i < end; ++i)
        for (int d = 0; d < 3; ++d) dst[3 * size_t(i) + d] = src[3 * size_t(i) + d];
    for (Index i = begin; i < end; ++i) {
        double* vi = dst + 3 * size_t(i);
        if (!free_mask[i]) {
            vi[0] = vi[1] = vi[2] = 0.0;
            continue;
        }
        if (global)
            for (Index s = P.loc_end(i); s < P.ext_end(i); ++s)
                if (cols[s] < i) detail::block_mul_sub(1.0, values + 9 * size_t(s), dst + 3 * size_t(cols[s]), vi);
        Eigen::Map<Vec3> v(vi);
        v = (m_dtilde_inverse[i] * v).eval();
        if (triangular)
            for (Index s = P.loc_begin(i) + 1; s < P.loc_end(i); ++s)
                detail::block_tmul_sub(1.0, values + 9 * size_t(s), vi, dst + 3 * size_t(cols[s]));
    }
}

template <typename Real>
void SsorSplitting<Real>::add_explicit_part(const PartitionedMatrix<Real>& A, Index p, const VecX& p_hat,
                                            const VecX& t, VecX& y) const {
    const auto& P = A.pattern();
    const auto& dd = P.decomposition();
    const Index* cols = P.cols().data();
    const Real* values = A.data();
    const double* td = t.data();
    double* yd = y.data();
    const double diagonal_factor = 1.0 - 2.0 / m_omega;  // D - 2 D~ = (1 - 2/w) D
    const Index begin = dd.part_begin(p), end = dd.part_end(p);
    for (Index i = begin; i < end; ++i) {
        double* yi = yd + 3 * size_t(i);
        for (int d = 0; d < 3; ++d) yi[d] = p_hat[3 * size_t(i) + d];
        double dt[3];
        detail::block_mul(values + 9 * size_t(P.loc_begin(i)), td + 3 * size_t(i), dt);
        for (int d = 0; d < 3; ++d) yi[d] += diagonal_factor * dt[d];
    }
    if (m_kind == PreconditionerKind::global_ssor) return;  // E = 0
    for (Index i = begin; i < end; ++i) {
        double* yi = yd + 3 * size_t(i);
        if (m_kind == PreconditionerKind::block_jacobi)  // E holds the Aloc off-diagonal blocks too
            for (Index s = P.loc_begin(i) + 1; s < P.loc_end(i); ++s) {
                const Real* B = values + 9 * size_t(s);
                const size_t j = 3 * size_t(cols[s]);
                detail::block_mul_add(B, td + j, yi);
                detail::block_tmul_add(B, td + 3 * size_t(i), yd + j);
            }
        for (Index s = P.loc_end(i); s < P.ext_end(i); ++s)
            detail::block_mul_add(values + 9 * size_t(s), td + 3 * size_t(cols[s]), yi);
    }
}

template <typename Real>
void SsorSplitting<Real>::scale_by_dtilde(const PartitionedMatrix<Real>& A, Index begin, Index end, const VecX& x,
                                          VecX& y) const {
    const auto& P = A.pattern();
    const double inv_omega = 1.0 / m_omega;
    for (Index i = begin; i < end; ++i) {
        double d[3];
        detail::block_mul(A.data() + 9 * size_t(P.loc_begin(i)), x.data() + 3 * size_t(i), d);
        for (int k = 0; k < 3; ++k) y[3 * size_t(i) + k] = inv_omega * d[k];
    }
}

template class SsorSplitting<float>;
template class SsorSplitting<double>;

}  // namespace muslin
