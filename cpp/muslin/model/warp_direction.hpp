#pragma once
#include <vector>

#include "muslin/common/types.hpp"

namespace muslin {

/// #rows x 2 texture coordinates (u, v), row-major.
using MatX2 = Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>;

/// Each rest triangle's warp direction in 3-D (issue 12 item 3), the first axis of an orthotropic
/// material's frame; the membrane projects it into the triangle's plane.  From, in this order:
///  - `direction`: 1 row (one 3-D direction for the whole cloth) or one row per triangle;
///  - `uv`: texture coordinates, one row per vertex or one per triangle corner (3 #F rows,
///    triangle-major, as Blender's loop triangles give them): the warp runs along increasing u,
///    i.e. the direction dX/du of the map from the UV layout onto the rest triangle;
///  - neither: an empty result (the membrane's default_warp_direction: +X projected, or +Y).
/// A triangle whose UV image is degenerate (zero area) gets a zero row, i.e. the default.
/// Throws std::invalid_argument when both are given, or for wrong shapes or non-finite values.
std::vector<Vec3> warp_directions(const MatX3& rest, const MatX3i& triangles, const MatX3& direction, const MatX2& uv);

}  // namespace muslin
