#include "muslin/linalg/block_inverse.hpp"

#include <algorithm>
#include <cmath>

namespace muslin {

bool invert_spd_block(const Mat3& block, Mat3& inverse, double relative_tolerance) {
    const double scale = std::max({block(0, 0), block(1, 1), block(2, 2)});
    if (!(scale > 0.0) || !std::isfinite(scale)) return false;
    const Mat3 a = block / scale;
    // Cholesky a = L L^T, written out: three pivots, each checked against the unit scale.
    Mat3 L = Mat3::Zero();
    for (int j = 0; j < 3; ++j) {
        double pivot = a(j, j);
        for (int k = 0; k < j; ++k) pivot -= L(j, k) * L(j, k);
        if (!(pivot > relative_tolerance)) return false;
        L(j, j) = std::sqrt(pivot);
        for (int i = j + 1; i < 3; ++i) {
            double s = 0.5 * (a(i, j) + a(j, i));
            for (int k = 0; k < j; ++k) s -= L(i, k) * L(j, k);
            L(i, j) = s / L(j, j);
        }
    }
    // a^-1 = L^-T L^-1, with L^-1 by forward substitution on the identity.
    Mat3 L_inv = Mat3::Zero();
    for (int c = 0; c < 3; ++c) {
        for (int i = c; i < 3; ++i) {
            double s = (i == c) ? 1.0 : 0.0;
            for (int k = c; k < i; ++k) s -= L(i, k) * L_inv(k, c);
            L_inv(i, c) = s / L(i, i);
        }
    }
    inverse = (L_inv.transpose() * L_inv) / scale;
    return true;
}

}  // namespace muslin
