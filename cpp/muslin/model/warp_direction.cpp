#include "muslin/model/warp_direction.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include <Eigen/LU>

namespace muslin {

std::vector<Vec3> warp_directions(const MatX3& rest, const MatX3i& triangles, const MatX3& direction, const MatX2& uv) {
    const Index nf = static_cast<Index>(triangles.rows()), nv = static_cast<Index>(rest.rows());
    if (direction.rows() != 0 && uv.rows() != 0)
        throw std::invalid_argument("both warp_direction and uv are given: pass one (the warp comes from either)");
    std::vector<Vec3> out;
    if (direction.rows() != 0) {
        if (direction.rows() != 1 && direction.rows() != nf)
            throw std::invalid_argument("warp_direction has " + std::to_string(direction.rows()) +
                                        " rows: pass one 3-D direction for the cloth or one per triangle (" +
                                        std::to_string(nf) + ")");
        if (!direction.allFinite()) throw std::invalid_argument("warp_direction has NaN or infinite values");
        out.resize(nf);
        for (Index f = 0; f < nf; ++f) {
            out[f] = direction.row(direction.rows() == 1 ? 0 : f).transpose();
            if (!(out[f].norm() > 0.0))
                throw std::invalid_argument("warp_direction" + (direction.rows() == 1 ? std::string() : "[" + std::to_string(f) + "]") +
                                            " is zero: pass a non-zero 3-D direction");
        }
        return out;
    }
    if (uv.rows() == 0) return out;
    const bool per_corner = uv.rows() == 3 * nf;
    if (!per_corner && uv.rows() != nv)
        throw std::invalid_argument("uv has " + std::to_string(uv.rows()) + " rows: pass one (u, v) per vertex (" +
                                    std::to_string(nv) + ") or per triangle corner (3 x " + std::to_string(nf) + ")");
    if (!uv.allFinite()) throw std::invalid_argument("uv has NaN or infinite values");
    out.assign(nf, Vec3::Zero());
    for (Index f = 0; f < nf; ++f) {
        Vec2 t[3];
        for (int c = 0; c < 3; ++c) t[c] = uv.row(per_corner ? 3 * f + c : triangles(f, c)).transpose();
        Mat2 duv;
        duv.col(0) = t[1] - t[0];
        duv.col(1) = t[2] - t[0];
        const double scale = duv.col(0).squaredNorm() + duv.col(1).squaredNorm();
        if (!(std::abs(duv.determinant()) > 1e-12 * scale)) continue;  // degenerate UV image: the default
        Mat32 dx;
        dx.col(0) = (rest.row(triangles(f, 1)) - rest.row(triangles(f, 0))).transpose();
        dx.col(1) = (rest.row(triangles(f, 2)) - rest.row(triangles(f, 0))).transpose();
        // dx = J duv, J = dX/d(u, v): its first column is the rest-space direction of increasing u.
        out[f] = (dx * duv.inverse()).col(0);
    }
    return out;
}

}  // namespace muslin
