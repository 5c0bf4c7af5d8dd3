#pragma once
#include <Eigen/Dense>
#include <cstdint>

namespace muslin {

using Index = std::int32_t;
using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
using Mat2 = Eigen::Matrix2d;
using Mat3 = Eigen::Matrix3d;
using Mat32 = Eigen::Matrix<double, 3, 2>;

/// #V by 3 positions / velocities / forces, row-major so a row is one vertex (matches numpy).
using MatX3 = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
/// #F by 3 vertex indices of triangles.
using MatX3i = Eigen::Matrix<Index, Eigen::Dynamic, 3, Eigen::RowMajor>;
using VecX = Eigen::VectorXd;
using VecXi = Eigen::Matrix<Index, Eigen::Dynamic, 1>;

using RefX3 = Eigen::Ref<MatX3>;
using ConstRefX3 = Eigen::Ref<const MatX3>;

/// Two indices >= 0 as one integer ordered as the pair (a first): sort and hash keys of index pairs.
inline std::uint64_t pack_pair(Index a, Index b) {
    return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(a)) << 32) | static_cast<std::uint32_t>(b);
}

/// Flat view of an #V by 3 row-major array as a 3#V vector.
inline Eigen::Map<VecX> flat(MatX3& m) { return Eigen::Map<VecX>(m.data(), m.size()); }
inline Eigen::Map<const VecX> flat(const MatX3& m) { return Eigen::Map<const VecX>(m.data(), m.size()); }

}  // namespace muslin
