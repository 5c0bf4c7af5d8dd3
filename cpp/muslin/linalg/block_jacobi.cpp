#include "muslin/linalg/block_jacobi.hpp"

#include <Eigen/LU>

namespace muslin {

template <typename Real>
void BlockJacobi::setup(const BlockSymMatrix<Real>& A, const Parallelism& par) {
    const auto& P = A.pattern();
    m_inverse_diagonal.resize(P.num_rows());
    parallel_for(P.num_rows(), par, [&](Index r0, Index r1) {
        for (Index r = r0; r < r1; ++r) {
            const Mat3 d = A.block(P.row_begin()[r]).template cast<double>();
            bool invertible = false;
            double det = 0.0;
            Mat3 inv;
            d.computeInverseAndDetWithCheck(inv, det, invertible);
            // A non-invertible block only happens for filtered (pinned) rows of a degenerate system;
            // identity keeps the preconditioner SPD there.
            m_inverse_diagonal[r] = invertible ? inv : Mat3::Identity();
        }
    });
}

void BlockJacobi::apply(const VecX& r, VecX& z, const Parallelism& par) const {
    z.resize(r.size());
    parallel_for(static_cast<Index>(m_inverse_diagonal.size()), par, [&](Index i0, Index i1) {
        for (Index i = i0; i < i1; ++i) z.segment<3>(3 * i).noalias() = m_inverse_diagonal[i] * r.segment<3>(3 * i);
    });
}

template void BlockJacobi::setup<float>(const BlockSymMatrix<float>&, const Parallelism&);
template void BlockJacobi::setup<double>(const BlockSymMatrix<double>&, const Parallelism&);

}  // namespace muslin
