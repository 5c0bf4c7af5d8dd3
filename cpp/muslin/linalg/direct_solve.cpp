#include "muslin/linalg/direct_solve.hpp"

#include <Eigen/SparseCholesky>
#include <stdexcept>
#include <string>

namespace muslin {

template <typename Real>
VecX solve_direct(const PartitionedMatrix<Real>& A, const VecX& b, const VecX& x_constrained,
                  const std::vector<char>& free_mask) {
    const auto& P = A.pattern();
    const Index n = 3 * P.num_rows();
    if (b.size() != n || x_constrained.size() != n || static_cast<Index>(free_mask.size()) != P.num_rows())
        throw std::invalid_argument("solve_direct: b and x_constrained need 3 * num_rows = " + std::to_string(n) +
                                    " entries and free_mask num_rows = " + std::to_string(P.num_rows()));
    std::vector<Eigen::Triplet<double>> triplets;
    VecX rhs = b;
    auto is_free = [&](Index dof) { return free_mask[dof / 3] != 0; };
    auto add = [&](Index r, Index c, double value) {
        if (is_free(r) && is_free(c)) triplets.emplace_back(r, c, value);
        else if (is_free(r)) rhs[r] -= value * x_constrained[c];
    };
    for (Index i = 0; i < P.num_rows(); ++i) {
        for (Index s = P.loc_begin(i); s < P.ext_end(i); ++s) {
            const Index j = P.cols()[s];
            const Eigen::Matrix3d blk = A.block(s).template cast<double>();
            const bool mirrored = s > P.loc_begin(i) && s < P.loc_end(i);  // Aloc upper: also the lower block
            for (int a = 0; a < 3; ++a)
                for (int c = 0; c < 3; ++c) {
                    add(3 * i + a, 3 * j + c, blk(a, c));
                    if (mirrored) add(3 * j + c, 3 * i + a, blk(a, c));
                }
        }
    }
    for (Index r = 0; r < n; ++r)
        if (!is_free(r)) {
            triplets.emplace_back(r, r, 1.0);
            rhs[r] = x_constrained[r];
        }
    Eigen::SparseMatrix<double> S(n, n);
    S.setFromTriplets(triplets.begin(), triplets.end());
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(S);
    if (ldlt.info() != Eigen::Success) throw std::runtime_error("solve_direct: factorization failed");
    return ldlt.solve(rhs);
}

template VecX solve_direct<float>(const PartitionedMatrix<float>&, const VecX&, const VecX&, const std::vector<char>&);
template VecX solve_direct<double>(const PartitionedMatrix<double>&, const VecX&, const VecX&, const std::vector<char>&);

}  // namespace muslin
