#pragma once
#include <vector>

#include "muslin/linalg/partitioned_matrix.hpp"

namespace muslin {

/// Reference solution of the constraint-filtered system that pcg() solves: A x = b on the free
/// vertices, x fixed to its entry value on constrained ones (solver order).  Eigen's sparse
/// Cholesky (LDLT); for verification, not for the time loop.
template <typename Real>
VecX solve_direct(const PartitionedMatrix<Real>& A, const VecX& b, const VecX& x_constrained,
                  const std::vector<char>& free_mask);

}  // namespace muslin
