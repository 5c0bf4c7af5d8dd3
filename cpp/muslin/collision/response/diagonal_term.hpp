#pragma once
#include "muslin/common/types.hpp"

namespace muslin {

/// What the collider response adds to the implicit step: a term on one vertex's diagonal block,
/// A_ii += block, b_i += rhs (vertex in user order).  Contact springs and dampers take this form so
/// the matrix keeps its pattern and stays SPD (paper sec. 3.2).
struct DiagonalTerm {
    Index vertex = -1;
    Mat3 block = Mat3::Zero();
    Vec3 rhs = Vec3::Zero();
};

}  // namespace muslin
