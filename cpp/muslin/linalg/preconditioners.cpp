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
void Preconditioner<Real>::setup_part(const PartitionedMatrix<Real>& A, Index p) {
    const auto& P = A.pattern();
    const auto& dd = P.decomposition();
    if (m_inverse_diagonal.size() != size_t(P.num_rows())) m_inverse_diagonal.resize(P.num_rows());
    for (Index i = dd.part_begin(p); i < dd.part_end(p); ++i) {
        const Mat3 d = A.block(P.loc_begin(i)).template cast<double>();
        Mat3 inv;
        double det = 0.0;
        bool invertible = false;
        d.computeInverseAndDetWithCheck(inv, det, invertible);
        m_inverse_diagonal[i] = invertible ? inv : Mat3::Identity();
    }
}

template <typename Real>
void Preconditioner<Real>::apply_all(const PartitionedMatrix<Real>& A, const VecX& r, VecX& z) const {
    for (Index p = 0; p < A.pattern().num_parts(); ++p) apply_part(A, p, r, z);
}

template <typename Real>
std::unique_ptr<Preconditioner<Real>> Preconditioner<Real>::make(PreconditionerKind kind, double omega) {
    if (!(omega > 0.0 && omega < 2.0)) throw std::invalid_argument("SSOR omega must be in (0, 2)");
    switch (kind) {
        case PreconditionerKind::block_jacobi: return std::make_unique<BlockJacobiPreconditioner<Real>>();
        case PreconditionerKind::partitioned_ssor: return std::make_unique<SsorPreconditioner<Real>>(omega, false);
        case PreconditionerKind::global_ssor: return std::make_unique<SsorPreconditioner<Real>>(omega, true);
    }
    throw std::invalid_argument("unknown preconditioner kind");
}

template <typename Real>
void BlockJacobiPreconditioner<Real>::apply_part(const PartitionedMatrix<Real>& A, Index p, const VecX& r,
                                                 VecX& z) const {
    const auto& dd = A.pattern().decomposition();
    for (Index i = dd.part_begin(p); i < dd.part_end(p); ++i)
        z.template segment<3>(3 * i).noalias() = this->m_inverse_diagonal[i] * r.template segment<3>(3 * i);
}

template <typename Real>
void SsorPreconditioner<Real>::sweep(const PartitionedMatrix<Real>& A, Index begin, Index end, bool use_ext,
                                     const VecX& r, VecX& z) const {
    const auto& P = A.pattern();
    const Index* cols = P.cols().data();
    const Real* values = A.data();
    const double w = m_omega, scale = m_omega * (2.0 - m_omega);
    const Mat3* Dinv = this->m_inverse_diagonal.data();
    const double* rd = r.data();
    double* zd = z.data();
    // Forward: u_i = D_i^-1 (w(2-w) r_i - w sum_{k<i} A_ik u_k).  Lower blocks of the part are the
    // transposed upper blocks of earlier rows, scattered into z as a running sum; lower Aext blocks
    // (columns k < i, already final) are gathered.
    for (Index i = begin; i < end; ++i)
        for (int d = 0; d < 3; ++d) zd[3 * size_t(i) + d] = scale * rd[3 * size_t(i) + d];
    for (Index i = begin; i < end; ++i) {
        double* zi = zd + 3 * size_t(i);
        if (use_ext)
            for (Index s = P.loc_end(i); s < P.ext_end(i); ++s)
                if (cols[s] < i) detail::block_mul_sub(w, values + 9 * size_t(s), zd + 3 * size_t(cols[s]), zi);
        Eigen::Map<Vec3> zi_vec(zi);
        zi_vec = (Dinv[i] * zi_vec).eval();
        for (Index s = P.loc_begin(i) + 1; s < P.loc_end(i); ++s)
            detail::block_tmul_sub(w, values + 9 * size_t(s), zi, zd + 3 * size_t(cols[s]));
    }
    // Backward: z_i = D_i^-1 (D_i u_i - w sum_{j>i} A_ij z_j), rows descending.
    for (Index i = end - 1; i >= begin; --i) {
        double* zi = zd + 3 * size_t(i);
        double t[3];
        detail::block_mul(values + 9 * size_t(P.loc_begin(i)), zi, t);
        for (Index s = P.loc_begin(i) + 1; s < P.loc_end(i); ++s)
            detail::block_mul_sub(w, values + 9 * size_t(s), zd + 3 * size_t(cols[s]), t);
        if (use_ext)
            for (Index s = P.loc_end(i); s < P.ext_end(i); ++s)
                if (cols[s] > i) detail::block_mul_sub(w, values + 9 * size_t(s), zd + 3 * size_t(cols[s]), t);
        Eigen::Map<Vec3> zi_vec(zi);
        zi_vec = Dinv[i] * Eigen::Map<const Vec3>(t);
    }
}

template <typename Real>
void SsorPreconditioner<Real>::apply_part(const PartitionedMatrix<Real>& A, Index p, const VecX& r, VecX& z) const {
    const auto& dd = A.pattern().decomposition();
    sweep(A, dd.part_begin(p), dd.part_end(p), false, r, z);
}

template <typename Real>
void SsorPreconditioner<Real>::apply_all(const PartitionedMatrix<Real>& A, const VecX& r, VecX& z) const {
    if (!m_global) {
        Preconditioner<Real>::apply_all(A, r, z);
        return;
    }
    sweep(A, 0, A.num_rows(), true, r, z);
}

template class Preconditioner<float>;
template class Preconditioner<double>;
template class BlockJacobiPreconditioner<float>;
template class BlockJacobiPreconditioner<double>;
template class SsorPreconditioner<float>;
template class SsorPreconditioner<double>;

}  // namespace muslin
