#pragma once
#include <vector>

#include "muslin/linalg/block_sym_matrix.hpp"

namespace muslin {

/// Block-Jacobi preconditioner: z_i = A_ii^{-1} r_i with the 3x3 diagonal blocks inverted once
/// per matrix refill (setup), applied in parallel per vertex.
class BlockJacobi final {
public:
    template <typename Real>
    void setup(const BlockSymMatrix<Real>& A, const Parallelism& par);
    void apply(const VecX& r, VecX& z, const Parallelism& par) const;

private:
    std::vector<Mat3> m_inverse_diagonal;
};

}  // namespace muslin
