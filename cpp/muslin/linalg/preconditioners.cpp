#include "muslin/linalg/preconditioners.hpp"

#include <stdexcept>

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
        z.segment<3>(3 * i).noalias() = this->m_inverse_diagonal[i] * r.segment<3>(3 * i);
}

template <typename Real>
void SsorPreconditioner<Real>::sweep(const PartitionedMatrix<Real>& A, Index begin, Index end, bool use_ext,
                                     const VecX& r, VecX& z) const {
    const auto& P = A.pattern();
    const auto& cols = P.cols();
    const double w = m_omega;
    const auto& Dinv = this->m_inverse_diagonal;
    // Forward: u_i = D_i^-1 (w(2-w) r_i - w sum_{k<i} A_ik u_k).  Lower blocks of the part are
    // the transposed upper blocks of earlier rows (scattered into z as the running sum); lower
    // Aext blocks (columns k < i, already final) are gathered.
    for (Index i = begin; i < end; ++i) z.segment<3>(3 * i) = w * (2.0 - w) * r.segment<3>(3 * i);
    for (Index i = begin; i < end; ++i) {
        Vec3 t = z.segment<3>(3 * i);
        if (use_ext)
            for (Index s = P.loc_end(i); s < P.ext_end(i); ++s)
                if (cols[s] < i) t.noalias() -= w * (A.block(s).template cast<double>() * z.segment<3>(3 * cols[s]));
        const Vec3 u = Dinv[i] * t;
        z.segment<3>(3 * i) = u;
        for (Index s = P.loc_begin(i) + 1; s < P.loc_end(i); ++s)
            z.segment<3>(3 * cols[s]).noalias() -= w * (A.block(s).template cast<double>().transpose() * u);
    }
    // Backward: z_i = D_i^-1 (D_i u_i - w sum_{j>i} A_ij z_j), rows descending.
    for (Index i = end - 1; i >= begin; --i) {
        Vec3 t = A.block(P.loc_begin(i)).template cast<double>() * z.segment<3>(3 * i);
        for (Index s = P.loc_begin(i) + 1; s < P.loc_end(i); ++s)
            t.noalias() -= w * (A.block(s).template cast<double>() * z.segment<3>(3 * cols[s]));
        if (use_ext)
            for (Index s = P.loc_end(i); s < P.ext_end(i); ++s)
                if (cols[s] > i) t.noalias() -= w * (A.block(s).template cast<double>() * z.segment<3>(3 * cols[s]));
        z.segment<3>(3 * i) = Dinv[i] * t;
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
