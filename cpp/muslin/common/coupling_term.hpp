#pragma once
#include <array>

#include "muslin/common/types.hpp"

namespace muslin {

/// One rank-one coupling of up to four vertices along a direction: the operator
/// c (u u^T - L) with u = sum_q w_q e_{row_q} (x) n and L = sum_q l_q e_{row_q} e_{row_q}^T (x) n n^T,
/// L the diagonal a matrix carries in the coupling's place (0 where none).  The cloth-cloth contact
/// springs produce them (collision/response/self_penalty.cpp, rows = user vertices) and the solve's
/// operator applies them (linalg/stencil_couplings.hpp, rows = solver rows).
struct CouplingTerm {
    std::array<Index, 4> row{};
    std::array<double, 4> weight{};
    Vec3 normal = Vec3::Zero();
    double coefficient = 0.0;
    std::array<double, 4> lumped{};
};

}  // namespace muslin
