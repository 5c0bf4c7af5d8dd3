#pragma once
#include <stdexcept>
#include <string>

#include "muslin/common/types.hpp"

namespace muslin {

/// A 3x3 diagonal block of the step matrix that is not symmetric positive definite: the system is
/// not SPD, so CG would be meaningless.  `row` is the block's row in solver order.
class NonSpdBlockError final : public std::domain_error {
public:
    NonSpdBlockError(Index row, const std::string& what) : std::domain_error(what), m_row(row) {}
    Index row() const { return m_row; }

private:
    Index m_row;
};

/// Inverse of a symmetric positive definite 3x3 block by Cholesky of the block scaled to unit
/// largest diagonal, so the acceptance test is relative to the block's own scale: a healthy block
/// of any magnitude (1e-20 or 1e20) inverts to rounding.  Returns false, leaving `inverse`
/// untouched, when a pivot is not positive or falls below `relative_tolerance` times the scale.
bool invert_spd_block(const Mat3& block, Mat3& inverse, double relative_tolerance = 1e-12);

}  // namespace muslin
