#include "muslin/linalg/vector_ops.hpp"

namespace muslin {

double dot(const VecX& a, const VecX& b, const Parallelism& par) {
    return parallel_sum(static_cast<Index>(a.size()), par, [&](Index i0, Index i1) {
        return a.segment(i0, i1 - i0).dot(b.segment(i0, i1 - i0));
    });
}

void axpy(double alpha, const VecX& x, VecX& y, const Parallelism& par) {
    parallel_for(static_cast<Index>(x.size()), par,
                 [&](Index i0, Index i1) { y.segment(i0, i1 - i0) += alpha * x.segment(i0, i1 - i0); });
}

void xpby(const VecX& x, double beta, VecX& y, const Parallelism& par) {
    parallel_for(static_cast<Index>(x.size()), par, [&](Index i0, Index i1) {
        y.segment(i0, i1 - i0) = x.segment(i0, i1 - i0) + beta * y.segment(i0, i1 - i0);
    });
}

void filter(const std::vector<char>& free_mask, VecX& v, const Parallelism& par) {
    parallel_for(static_cast<Index>(free_mask.size()), par, [&](Index i0, Index i1) {
        for (Index i = i0; i < i1; ++i)
            if (!free_mask[i]) v.segment<3>(3 * i).setZero();
    });
}

}  // namespace muslin
