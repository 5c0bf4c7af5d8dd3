#pragma once
#include <vector>

#include "muslin/linalg/block_sym_matrix.hpp"

namespace muslin {

/// Reference solution of the constraint-filtered system that pcg() solves: A x = b on the free
/// vertices, x fixed to its entry value on constrained ones.  Eigen's sparse Cholesky (LDLT);
/// for verification, not for the time loop.
VecX solve_direct(const BlockSymMatrix<double>& A, const VecX& b, const VecX& x_constrained,
                  const std::vector<char>& free_mask);

}  // namespace muslin
