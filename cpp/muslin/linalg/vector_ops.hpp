#pragma once
#include "muslin/common/parallel.hpp"
#include "muslin/common/types.hpp"

namespace muslin {

/// Dot product reduced in fixed blocks: bit-identical for every thread count.
double dot(const VecX& a, const VecX& b, const Parallelism& par);
/// y += alpha * x
void axpy(double alpha, const VecX& x, VecX& y, const Parallelism& par);
/// y = x + beta * y
void xpby(const VecX& x, double beta, VecX& y, const Parallelism& par);
/// Zeroes the three components of every vertex whose `free_mask` entry is 0 (Baraff-Witkin filter).
void filter(const std::vector<char>& free_mask, VecX& v, const Parallelism& par);

}  // namespace muslin
