#pragma once
// The 3x3-block kernels of the solver (row-major blocks in storage precision Real, double vectors),
// written once over a small 3-vector type.  Scalar code that GCC compiles to FMAs: a masked-load
// AVX2 version lost in the SSOR sweeps (store forwarding; docs/benchmarks.md).
namespace muslin::detail {

/// A 3-vector of doubles passed by value between the kernels.
struct Triple {
    double x, y, z;
};
inline Triple load3(const double* p) { return {p[0], p[1], p[2]}; }
inline void store3(double* p, Triple a) {
    p[0] = a.x;
    p[1] = a.y;
    p[2] = a.z;
}
inline Triple operator+(Triple a, Triple b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline Triple operator-(Triple a, Triple b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline Triple operator*(double s, Triple a) { return {s * a.x, s * a.y, s * a.z}; }

/// Accumulates sum_k B_k x_k over the blocks of a row (row-major 3x3 blocks, storage Real).
template <typename Real>
struct RowAccumulator {
    double acc[3] = {0.0, 0.0, 0.0};
    inline void add(const Real* B, const double* x) {
        const double x0 = x[0], x1 = x[1], x2 = x[2];
        acc[0] += double(B[0]) * x0 + double(B[1]) * x1 + double(B[2]) * x2;
        acc[1] += double(B[3]) * x0 + double(B[4]) * x1 + double(B[5]) * x2;
        acc[2] += double(B[6]) * x0 + double(B[7]) * x1 + double(B[8]) * x2;
    }
    inline Triple result() const { return load3(acc); }
};

/// B^T x for one block.
template <typename Real>
inline Triple transpose_product(const Real* B, const double* x) {
    const double x0 = x[0], x1 = x[1], x2 = x[2];
    const double r[3] = {double(B[0]) * x0 + double(B[3]) * x1 + double(B[6]) * x2,
                         double(B[1]) * x0 + double(B[4]) * x1 + double(B[7]) * x2,
                         double(B[2]) * x0 + double(B[5]) * x1 + double(B[8]) * x2};
    return load3(r);
}


/// y = B x for one block.
template <typename Real>
inline void block_mul(const Real* B, const double* x, double* y) {
    RowAccumulator<Real> acc;
    acc.add(B, x);
    store3(y, acc.result());
}

}  // namespace muslin::detail
