#pragma once
// Inline 3x3-block kernels on raw row-major blocks (storage precision Real) and double vectors.
// Written out by hand: the per-block Eigen expressions with a precision cast were ~2x slower here.

namespace muslin::detail {

/// y += B x
template <typename Real>
inline void block_mul_add(const Real* B, const double* x, double* y) {
    const double x0 = x[0], x1 = x[1], x2 = x[2];
    y[0] += double(B[0]) * x0 + double(B[1]) * x1 + double(B[2]) * x2;
    y[1] += double(B[3]) * x0 + double(B[4]) * x1 + double(B[5]) * x2;
    y[2] += double(B[6]) * x0 + double(B[7]) * x1 + double(B[8]) * x2;
}

/// y -= s * B x
template <typename Real>
inline void block_mul_sub(double s, const Real* B, const double* x, double* y) {
    const double x0 = s * x[0], x1 = s * x[1], x2 = s * x[2];
    y[0] -= double(B[0]) * x0 + double(B[1]) * x1 + double(B[2]) * x2;
    y[1] -= double(B[3]) * x0 + double(B[4]) * x1 + double(B[5]) * x2;
    y[2] -= double(B[6]) * x0 + double(B[7]) * x1 + double(B[8]) * x2;
}

/// y += B^T x
template <typename Real>
inline void block_tmul_add(const Real* B, const double* x, double* y) {
    const double x0 = x[0], x1 = x[1], x2 = x[2];
    y[0] += double(B[0]) * x0 + double(B[3]) * x1 + double(B[6]) * x2;
    y[1] += double(B[1]) * x0 + double(B[4]) * x1 + double(B[7]) * x2;
    y[2] += double(B[2]) * x0 + double(B[5]) * x1 + double(B[8]) * x2;
}

/// y -= s * B^T x
template <typename Real>
inline void block_tmul_sub(double s, const Real* B, const double* x, double* y) {
    const double x0 = s * x[0], x1 = s * x[1], x2 = s * x[2];
    y[0] -= double(B[0]) * x0 + double(B[3]) * x1 + double(B[6]) * x2;
    y[1] -= double(B[1]) * x0 + double(B[4]) * x1 + double(B[7]) * x2;
    y[2] -= double(B[2]) * x0 + double(B[5]) * x1 + double(B[8]) * x2;
}

/// y = B x
template <typename Real>
inline void block_mul(const Real* B, const double* x, double* y) {
    const double x0 = x[0], x1 = x[1], x2 = x[2];
    y[0] = double(B[0]) * x0 + double(B[1]) * x1 + double(B[2]) * x2;
    y[1] = double(B[3]) * x0 + double(B[4]) * x1 + double(B[5]) * x2;
    y[2] = double(B[6]) * x0 + double(B[7]) * x1 + double(B[8]) * x2;
}

}  // namespace muslin::detail
