#pragma once
#include <array>

#include "muslin/common/types.hpp"

namespace muslin {

/// What a cloth-cloth contact spring adds to the implicit step besides its DiagonalTerm: the
/// Hessian c (w w^T) (x) n n^T that couples the stencil's four vertices (user order), outside the
/// matrix's pattern, for the solve's operator to apply exactly (linalg/stencil_couplings.hpp), and
/// the diagonal c l_q n n^T that stands in for it in vertex q's DiagonalTerm (the preconditioner's
/// part; l_q = 0 where none).
struct ContactCoupling {
    std::array<Index, 4> vertex{};
    std::array<double, 4> weight{};
    Vec3 normal = Vec3::Zero();
    double coefficient = 0.0;
    std::array<double, 4> lumped{};
};

}  // namespace muslin
